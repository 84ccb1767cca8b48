"""The integrated planner: the paper's Algorithms 1 and 2 (sec. V), end to end.

``plan_task(scene)`` moves the gripper from P_0 to P_f so that the object, held at theta0, swings
to theta_d when the arm stops:

0. theta0 = theta_d (within ``NO_TURN``): nothing needs to turn. The object is carried to
   P_f without a pivot (``Strategy.CARRY``: one segment timed rest to rest, no pivot event);
   the steps below are skipped.
1. Direction check (Algorithm 1): is the straight direction P_0 -> P_f concordant with the
   rotation, ``(d . r_perp > 0 and theta0 <= theta_d) or (d . r_perp <= 0 and theta0 > theta_d)``
   with r_perp at P_f?
2. If it is, plan the direct path (OMPL RRTConnect, or the scene's straight Cartesian line) and
   impose the timing law (Algorithm 2): g_p, alpha at P_f; the action (d*, omega0*); the final
   path direction; its planar projection; v* (eq. 10); ``time_path``; the feasibility check.
   An infeasible trajectory is re-planned with a new seed first (sec. V-C, ``replans``).
3. If the direction check fails, or the direct path fails: a soft waypoint P_w at distance h
   from P_f along the direction of eq. 11, then a second one (alone, or with the first:
   ``waypoint_retry``).
4. The split (eq. 12): pivot mid-path at a point P_i whose motion direction transmits well
   (action recomputed for the pose at P_i), and re-plan the last segment with the object at its
   new angle (``split_rule``: ours keeps the likeliest success, the paper's the best direction).

``strategy_order`` puts these in our order (direct, waypoints, split) or the paper's (each
``compute_trajectory`` splits its own path before the next waypoint is tried); see
:mod:`jaxpivot.task.strategies` and :mod:`jaxpivot.task.choices`. The outcome is a
:class:`Strategy`. This module (with its parts :mod:`jaxpivot.task.strategies`,
:mod:`jaxpivot.task.algorithm2`, Algorithm 2 and eq. 12, and :mod:`jaxpivot.task._context`) is
the only place that joins the pivot side (JAX) and the arm side (numpy).
Angles in rad, lengths in m, world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import jaxpivot._checks as _checks
from jaxpivot.errors import InvalidInputError, NotHeldError, TaskInfeasibleError
from jaxpivot.progress import progress
from jaxpivot.task._context import (
    CandidateFailed,
    PlanningContext,
    StageReporter,
    StopModel,
    plan_segment_path,
    timed_path,
)
from jaxpivot.task._keywords import options_from_keywords
from jaxpivot.task.choices import FingerDistances, check_roll, parse_choice
from jaxpivot.task.flick import FLICK_ANGLES, first_shot_flick
from jaxpivot.task.options import SHORT_WEIGHT, TORQUE_RESERVE, PlanOptions, TimingOptions
from jaxpivot.task.records import Plan, Segment, StrategyAttempt, WaypointAttempt
from jaxpivot.task.roll import try_rolls
from jaxpivot.task.runup import DEFAULT_RUN_UPS, check_run_ups
from jaxpivot.task.strategies import Outcome, Strategy, TaskEnds, run_strategies, task_ends
from jaxpivot.timing.release_family import (
    DEFAULT_BRAKES,
    DEFAULT_SHARES,
    check_brakes,
    check_shares,
)

__all__ = ["SHORT_WEIGHT", "TORQUE_RESERVE", "Strategy", "context_from_options", "plan_task"]

NO_TURN = 1e-9  # rad: |theta_d - theta0| up to this needs no pivot (the object is carried)


def plan_task(
    scene,
    *,
    robot=None,
    params=None,
    options: PlanOptions | None = None,
    seed: int | None = None,
    time_limit: float | None = None,
    method: str | None = None,
    cos_phi_range: tuple[float, float] | None = None,
    h: float | None = None,
    n_grid: int | None = None,
    allow_waypoints: bool | None = None,
    allow_split: bool | None = None,
    action_options: dict | None = None,
    stop_model: str | None = None,
    timing_options: dict | None = None,
    strategy_order: str | None = None,
    waypoint_retry: str | None = None,
    split_rule: str | None = None,
    replans: int | None = None,
    compile_ahead: bool | None = None,
    finger_distances: str | None = None,
    roll_tolerance: float | None = None,
    undershoot: float | None = None,
) -> Plan:
    """Plan a task (Algorithms 1 and 2): segments, pivot event(s) and the strategy used.

    On a terminal the stages (start/goal IK, each path, action, timing, waypoint and split
    candidate) are shown on a :func:`jaxpivot.progress.progress` bar on stderr.

    Args:
        scene: a :class:`jaxpivot.task.scene_records.Scene`, a scene file path, or a built-in
            scene name.
        robot: a loaded robot (default: the scene's robot, loaded once and cached).
        params: object parameters overriding the scene's (e.g. an on-line friction estimate).
        options: a :class:`jaxpivot.task.options.PlanOptions` (default ``PlanOptions()``):
            the strategy (:class:`~jaxpivot.task.options.StrategyOptions`), the action
            (:class:`~jaxpivot.task.options.ActionOptions`), the timing law
            (:class:`~jaxpivot.task.options.TimingOptions`), the stop model (braking: the arm
            brakes to rest within its effort limits and the fingers open to d at a release
            instant chosen along the motion) and compiling ahead. ``Plan.settings["options"]``
            records them, the scene's values filled in.
        seed: planner/IK/Monte-Carlo seed (default: the scene's).
        time_limit: RRTConnect time per planned segment, s (default: the scene's).
        method, finger_distances, undershoot: :class:`~jaxpivot.task.options.ActionOptions`'
            fields of these names; n_grid: :class:`~jaxpivot.task.options.TimingOptions`';
            strategy_order, waypoint_retry, split_rule, replans, allow_waypoints, allow_split,
            h, cos_phi_range, roll_tolerance: :class:`~jaxpivot.task.options.StrategyOptions`';
            stop_model, compile_ahead: :class:`~jaxpivot.task.options.PlanOptions`'. Each
            left out (None) keeps the record's value (its default, or ``options``'); given
            beside ``options`` it must agree with it.
        action_options: keywords for the action solver (``solve_release`` under the braking
            stop model, else ``solve_action``): those ActionOptions names (``speed_shares``,
            ``brake_shares``, ``run_up``, ``noise``, ``short_weight``, the budgets, ...) set
            its fields, the others pass through (``ActionOptions.extra``).
        timing_options: keywords for ``jaxpivot.timing.law.time_path`` (default: 95 % of the
            URDF's effort limits, ``TORQUE_RESERVE``; ``{"torque_limits": None}`` drops them):
            onto TimingOptions' fields and ``extra`` likewise.

    Returns:
        :class:`jaxpivot.task.records.Plan` (``strategy`` a :class:`Strategy`).

    Raises:
        InvalidInputError: a bad option (naming the record's field), a keyword that disagrees
            with ``options``, a non-finite object angle, or a finger distance of the scene's
            ``d_set`` that is not below the object's d0 (NotHeldError).
        UnreachablePoseError, StartInCollisionError, GoalInCollisionError: bad scene poses.
        TaskInfeasibleError: no strategy worked; the message lists every fallback and why.
    """
    t_total = time.perf_counter()
    opts = options_from_keywords(
        options, action_options=action_options, timing_options=timing_options, method=method,
        cos_phi_range=cos_phi_range, h=h, n_grid=n_grid, allow_waypoints=allow_waypoints,
        allow_split=allow_split, stop_model=stop_model, strategy_order=strategy_order,
        waypoint_retry=waypoint_retry, split_rule=split_rule, replans=replans,
        compile_ahead=compile_ahead, finger_distances=finger_distances,
        roll_tolerance=roll_tolerance, undershoot=undershoot)  # fmt: skip
    st, act = opts.strategy, opts.action
    ctx = context_from_options(scene, opts, robot=robot, params=params, seed=seed,
                               time_limit=time_limit, ahead=opts.compile_ahead)  # fmt: skip
    allow_waypoints, allow_split = st.allow_waypoints, st.allow_split
    sc = ctx.scene
    tried: list[WaypointAttempt] = []
    with progress(None, f"plan {sc.name}") as bar:
        ctx.stages = StageReporter(bar)
        ctx.stages.enter("start and goal (IK)")
        ends = _task_ends(ctx)
        if abs(sc.theta_d - sc.theta0) <= NO_TURN:
            outcome = _carry(ctx, ends)
        else:
            outcome = run_strategies(ctx, ends, tried, allow_waypoints, allow_split)
            outcome = try_rolls(ctx, ends, outcome, tried, allow_waypoints, allow_split)
            outcome = first_shot_flick(ctx, outcome)
        ctx.stages.enter(f"done: {outcome.strategy}" if outcome else "no plan")
    ctx.timings.total = time.perf_counter() - t_total
    if outcome is None:
        raise TaskInfeasibleError(
            f"scene {sc.name!r}: no plan rotates the object from {np.rad2deg(sc.theta0):.2f} to "
            f"{np.rad2deg(sc.theta_d):.2f} deg; tried: " + "; ".join(ctx.fallbacks)
        )
    settings = {"strategy_order": str(ctx.order), "waypoint_retry": str(ctx.waypoint_retry),
                "split_rule": str(ctx.split_rule), "replans": ctx.replans,
                "stop_model": str(ctx.stop_model),
                "finger_distances": str(ctx.finger_distances),
                "roll_tolerance_deg": float(np.degrees(ctx.roll_tolerance)),
                "undershoot_deg": float(np.degrees(act.undershoot)),
                "options": _in_effect(opts, ctx).to_dict()}  # fmt: skip
    return Plan(sc.name, outcome.strategy, tuple(outcome.segments), tuple(outcome.pivots),
                tuple(tried), tuple(ctx.fallbacks), dataclasses.asdict(ctx.timings),
                tuple(ctx.robot.joint_names), params=ctx.params, scene_data=sc,
                attempts=tuple(ctx.attempts), settings=settings)  # fmt: skip


def _in_effect(opts: PlanOptions, ctx: PlanningContext) -> PlanOptions:
    """``opts`` with the values the run took from the scene and the robot filled in (the
    action method, h, cos phi range, roll tolerance, finger distances, d_set, omega_max): what
    ``Plan.settings["options"]`` records, and plans the same task again."""
    return dataclasses.replace(
        opts,
        strategy=opts.strategy.replace(
            h=ctx.h, cos_phi_range=ctx.cos_range, roll_tolerance=ctx.roll_tolerance
        ),
        action=opts.action.replace(
            method=ctx.method,
            finger_distances=ctx.finger_distances,
            d_set=ctx.scene.integration.d_set,
            omega_max=ctx.scene.integration.omega_max,
        ),
    )


def _scene_with(scene, act):
    """``scene`` (loaded if a name or path) with the ``d_set`` and ``omega_max`` that
    ``act`` (ActionOptions) gives in place of the scene's; ``scene`` as given without them."""
    if act.d_set is None and act.omega_max is None:
        return scene
    from jaxpivot.task.scene import load_scene
    from jaxpivot.task.scene_records import Scene

    sc = scene if isinstance(scene, Scene) else load_scene(scene)
    integ = sc.integration
    integ = dataclasses.replace(
        integ,
        d_set=integ.d_set if act.d_set is None else act.d_set,
        omega_max=integ.omega_max if act.omega_max is None else act.omega_max,
    )
    return dataclasses.replace(sc, integration=integ)


def _carry(ctx: PlanningContext, ends: TaskEnds) -> Outcome:
    """theta0 = theta_d: the path P_0 -> P_f carrying the object at theta0, timed rest to
    rest, no pivot (``Strategy.CARRY``); the attempt is recorded. Raises TaskInfeasibleError
    with the reason when the path or its timing fails (nothing else can carry it there)."""
    sc = ctx.scene
    ctx.stages.enter("carry (theta0 = theta_d: no pivot)")
    try:
        path = plan_segment_path(ctx, ends.q0, ends.qf, sc.theta0)
        traj = timed_path(ctx, path, 0.0, "timing", require="")
    except CandidateFailed as e:
        raise TaskInfeasibleError(
            f"scene {sc.name!r}: theta0 = theta_d = "
            f"{np.rad2deg(sc.theta0):.2f} deg needs no pivot, but the "
            f"object cannot be carried to the goal: {e}"
        ) from None
    ctx.attempts.append(StrategyAttempt(str(Strategy.CARRY), "direct", ctx.seed, "used"))
    return Outcome(Strategy.CARRY, [Segment(traj, sc.theta0, path, False, 0.0)], [])


def _task_ends(ctx: PlanningContext) -> TaskEnds:
    """Resolve start and goal to collision-free joint vectors and check the direction."""
    from jaxpivot.path.check import TimedChecker, resolve_target

    sc, rb = ctx.scene, ctx.robot
    check = TimedChecker(rb, ctx.checker, sc.theta0)
    q0 = resolve_target(rb, check, sc.start.value, n_seeds=8, seed=ctx.seed, what="start")
    qf = resolve_target(rb, check, sc.goal.value, q_seed=q0, n_seeds=8, seed=ctx.seed)
    return task_ends(ctx, q0, qf)


# ---------------------------------------------------------------------------------------------
# set-up


def context_from_options(scene, opts: PlanOptions, *, robot=None, params=None,
                         seed: int | None = None, time_limit: float | None = None,
                         ahead: bool = False) -> PlanningContext:  # fmt: skip
    """The checked planning context of ``opts`` (a :class:`PlanOptions`) for ``scene`` (a
    Scene, a scene file path or a built-in name; ``opts.action``'s ``d_set`` and ``omega_max``
    replace the scene's where given): the strategy's choices, the release's finger
    distances, the timing family (speed and brake shares) and the run-ups set, the solver's
    keywords in ``action_options``. ``robot``, ``params``, ``seed``, ``time_limit``: as
    :func:`plan_task`'s (None: the scene's). With ``ahead`` (braking stop model) the stop
    kernels start compiling before the robot loads."""
    st, act = opts.strategy, opts.action
    ctx = _context(_scene_with(scene, act), robot=robot, params=params, method=act.method,
                   seed=seed, time_limit=time_limit, cos_range=st.cos_phi_range, h=st.h,
                   n_grid=opts.timing.n_grid, options=act.solver_keywords(),
                   stop_model=opts.stop_model, timing_options=opts.timing,
                   ahead=ahead)  # fmt: skip
    ctx.order, ctx.waypoint_retry = st.strategy_order, st.waypoint_retry
    ctx.split_rule, ctx.replans = st.split_rule, st.replans
    ctx.roll_tolerance = check_roll(
        ctx.scene.integration.roll_tolerance if st.roll_tolerance is None else st.roll_tolerance
    )
    _release_choices(ctx, act.finger_distances)
    ctx.speed_shares = check_shares(ctx.action_options.pop("speed_shares", DEFAULT_SHARES))
    ctx.brake_shares = check_brakes(ctx.action_options.pop("brake_shares", DEFAULT_BRAKES))
    ctx.run_ups = check_run_ups(ctx.action_options.pop("run_up", DEFAULT_RUN_UPS))
    ctx.flick_angles = tuple(ctx.action_options.pop("flick_angles", FLICK_ANGLES))
    return ctx


def _check_call(seed, time_limit, params, robot) -> None:
    """InvalidInputError for a ``plan_task`` seed (an integer >= 1: OMPL ignores 0), time
    limit (s, finite, > 0), ``params`` (ObjectParams) or ``robot`` (a loaded Robot) that the
    planner cannot take; None passes (the scene's)."""
    from jaxpivot.pivot.params import ObjectParams

    if robot is not None:
        from jaxpivot.arm.robot import Robot

        if not isinstance(robot, Robot):
            raise InvalidInputError(f"robot must be a loaded Robot (jp.load_robot) or None (the "
                                    f"scene's), got {type(robot).__name__}")  # fmt: skip

    if seed is not None:
        _checks.seed("seed", seed, 1)
    if time_limit is not None:
        _checks.positive("time_limit", time_limit,
                         "a finite time > 0 s (RRTConnect's, per segment)")
    if params is not None and not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be ObjectParams or None (the scene's object), "
                                f"got {type(params).__name__}")  # fmt: skip


def _context(scene, robot=None, params=None, method=None, seed=None, time_limit=None,
             cos_range=None, h=None, n_grid=300, options=None, stop_model="braking",
             timing_options=None, ahead=False) -> PlanningContext:  # fmt: skip
    """The checked planning context: the scene loaded, options defaulted from it (each None:
    the scene's; ``options``: the solver's keywords, ``timing_options`` a TimingOptions or
    ``time_path`` keywords); with ``ahead`` (braking stop model) the stop kernels start
    compiling before the robot loads."""
    from jaxpivot.task.scene import load_scene
    from jaxpivot.task.scene_records import Scene

    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    for name in ("theta0", "theta_d"):
        if not np.isfinite(getattr(scene, name)):
            raise InvalidInputError(f"scene {scene.name!r}: {name} must be a finite angle (rad), "
                                    f"got {getattr(scene, name)!r}")  # fmt: skip
    _check_call(seed, time_limit, params, robot)
    params = scene.object.params if params is None else params
    _check_fingers_hold(scene, params)
    stop_model = parse_choice(StopModel, stop_model, "stop_model")
    integ, planner = scene.integration, scene.planner
    cos_range = tuple(integ.cos_phi_range if cos_range is None else cos_range)
    if not (len(cos_range) == 2 and 0.0 <= cos_range[0] < cos_range[1] <= 1.0):
        raise InvalidInputError(f"cos_phi_range must be (lo, hi) with 0 <= lo < hi <= 1, "
                                f"got {cos_range!r}")  # fmt: skip
    h = float(integ.h if h is None else h)
    if not (np.isfinite(h) and h > 0):
        raise InvalidInputError(f"waypoint distance h must be > 0 m, got {h!r}")
    method = method or integ.action_method
    from jaxpivot.action.methods import resolve_method

    resolve_method(method)  # a bad name is refused before planning, whatever the stop model
    if ahead and stop_model is StopModel.BRAKING:  # every input checked: start compiling
        from jaxpivot.sweeps.ahead import compile_ahead

        compile_ahead(params)
    if robot is None:
        from jaxpivot.arm.robot import shared_robot

        robot = shared_robot(scene.robot, scene.arm)
    if isinstance(timing_options, TimingOptions):
        timing = timing_options.law_keywords(robot.effort_limits)
    else:
        timing = dict(timing_options or {})
        timing.setdefault("torque_limits", TORQUE_RESERVE * np.asarray(robot.effort_limits, float))
    return PlanningContext(
        scene=scene, robot=robot, checker=scene.collision_checker(robot), params=params,
        method=method, seed=int(planner.seed if seed is None else seed),
        time_limit=float(planner.time_limit if time_limit is None else time_limit),
        cos_range=cos_range, h=h, n_grid=int(n_grid), action_options=dict(options or {}),
        stop_model=stop_model, timing_options=timing,
    )  # fmt: skip


def _release_choices(ctx: PlanningContext, value) -> None:
    """Set ``ctx.finger_distances`` (``value``, else the scene's, else continuous where the
    robot file gives the gripper's ``d_range`` and the paper set where it does not); under the
    braking stop model a continuous choice hands the robot's finger range to the release
    solver (``d_range``). The release is chosen for the single shot's success and aims at
    theta_d (``short_weight`` 0) unless ``action_options`` set ``short_weight`` (e.g.
    SHORT_WEIGHT, the full strategy's view: it aims off-centre, toward theta0)."""
    given = ctx.scene.integration.finger_distances if value is None else value
    if given is None:
        given = FingerDistances.PAPER if ctx.robot.d_range is None else FingerDistances.CONTINUOUS
    choice = parse_choice(FingerDistances, given, "finger_distances")
    if ctx.stop_model != StopModel.BRAKING:
        choice = FingerDistances.PAPER  # the instantaneous models keep d_set
    if choice == FingerDistances.CONTINUOUS:
        if "d_range" not in ctx.action_options:
            if ctx.robot.d_range is None:
                raise InvalidInputError(f"finger_distances='continuous' needs the robot's "
                                        f"finger range: robot {ctx.robot.name!r} has no "
                                        "gripper.d_range in its robot file (or use "
                                        "finger_distances='paper')")  # fmt: skip
            ctx.action_options["d_range"] = tuple(ctx.robot.d_range)
    ctx.finger_distances = choice


def _check_fingers_hold(scene, params) -> None:
    """Every finger distance of the scene's ``d_set`` must be below d0 (m), else the object is
    not held; checked before any path is planned (``params`` may override the scene's d0)."""
    d0 = float(np.min(np.asarray(params.d0, float)))
    loose = [d for d in scene.integration.d_set if not d < d0]
    if loose:
        raise NotHeldError(f"scene {scene.name!r}: finger distances {loose} m of d_set do not hold "
                           f"the object: each must be < d0 = {d0:g} m")  # fmt: skip
