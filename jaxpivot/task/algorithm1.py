"""The integrated planner: the paper's Algorithms 1 and 2 (sec. V), end to end.

``plan_task(scene)`` moves the gripper from P_0 to P_f so that the object, held at theta0, swings
to theta_d when the arm stops:

1. Direction check (Algorithm 1): is the straight direction P_0 -> P_f concordant with the
   rotation, ``(d . r_perp > 0 and theta0 <= theta_d) or (d . r_perp <= 0 and theta0 > theta_d)``
   with r_perp at P_f?
2. If it is, plan the direct path (OMPL RRTConnect, or the scene's straight Cartesian line) and
   impose the timing law (Algorithm 2): g_p, alpha at P_f; the action (d*, omega0*); the final
   path direction; its planar projection; v* (eq. 10); ``time_path``; the feasibility check.
3. If the direction check fails, or the direct path ends in a direction outside the accepted
   |cos phi| range, or its trajectory is infeasible: a soft waypoint P_w at distance h from P_f
   along the direction of eq. 11 (and a second, different one if that fails).
4. If no waypoint works: split the path (eq. 12) at the point P_i whose motion direction
   transmits best, pivot there (action recomputed for the pose at P_i), and re-plan the last
   segment with the object at its new angle.

The outcome is a :class:`Strategy`. This module (with its parts
:mod:`jaxpivot.task.algorithm2`, Algorithm 2 and eq. 12, and :mod:`jaxpivot.task._context`) is
the only place that joins the pivot side (JAX) and the arm side (numpy).
Angles in rad, lengths in m, world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from typing import NamedTuple

import numpy as np

from jaxpivot.arm import transmission
from jaxpivot.errors import InvalidInputError, NotHeldError, TaskInfeasibleError
from jaxpivot.progress import progress
from jaxpivot.task._context import (
    CandidateFailed,
    PlanningContext,
    StageReporter,
    StopModel,
    plan_segment_path,
)
from jaxpivot.task._context import approach_waypoint as _approach_waypoint
from jaxpivot.task._context import pivot_position as _pivot_position
from jaxpivot.task.algorithm2 import pivot_at_end as _pivot_at_end
from jaxpivot.task.algorithm2 import split as _split
from jaxpivot.task.records import PivotEvent, Plan, Segment, WaypointAttempt
from jaxpivot.task.scene_records import WaypointKind

TORQUE_RESERVE = 0.95  # share of the effort limits the timing law may use by default


class Strategy(enum.StrEnum):
    """How Algorithm 1 reached the goal: ``Plan.strategy`` (plan.json holds its value).

    * ``DIRECT``: the path P_0 -> P_f, timed so the arm pivots the object at P_f.
    * ``WAYPOINT``: P_0 -> P_w -> P_f through a soft waypoint h from P_f (eq. 11).
    * ``SPLIT``: a pivot mid-path at the best-transmitting point P_i (eq. 12), then P_i -> P_f
      with the object at its new angle.
    """

    DIRECT = "direct"
    WAYPOINT = "waypoint"
    SPLIT = "split"


class TaskEnds(NamedTuple):
    """The task's two ends and Algorithm 1's direction check on them (world frame)."""

    q0: np.ndarray  # start joint vector, rad, (n,)
    qf: np.ndarray  # goal joint vector, rad, (n,)
    sign: float  # +1 for a positive rotation theta0 -> theta_d, else -1
    along_r_perp: float  # d . r_perp at P_f of the unit direction d = P_0 -> P_f
    concordant: bool  # the straight direction agrees with the rotation


class Outcome(NamedTuple):
    """A strategy that worked: its segments and pivot events, in order."""

    strategy: Strategy
    segments: list[Segment]
    pivots: list[PivotEvent]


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
            the robust choice's NoiseModel, default the paper's).
        stop_model: how the stop starts the swing, a :class:`~jaxpivot.task._context.StopModel`
            value: ``"braking"`` (default: the arm brakes to rest within its effort limits and
            the fingers open during the braking), ``"impulse"`` (instantaneous stop, momentum
            conserved) or ``"paper"`` (instantaneous stop, eq. 6).
        timing_options: extra keywords for ``jaxpivot.timing.law.time_path`` (default: 95 %
            of the URDF's effort limits, ``TORQUE_RESERVE``, leaving the tracking controller
            and the object's own load a reserve; ``{"torque_limits": None}`` drops them).

    Returns:
        :class:`jaxpivot.task.records.Plan` (``strategy`` a :class:`Strategy`).

    Raises:
        InvalidInputError: a bad option, a non-finite object angle, or a finger distance of the
            scene's ``d_set`` that is not below the object's d0 (NotHeldError).
        UnreachablePoseError, StartInCollisionError, GoalInCollisionError: bad scene poses.
        TaskInfeasibleError: no strategy worked; the message lists every fallback and why.
    """
    t_total = time.perf_counter()
    ctx = _context(scene, robot, params, method, seed, time_limit, cos_phi_range, h, n_grid,
                   action_options, stop_model, timing_options)  # fmt: skip
    sc = ctx.scene
    tried: list[WaypointAttempt] = []
    with progress(None, f"plan {sc.name}") as bar:
        ctx.stages = StageReporter(bar)
        ctx.stages.enter("start and goal (IK)")
        ends = _task_ends(ctx)
        outcome = _first_strategy(ctx, ends, tried, allow_waypoints, allow_split)
        ctx.stages.enter(f"done: {outcome.strategy}" if outcome else "no plan")
    ctx.timings.total = time.perf_counter() - t_total
    if outcome is None:
        raise TaskInfeasibleError(
            f"scene {sc.name!r}: no plan rotates the object from {np.rad2deg(sc.theta0):.2f} to "
            f"{np.rad2deg(sc.theta_d):.2f} deg; tried: " + "; ".join(ctx.fallbacks)
        )
    return Plan(sc.name, outcome.strategy, tuple(outcome.segments), tuple(outcome.pivots),
                tuple(tried), tuple(ctx.fallbacks), dataclasses.asdict(ctx.timings),
                tuple(ctx.robot.joint_names), params=ctx.params, scene_data=sc)  # fmt: skip


