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
from jaxpivot.task.choices import (
    FingerDistances,
    SplitRule,
    StrategyOrder,
    WaypointRetry,
    check_replans,
    check_roll,
    check_undershoot,
    parse_choice,
)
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

__all__ = ["Strategy", "plan_task"]

TORQUE_RESERVE = 0.95  # share of the effort limits the timing law may use by default
# the weight a caller may give the release's robust choice (``action_options["short_weight"]``)
# for a miss that stops short of theta_d, for the full strategy: about the share of such misses
# the corrective re-pivot lands (0.96-0.98 measured on exp1 and exp2). Off by default: the
# nominal plan aims at theta_d and the single shot's success decides.
SHORT_WEIGHT = 0.9
NO_TURN = 1e-9  # rad: |theta_d - theta0| up to this needs no pivot (the object is carried)


def plan_task(
    scene,
    *,
    robot=None,
    params=None,
    method: str | None = None,
    seed: int | None = None,
    time_limit: float | None = None,
    cos_phi_range: tuple[float, float] | None = None,
    h: float | None = None,
    n_grid: int = 300,
    allow_waypoints: bool = True,
    allow_split: bool = True,
    action_options: dict | None = None,
    stop_model: str = "braking",
    timing_options: dict | None = None,
    strategy_order: str = "ours",
    waypoint_retry: str = "alone",
    split_rule: str = "success",
    replans: int = 2,
    compile_ahead: bool = True,
    finger_distances: str | None = None,
    roll_tolerance: float | None = None,
    undershoot: float = 0.0,
) -> Plan:
    """Plan a task (Algorithms 1 and 2): segments, pivot event(s) and the strategy used.

    On a terminal the stages (start/goal IK, each path, action, timing, waypoint and split
    candidate) are shown on a :func:`jaxpivot.progress.progress` bar on stderr.

    Args:
        scene: a :class:`jaxpivot.task.scene_records.Scene`, a scene file path, or a built-in
            scene name.
        robot: a loaded robot (default: the scene's robot, loaded once and cached).
        params: object parameters overriding the scene's (e.g. an on-line friction estimate).
        method: action solver (``"robust"`` default, ``"refine"``, ``"grid"``, ``"qlearning"``).
        seed: planner/IK/Monte-Carlo seed (default: the scene's).
        time_limit: RRTConnect time per planned segment, s (default: the scene's).
        cos_phi_range: accepted |cos phi| range (default: the scene's, paper (0.5, 1)).
        h: waypoint distance from P_f, m (default: the scene's, paper 0.3).
        n_grid: timing-law grid size.
        allow_waypoints, allow_split: switch fallbacks off (for experiments).
        action_options: extra keywords for the action solver (``solve_action``; under the
            braking stop model ``jaxpivot.action.release.solve_release``, where ``noise`` is
            the robust choice's NoiseModel, default the paper's; there ``speed_shares`` sets
            the timing family the release is chosen on, cruise caps as shares of the time
            optimum's peak speed, default ``(1.0, 0.9, 0.8)``, ``(1.0,)``: the optimum alone,
            :mod:`jaxpivot.timing.release_family`; ``brake_shares`` each cruise's braking
            as shares of the limits' room, default ``(1.0,)``: time-optimal braking only;
            ``run_up`` back-off lengths, m, of the longer run-ups tried where the likeliest
            release wants the time optimum's full speed, default none,
            :mod:`jaxpivot.task.runup`).
        stop_model: how the stop starts the swing, a :class:`~jaxpivot.task._context.StopModel`
            value: ``"braking"`` (default: the arm brakes to rest within its effort limits and
            the fingers open to d at a release instant chosen along the motion),
            ``"impulse"`` (instantaneous stop, momentum conserved) or ``"paper"``
            (instantaneous stop, eq. 6).
        timing_options: extra keywords for ``jaxpivot.timing.law.time_path`` (default: 95 %
            of the URDF's effort limits, ``TORQUE_RESERVE``, leaving the tracking controller
            and the object's own load a reserve; ``{"torque_limits": None}`` drops them).
        strategy_order: a :class:`~jaxpivot.task.choices.StrategyOrder` value: ``"ours"``
            (default: direct, then the waypoints, then the split) or ``"paper"`` (Algorithm 1
            as written: each path is split before the next waypoint is tried).
        waypoint_retry: a :class:`~jaxpivot.task.choices.WaypointRetry` value: ``"alone"``
            (default: the second waypoint on its own) or ``"union"`` (the paper's w ∪ P'_w).
        split_rule: a :class:`~jaxpivot.task.choices.SplitRule` value: ``"success"``
            (default: the likeliest success among six points and their approaches) or
            ``"eq12"`` (the paper's: the point of best transmission on the planned path).
        replans: how often a path whose trajectory breaks the arm's limits is re-planned
            with a new seed before the next strategy (sec. V-C), 0 to 10 (default 2). Each
            try is in ``Plan.attempts``.
        compile_ahead: under the braking stop model, compile its kernels on background
            threads while the paths are planned (``jaxpivot.sweeps.ahead``; the results do not
            change). Default True.
        finger_distances: a :class:`~jaxpivot.task.choices.FingerDistances` value (default:
            the scene's; if it names none, ``"continuous"`` where the robot file gives
            ``gripper.d_range``, else ``"paper"``): the release's finger distance anywhere from
            the robot's tightest grip to the object's holding limit at theta_d, or the
            scene's ``d_set``. The instantaneous stop models use
            ``d_set`` either way (``Plan.settings`` records the one in effect).
        roll_tolerance: how far the gripper may roll about its approach axis at the goal, rad
            in [0, pi/2] (default: the scene's ``roll_tolerance_deg``, 0 = off); with it the
            planner also tries the rolled goal poses and keeps the likeliest success
            (:mod:`jaxpivot.task.roll`).
        undershoot: rad in [0, pi/2], braking stop model only (default 0 = off): the release
            may aim up to this far short of theta_d, for the full strategy (the corrective
            re-pivot finishes the turn) where an aim at theta_d overshoots too often
            (``undershoot`` of :func:`jaxpivot.action.release.solve_release`, chosen by the
            full strategy's score, ``short_weight`` SHORT_WEIGHT unless ``action_options``
            set it; exp3: 12 deg raised the simulated full strategy from 66 % to 88 %, the
            single shot falls).

    Returns:
        :class:`jaxpivot.task.records.Plan` (``strategy`` a :class:`Strategy`).

    Raises:
        InvalidInputError: a bad option, a non-finite object angle, or a finger distance of the
            scene's ``d_set`` that is not below the object's d0 (NotHeldError).
        UnreachablePoseError, StartInCollisionError, GoalInCollisionError: bad scene poses.
        TaskInfeasibleError: no strategy worked; the message lists every fallback and why.
    """
    t_total = time.perf_counter()
    choices = (parse_choice(StrategyOrder, strategy_order, "strategy_order"),
               parse_choice(WaypointRetry, waypoint_retry, "waypoint_retry"),
               parse_choice(SplitRule, split_rule, "split_rule"), check_replans(replans))
    undershoot = check_undershoot(undershoot, stop_model)
    ctx = _context(scene, robot, params, method, seed, time_limit, cos_phi_range, h, n_grid,
                   action_options, stop_model, timing_options, compile_ahead)  # fmt: skip
    ctx.order, ctx.waypoint_retry, ctx.split_rule, ctx.replans = choices
    ctx.roll_tolerance = check_roll(ctx.scene.integration.roll_tolerance if roll_tolerance is None
                                    else roll_tolerance)  # fmt: skip
    _release_choices(ctx, finger_distances)
    ctx.speed_shares = check_shares(ctx.action_options.pop("speed_shares", DEFAULT_SHARES))
    ctx.brake_shares = check_brakes(ctx.action_options.pop("brake_shares", DEFAULT_BRAKES))
    ctx.run_ups = check_run_ups(ctx.action_options.pop("run_up", DEFAULT_RUN_UPS))
    if undershoot > 0:  # a planned first shot of the full strategy: its score, too
        ctx.action_options["undershoot"] = undershoot
        ctx.action_options.setdefault("short_weight", SHORT_WEIGHT)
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
                "undershoot_deg": float(np.degrees(undershoot))}  # fmt: skip
    return Plan(sc.name, outcome.strategy, tuple(outcome.segments), tuple(outcome.pivots),
                tuple(tried), tuple(ctx.fallbacks), dataclasses.asdict(ctx.timings),
                tuple(ctx.robot.joint_names), params=ctx.params, scene_data=sc,
                attempts=tuple(ctx.attempts), settings=settings)  # fmt: skip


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
        raise TaskInfeasibleError(f"scene {sc.name!r}: theta0 = theta_d = "
                                  f"{np.rad2deg(sc.theta0):.2f} deg needs no pivot, but the "
                                  f"object cannot be carried to the goal: {e}") from None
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


def _context(scene, robot, params, method, seed, time_limit, cos_range, h, n_grid,
             options, stop_model="braking", timing_options=None,
             ahead=False) -> PlanningContext:  # fmt: skip
    """The checked planning context: the scene loaded, options defaulted from it; with
    ``ahead`` (braking stop model) the stop kernels start compiling before the robot loads."""
    from jaxpivot.task.scene import load_scene
    from jaxpivot.task.scene_records import Scene

    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    for name in ("theta0", "theta_d"):
        if not np.isfinite(getattr(scene, name)):
            raise InvalidInputError(f"scene {scene.name!r}: {name} must be a finite angle (rad), "
                                    f"got {getattr(scene, name)!r}")  # fmt: skip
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
