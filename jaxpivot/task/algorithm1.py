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

This module (with its parts `jaxpivot.task.algorithm2`, Algorithm 2 and eq. 12, and
`jaxpivot.task._context`)
is the only place that joins the pivot side (JAX) and the arm side (numpy).
Angles in rad, lengths in m, world = robot base frame.
"""


import time

import numpy as np

from jaxpivot.arm import transmission
from jaxpivot.errors import InvalidInputError, TaskInfeasibleError
from jaxpivot.task._context import Ctx as _Ctx
from jaxpivot.task._context import Fail as _Fail
from jaxpivot.task._context import approach_waypoint as _approach_waypoint
from jaxpivot.task._context import pivot_position as _pivot_position
from jaxpivot.task._context import plan_segment_path
from jaxpivot.task.algorithm2 import pivot_at_end as _pivot_at_end
from jaxpivot.task.algorithm2 import split as _split
from jaxpivot.task.records import Plan, WaypointAttempt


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
) -> Plan:
    """Plan a task (Algorithms 1 and 2): segments, pivot event(s) and the strategy used.

    Args:
        scene: a :class:`jaxpivot.task.scene.Scene`, a scene file path, or a built-in scene name.
        robot: a loaded robot (default: the scene's robot, loaded once and cached).
        params: object parameters overriding the scene's (e.g. an on-line friction estimate).
        method: action solver (``"robust"`` default, ``"refine"``, ``"grid"``, ``"qlearning"``).
        seed: planner/IK/Monte-Carlo seed (default: the scene's).
        time_limit: RRTConnect time per planned segment, s (default: the scene's).
        cos_phi_range: accepted |cos phi| range (default: the scene's, paper (0.5, 1)).
        h: waypoint distance from P_f, m (default: the scene's, paper 0.3).
        n_grid: timing-law grid size.
        allow_waypoints, allow_split: switch fallbacks off (for experiments).
        action_options: extra keywords for ``jaxpivot.action.solve.solve_action``.

    Returns:
        :class:`jaxpivot.task.records.Plan`.

    Raises:
        UnreachablePoseError, StartInCollisionError, GoalInCollisionError: bad scene poses.
        TaskInfeasibleError: no strategy worked; the message lists every fallback and why.
    """
    t_total = time.perf_counter()
    ctx = _context(scene, robot, params, method, seed, time_limit, cos_phi_range, h, n_grid,
                   action_options)  # fmt: skip
    sc, rb = ctx.scene, ctx.robot
    from jaxpivot.path.check import TimedChecker, resolve_target

    check = TimedChecker(rb, ctx.checker, sc.theta0)
    q0 = resolve_target(rb, check, sc.start.value, n_seeds=8, seed=ctx.seed, what="start")
    qf = resolve_target(rb, check, sc.goal.value, q_seed=q0, n_seeds=8, seed=ctx.seed)
    p0, pf = _pivot_position(rb, q0), _pivot_position(rb, qf)
    sign = 1.0 if sc.theta_d >= sc.theta0 else -1.0
    r_perp_f = rb.r_perp(qf, sc.theta0)
    d_hat = pf - p0
    dist = float(np.linalg.norm(d_hat))
    concordant = dist > 1e-9 and (
        (float(d_hat @ r_perp_f) > 0 and sc.theta0 <= sc.theta_d)
        or (float(d_hat @ r_perp_f) <= 0 and sc.theta0 > sc.theta_d)
    )
    tried: list[WaypointAttempt] = []
    direct_path = None
    result = None
    if concordant or not allow_waypoints:
        try:
            direct_path = plan_segment_path(ctx, q0, qf, sc.theta0)
            result = _pivot_at_end(ctx, direct_path, sc.theta0, 0.0)
            strategy = "direct"
        except _Fail as e:
            ctx.fallbacks.append(f"direct path: {e}")
    else:
        ctx.fallbacks.append(
            "direction check failed: P0->Pf has d.r_perp = "
            f"{float(d_hat @ r_perp_f) / max(dist, 1e-12):+.3f} for a "
            f"{'positive' if sign > 0 else 'negative'} rotation; adding a waypoint (eq. 11)"
        )
    if result is None and allow_waypoints:
        for kind, u in _waypoint_directions(ctx, qf, sign)[:2]:
            attempt, out = _try_waypoint(ctx, q0, qf, kind, u)
            tried.append(attempt)
            if out is not None:
                result, strategy = out, "waypoint"
                break
            ctx.fallbacks.append(f"waypoint {kind} at {np.round(attempt.position, 3).tolist()}: "
                                 f"{attempt.status} ({attempt.reason})")  # fmt: skip
    if result is None and allow_split:
        try:
            base = (direct_path if direct_path is not None
                    else plan_segment_path(ctx, q0, qf, sc.theta0))
            result, strategy = _split(ctx, base, qf), "split"
        except _Fail as e:
            ctx.fallbacks.append(f"split path (eq. 12): {e}")
    ctx.timings["total"] = time.perf_counter() - t_total
    if result is None:
        raise TaskInfeasibleError(
            f"scene {sc.name!r}: no plan rotates the object from {np.rad2deg(sc.theta0):.2f} to "
            f"{np.rad2deg(sc.theta_d):.2f} deg; tried: " + "; ".join(ctx.fallbacks)
        )
    segments, pivots = result
    return Plan(sc.name, strategy, tuple(segments), tuple(pivots), tuple(tried),
                tuple(ctx.fallbacks), dict(ctx.timings), tuple(rb.joint_names),
                params=ctx.params, scene_data=sc)  # fmt: skip


# ---------------------------------------------------------------------------------------------
# set-up


def _context(scene, robot, params, method, seed, time_limit, cos_range, h, n_grid, options):
    from jaxpivot.task.scene import Scene, load_scene

    if not isinstance(scene, Scene):
        scene = load_scene(scene)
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
    return _Ctx(
        scene=scene, robot=robot, checker=scene.collision_checker(robot),
        params=scene.object.params if params is None else params,
        method=method or integ.action_method, seed=int(planner.seed if seed is None else seed),
        time_limit=float(planner.time_limit if time_limit is None else time_limit),
        cos_range=cos_range, h=h, n_grid=int(n_grid), action_options=dict(options or {}),
        timings={"action": 0.0, "planning": 0.0, "timing": 0.0}, fallbacks=[],
    )  # fmt: skip


def _waypoint_directions(ctx, qf, sign):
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
        u = -sign * r_perp if kind == "eq11" else np.array([0.0, 0.0, 1.0])
        try:
            c = transmission.cos_phi(-u, R, sc.theta0)
        except InvalidInputError:
            continue
        if transmission.direction_acceptable(c, sign, ctx.cos_range):
            found.append((kind, u / np.linalg.norm(u)))
    return found


def _try_waypoint(ctx, q0, qf, kind, u):
    """Plan P_0 -> P_w -> P_f and time it; returns (WaypointAttempt, result or None).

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
        except _Fail as e:
            reasons.append(str(e))
            continue
        return WaypointAttempt(pw, tuple(u), c, kind, "used"), out
    return WaypointAttempt(pw, tuple(u), c, kind, "failed", "; ".join(reasons)), None