def _task_ends(ctx: PlanningContext) -> TaskEnds:
    """Resolve start and goal to collision-free joint vectors and check the direction."""
    from jaxpivot.path.check import TimedChecker, resolve_target

    sc, rb = ctx.scene, ctx.robot
    check = TimedChecker(rb, ctx.checker, sc.theta0)
    q0 = resolve_target(rb, check, sc.start.value, n_seeds=8, seed=ctx.seed, what="start")
    qf = resolve_target(rb, check, sc.goal.value, q_seed=q0, n_seeds=8, seed=ctx.seed)
    p0, pf = _pivot_position(rb, q0), _pivot_position(rb, qf)
    sign = 1.0 if sc.theta_d >= sc.theta0 else -1.0
    r_perp_f = rb.r_perp(qf, sc.theta0)
    d_hat = pf - p0
    dist = float(np.linalg.norm(d_hat))
    dot = float(d_hat @ r_perp_f)
    concordant = dist > 1e-9 and (
        (dot > 0 and sc.theta0 <= sc.theta_d) or (dot <= 0 and sc.theta0 > sc.theta_d)
    )
    return TaskEnds(q0, qf, sign, dot / max(dist, 1e-12), concordant)


def _first_strategy(ctx: PlanningContext, ends: TaskEnds, tried: list[WaypointAttempt],
                    allow_waypoints: bool, allow_split: bool) -> Outcome | None:  # fmt: skip
    """Algorithm 1's order: direct, then waypoints (eq. 11), then the split (eq. 12).

    Appends each waypoint tried to ``tried`` and each failure to ``ctx.fallbacks``.
    """
    direct_path, outcome = None, None
    if ends.concordant or not allow_waypoints:
        direct_path, outcome = _try_direct(ctx, ends)
    else:
        ctx.fallbacks.append(
            f"direction check failed: P0->Pf has d.r_perp = {ends.along_r_perp:+.3f} for a "
            f"{'positive' if ends.sign > 0 else 'negative'} rotation; adding a waypoint (eq. 11)"
        )
    if outcome is None and allow_waypoints:
        outcome = _try_waypoints(ctx, ends, tried)
    if outcome is None and allow_split:
        outcome = _try_split(ctx, ends, direct_path)
    return outcome


def _try_direct(ctx: PlanningContext, ends: TaskEnds) -> tuple[np.ndarray | None, Outcome | None]:
    """The direct path and, if it can be timed to pivot at P_f, the outcome."""
    ctx.stages.enter("direct")
    path = None
    try:
        path = plan_segment_path(ctx, ends.q0, ends.qf, ctx.scene.theta0)
        segments, pivots = _pivot_at_end(ctx, path, ctx.scene.theta0, 0.0)
    except CandidateFailed as e:
        ctx.fallbacks.append(f"direct path: {e}")
        return path, None
    return path, Outcome(Strategy.DIRECT, segments, pivots)


def _try_waypoints(ctx: PlanningContext, ends: TaskEnds,
                   tried: list[WaypointAttempt]) -> Outcome | None:  # fmt: skip
    """Up to two waypoints P_w (eq. 11), in the scene's order; the first that works."""
    for kind, u in _waypoint_directions(ctx, ends.qf, ends.sign)[:2]:
        ctx.stages.enter(f"waypoint {kind}")
        attempt, result = _try_waypoint(ctx, ends.q0, ends.qf, kind, u)
        tried.append(attempt)
        if result is not None:
            return Outcome(Strategy.WAYPOINT, *result)
        ctx.fallbacks.append(f"waypoint {kind} at {np.round(attempt.position, 3).tolist()}: "
                             f"{attempt.status} ({attempt.reason})")  # fmt: skip
    return None


def _try_split(ctx: PlanningContext, ends: TaskEnds, direct_path) -> Outcome | None:
    """The split of eq. 12 on the direct path (planned now if it was not)."""
    ctx.stages.enter("split (eq. 12)")
    try:
        base = (direct_path if direct_path is not None
                else plan_segment_path(ctx, ends.q0, ends.qf, ctx.scene.theta0))  # fmt: skip
        return Outcome(Strategy.SPLIT, *_split(ctx, base, ends.qf))
    except CandidateFailed as e:
        ctx.fallbacks.append(f"split path (eq. 12): {e}")
        return None


# ---------------------------------------------------------------------------------------------
# set-up


def _context(scene, robot, params, method, seed, time_limit, cos_range, h, n_grid,
             options, stop_model="braking", timing_options=None) -> PlanningContext:  # fmt: skip
    """The checked planning context: the scene loaded, options defaulted from it."""
    from jaxpivot.task.scene import load_scene
    from jaxpivot.task.scene_records import Scene

    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    for name in ("theta0", "theta_d"):
        if not np.isfinite(getattr(scene, name)):
            raise InvalidInputError(f"scene {scene.name!r}: {name} must be a finite angle (rad), "
                                    f"got {getattr(scene, name)!r}")  # fmt: skip
    if robot is None:
        from jaxpivot.arm.robot import shared_robot

        robot = shared_robot(scene.robot, scene.arm)
    integ, planner = scene.integration, scene.planner
    cos_range = tuple(integ.cos_phi_range if cos_range is None else cos_range)
    if not (len(cos_range) == 2 and 0.0 <= cos_range[0] < cos_range[1] <= 1.0):
        raise InvalidInputError(f"cos_phi_range must be (lo, hi) with 0 <= lo < hi <= 1, "
                                f"got {cos_range!r}")  # fmt: skip
    h = float(integ.h if h is None else h)
    if not (np.isfinite(h) and h > 0):
        raise InvalidInputError(f"waypoint distance h must be > 0 m, got {h!r}")
    params = scene.object.params if params is None else params
    _check_fingers_hold(scene, params)
    try:
        stop_model = StopModel(stop_model)
    except ValueError:
        raise InvalidInputError(f"stop_model must be one of {[m.value for m in StopModel]}, "
                                f"got {stop_model!r}") from None  # fmt: skip
    timing = dict(timing_options or {})
    timing.setdefault("torque_limits", TORQUE_RESERVE * np.asarray(robot.effort_limits, float))
    return PlanningContext(
        scene=scene, robot=robot, checker=scene.collision_checker(robot), params=params,
        method=method or integ.action_method, seed=int(planner.seed if seed is None else seed),
        time_limit=float(planner.time_limit if time_limit is None else time_limit),
        cos_range=cos_range, h=h, n_grid=int(n_grid), action_options=dict(options or {}),
        stop_model=stop_model, timing_options=timing,
    )  # fmt: skip


def _check_fingers_hold(scene, params) -> None:
    """Every finger distance of the scene's ``d_set`` must be below d0 (m), else the object is
    not held; checked before any path is planned (``params`` may override the scene's d0)."""
    d0 = float(np.min(np.asarray(params.d0, float)))
    loose = [d for d in scene.integration.d_set if not d < d0]
    if loose:
        raise NotHeldError(f"scene {scene.name!r}: finger distances {loose} m of d_set do not hold "
                           f"the object: each must be < d0 = {d0:g} m")  # fmt: skip


def _waypoint_directions(ctx: PlanningContext, qf,
                         sign: float) -> list[tuple[WaypointKind, np.ndarray]]:  # fmt: skip
    """Candidate unit directions u from P_f to P_w (eq. 11), in the scene's order of preference.

    ``"eq11"``: the in-plane optimum u_p = -sign * r_perp(theta0) at P_f (the motion P_w -> P_f
    is then along +-r_perp, |cos phi'| = 1). ``"up"``: straight up in the world (an approach from
    above, e.g. into a cup), kept only if its motion direction is concordant and within range.
    """
    sc, rb = ctx.scene, ctx.robot
    R = rb.plane_frame(qf)[:3, :3]
    r_perp = rb.r_perp(qf, sc.theta0)
    found = []
    for kind in sc.integration.waypoints:
        u = -sign * r_perp if kind == WaypointKind.EQ11 else np.array([0.0, 0.0, 1.0])
        try:
            c = transmission.cos_phi(-u, R, sc.theta0)
        except InvalidInputError:
            continue
        if transmission.direction_acceptable(c, sign, ctx.cos_range):
            found.append((kind, u / np.linalg.norm(u)))
    return found


def _try_waypoint(ctx: PlanningContext, q0, qf, kind: WaypointKind, u):
    """Plan P_0 -> P_w -> P_f and time it; returns (WaypointAttempt, result or None), the
    result being ([Segment], [PivotEvent]) as from ``pivot_at_end``.

    The waypoint is soft: first a joint-space waypoint that ends the path in the best
    transmitting joint direction (:func:`_approach_waypoint`), then the pose P_w itself (IK).
    """
    sc, rb = ctx.scene, ctx.robot
    pose_w = rb.gripper_pose(qf)
    pose_w[:3, 3] += ctx.h * u
    pw = tuple(float(x) for x in (_pivot_position(rb, qf) + ctx.h * u))
    R = rb.plane_frame(qf)[:3, :3]
    c = float(transmission.cos_phi(-u, R, sc.theta0))
    reasons = []
    for target in (_approach_waypoint(ctx, qf, u), pose_w):
        if target is None:
            reasons.append("joint-space approach leaves the joint limits")
            continue
        try:
            path = plan_segment_path(ctx, q0, qf, sc.theta0, waypoints=[target])
            out = _pivot_at_end(ctx, path, sc.theta0, 0.0)
        except CandidateFailed as e:
            reasons.append(str(e))
            continue
        return WaypointAttempt(pw, tuple(u), c, kind, "used"), out
    return WaypointAttempt(pw, tuple(u), c, kind, "failed", "; ".join(reasons)), None
