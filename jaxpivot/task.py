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

This module is the only one that joins the pivot side (JAX) and the arm side (numpy).
Angles in rad, lengths in m, world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from . import transmission
from .errors import (
    InvalidInputError,
    JaxPivotError,
    TaskInfeasibleError,
)
from .plan import PivotEvent, Plan, Segment, WaypointAttempt

_SPLIT_CANDIDATES = 6  # eq. 12 points tried, best first
_SWING_CHECKS = 12  # object angles checked for collisions during the swing
_MIN_PLANAR = 0.25  # smallest share of the final velocity that must lie in the rotation plane


@dataclasses.dataclass
class _Ctx:
    scene: object
    robot: object
    checker: object
    params: object
    method: str
    seed: int
    time_limit: float
    cos_range: tuple[float, float]
    h: float
    n_grid: int
    action_options: dict
    timings: dict
    fallbacks: list


class _Fail(Exception):
    """A candidate (path, waypoint, split point) that did not work; the reason is recorded."""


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
        scene: a :class:`jaxpivot.scene.Scene`, a scene file path, or a built-in scene name.
        robot: a loaded robot (default: the scene's robot, loaded once and cached).
        params: object parameters overriding the scene's (e.g. an on-line friction estimate).
        method: action solver (``"robust"`` default, ``"refine"``, ``"grid"``, ``"qlearning"``).
        seed: planner/IK/Monte-Carlo seed (default: the scene's).
        time_limit: RRTConnect time per planned segment, s (default: the scene's).
        cos_phi_range: accepted |cos phi| range (default: the scene's, paper (0.5, 1)).
        h: waypoint distance from P_f, m (default: the scene's, paper 0.3).
        n_grid: timing-law grid size.
        allow_waypoints, allow_split: switch fallbacks off (for experiments).
        action_options: extra keywords for ``jaxpivot.actions.solve_action``.

    Returns:
        :class:`jaxpivot.plan.Plan`.

    Raises:
        UnreachablePoseError, StartInCollisionError, GoalInCollisionError: bad scene poses.
        TaskInfeasibleError: no strategy worked; the message lists every fallback and why.
    """
    t_total = time.perf_counter()
    ctx = _context(scene, robot, params, method, seed, time_limit, cos_phi_range, h, n_grid,
                   action_options)  # fmt: skip
    sc, rb = ctx.scene, ctx.robot
    from .pathcheck import TimedChecker, resolve_target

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
            direct_path = _plan(ctx, q0, qf, sc.theta0)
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
            base = direct_path if direct_path is not None else _plan(ctx, q0, qf, sc.theta0)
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
                tuple(ctx.fallbacks), dict(ctx.timings), tuple(rb.joint_names))  # fmt: skip


# ---------------------------------------------------------------------------------------------
# set-up


def _context(scene, robot, params, method, seed, time_limit, cos_range, h, n_grid, options):
    from .scene import Scene, load_scene

    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    if robot is None:
        from .robot import shared_robot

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


def _pivot_position(robot, q) -> np.ndarray:
    return robot.plane_frame(q)[:3, 3].copy()


# ---------------------------------------------------------------------------------------------
# paths


def _plan(ctx, q_a, q_b, theta, *, line: bool | None = None, waypoints=(), to_goal=True):
    """A checked joint path from q_a to the goal q_b with the object at ``theta``.

    Uses the scene's straight Cartesian line (``planner.path = "cartesian_line"``, no
    waypoints) or RRTConnect; with ``planner.final_approach`` the path ends with that straight
    move into the goal. Raises _Fail with the reason (waypoint failures included).
    """
    from .cartesian import plan_cartesian_line
    from .planning import plan_path

    rb, planner = ctx.robot, ctx.scene.planner
    t0 = time.perf_counter()
    if line is None:
        line = planner.path == "cartesian_line" and not waypoints
    try:
        if line:
            res = plan_cartesian_line(rb, ctx.checker, q_a, rb.gripper_pose(q_b),
                                      object_angle=theta)  # fmt: skip
            return np.asarray(res.q)
        approach = planner.final_approach if to_goal else None
        q_end, tail = q_b, None
        if approach is not None:
            q_end = _pre_approach(ctx, q_b, theta)
        res = plan_path(rb, ctx.checker, q_a, q_end, waypoints=list(waypoints),
                        object_angle=theta, time_limit=ctx.time_limit, seed=ctx.seed,
                        on_waypoint_failure="return")  # fmt: skip
        if res.status == "waypoint_failed":
            w = res.waypoints[0]
            raise _Fail(f"waypoint {w.status}: {w.message or w.status}")
        if approach is not None:
            tail = plan_cartesian_line(rb, ctx.checker, q_end, rb.gripper_pose(q_b),
                                       object_angle=theta)  # fmt: skip
            return np.vstack([res.q, np.asarray(tail.q)[1:]])
        return np.asarray(res.q)
    except JaxPivotError as e:
        raise _Fail(f"{type(e).__name__}: {e}") from None
    finally:
        ctx.timings["planning"] += time.perf_counter() - t0


def _pre_approach(ctx, qf, theta):
    """Joint vector at the start of the final approach (goal pose shifted by -approach)."""
    from .pathcheck import TimedChecker, resolve_target

    pose = ctx.robot.gripper_pose(qf)
    pose[:3, 3] -= np.asarray(ctx.scene.planner.final_approach)
    check = TimedChecker(ctx.robot, ctx.checker, theta)
    return resolve_target(ctx.robot, check, pose, q_seed=qf, n_seeds=8, seed=ctx.seed,
                          what="pre-approach")  # fmt: skip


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


def _approach_waypoint(ctx, qf, u, scales=(1.0, 0.75, 0.5)):
    """A joint-space waypoint q_w whose straight joint line to q_f ends moving along -u.

    The line's direction is the velocity-limit-weighted pseudo-inverse of the wanted pivot
    direction, q' = W J^T (J W J^T)^-1 (-u) with W = diag(v_max^2): of the joint directions
    that move the pivot point along -u, the one that lets it move fastest within the joint
    velocity limits. Its length puts P_w about h from P_f. None if q_w leaves the limits.
    """
    rb = ctx.robot
    J = rb.jacobian(qf, point=rb.pivot_point)[:3]
    W = np.diag(np.asarray(rb.velocity_limits, float) ** 2)
    dq = W @ J.T @ np.linalg.solve(J @ W @ J.T, -u)
    dq /= np.linalg.norm(J @ dq)  # unit pivot speed per unit joint step
    for scale in scales:
        qw = qf - scale * ctx.h * dq
        if rb.in_limits(qw):
            return qw
    return None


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
            path = _plan(ctx, q0, qf, sc.theta0, waypoints=[target])
            out = _pivot_at_end(ctx, path, sc.theta0, 0.0)
        except _Fail as e:
            reasons.append(str(e))
            continue
        return WaypointAttempt(pw, tuple(u), c, kind, "used"), out
    return WaypointAttempt(pw, tuple(u), c, kind, "failed", "; ".join(reasons)), None


# ---------------------------------------------------------------------------------------------
# Algorithm 2: the pivot at the end of a path


def _end_motion(robot, path):
    """Pivot-point direction (3,) at the end of the spline through ``path`` and the ratio of
    the gripper-frame speed to the pivot-point speed there."""
    from .spline import JointSpline

    spl = JointSpline.from_waypoints(path)
    q1, dq1, _ = spl.derivatives(np.array([1.0]))
    vp = robot.jacobian(q1[0], point=robot.pivot_point)[:3] @ dq1[0]
    vg = robot.jacobian(q1[0])[:3] @ dq1[0]
    n = float(np.linalg.norm(vp))
    if n < 1e-12:
        raise _Fail("the pivot point does not move at the end of the path")
    return vp / n, float(np.linalg.norm(vg)) / n


def _solve(ctx, theta0, g_p, alpha, omega_cap, cos_phi):
    from .actions import solve_action

    t0 = time.perf_counter()
    integ = ctx.scene.integration
    omega_max = float(min(integ.omega_max, omega_cap))
    if omega_max <= 0:
        raise _Fail("the arm cannot move the pivot point in a transmitting direction here")
    options = dict(ctx.action_options)
    if ctx.method == "robust" and "noise" not in options:
        options["noise"] = _action_noise(cos_phi)
    try:
        act = solve_action(ctx.params, theta0, ctx.scene.theta_d, g_p, alpha, method=ctx.method,
                           d_set=integ.d_set, omega_max=omega_max, delta=integ.delta,
                           seed=ctx.seed, **options)  # fmt: skip
    finally:
        ctx.timings["action"] += time.perf_counter() - t0
    if not act.feasible:
        raise _Fail(f"no action within |omega0| <= {omega_max:.3g} rad/s lands within "
                    f"{np.rad2deg(integ.delta):.2f} deg of theta_d at g_p = {g_p:.3f}, "
                    f"alpha = {np.rad2deg(alpha):.1f} deg (nearest theta_f "
                    f"{np.rad2deg(act.theta_f):.2f} deg)")  # fmt: skip
    return act


def _action_noise(cos_phi):
    """The robust solver's noise at this stop: the paper's error sources (``NoiseModel.paper``)
    with the direction error on phi folded into the relative omega0 error,
    omega0 (1 + e_v) cos(phi + e_phi) / cos(phi) ~ omega0 (1 + e_v - tan(phi) e_phi)."""
    from .noise import NoiseModel
    from .robust import ActionNoise

    nm = NoiseModel.paper()
    tan = np.sqrt(max(1.0 - cos_phi**2, 0.0)) / max(abs(cos_phi), 1e-6)
    rel = float(np.hypot(nm.speed, tan * nm.direction))
    return ActionNoise(d_halfwidth=nm.finger_distance, omega_rel_std=rel, theta0_std=nm.theta0)


def _pivot_at_end(ctx, path, theta0, t_start, segment=0):
    """Time ``path`` so the arm stops at its end with the v* that pivots the object.

    Returns ([Segment], [PivotEvent]); raises _Fail with the reason otherwise.
    """
    from .timing import time_path

    rb, sc = ctx.robot, ctx.scene
    q_end = path[-1]
    R = rb.plane_frame(q_end)[:3, :3]
    g_p, alpha = rb.gravity_in_plane(q_end)
    sign = 1.0 if sc.theta_d >= theta0 else -1.0
    v_hat, g_ratio = _end_motion(rb, path)
    try:
        c = float(transmission.cos_phi(v_hat, R, theta0))
    except InvalidInputError as e:
        raise _Fail(f"final direction has no component in the rotation plane ({e})") from None
    _, planar = transmission.planar_projection(v_hat, R)
    if planar < _MIN_PLANAR:
        raise _Fail(f"final direction lies almost normal to the rotation plane (in-plane share "
                    f"{planar:.3f} < {_MIN_PLANAR})")
    if not transmission.direction_acceptable(c, sign, ctx.cos_range):
        raise _Fail(f"final direction has cos(phi) = {c:+.3f}, outside the accepted "
                    f"{'+' if sign > 0 else '-'}[{ctx.cos_range[0]}, {ctx.cos_range[1]}]")
    t0 = time.perf_counter()
    probe = time_path(rb, path, 0.0, n_grid=ctx.n_grid)
    ctx.timings["timing"] += time.perf_counter() - t0
    r = float(np.asarray(ctx.params.r))
    _, norm = transmission.planar_projection(v_hat, R)
    # the fastest pivot speed the limits allow -> the fastest omega0 (eqs. 7, 9)
    omega_cap = 0.98 * probe.max_end_speed / g_ratio * norm * abs(c) / r
    act = _solve(ctx, theta0, g_p, alpha, omega_cap, c)
    v_star = transmission.end_velocity(v_hat, R, theta0, r, float(act.omega0))
    speed = float(np.linalg.norm(v_star))
    t0 = time.perf_counter()
    traj = time_path(rb, path, speed * g_ratio, n_grid=ctx.n_grid)
    ctx.timings["timing"] += time.perf_counter() - t0
    if not traj.feasible:
        raise _Fail(f"timing law infeasible ({traj.reason}): {traj.message}")
    _check_swing(ctx, q_end, theta0, float(act.theta_f))
    seg = Segment(traj, theta0, path, True, t_start)
    piv = PivotEvent(
        theta0=theta0, theta_d=sc.theta_d, d=float(act.d), omega0=float(act.omega0),
        g_p=float(g_p), alpha=float(alpha), theta_f=float(act.theta_f), v_star=v_star,
        cos_phi=c, phi=_signed_phi(v_hat, R, theta0), q_stop=q_end.copy(),
        position=_pivot_position(rb, q_end), t_stop=t_start + float(traj.duration),
        segment=segment, r_perp=rb.r_perp(q_end, theta0), gripper_end_speed=speed * g_ratio,
        action=act,
    )  # fmt: skip
    return [seg], [piv]


def _signed_phi(v, R, theta) -> float:
    """Angle from r_perp to the planar velocity, rad in (-pi, pi], counter-clockwise about the
    plane's z axis (cos of it is eq. 7's cos phi)."""
    x, y = (R.T @ np.asarray(v, float))[:2]
    rx, ry = -np.sin(theta), np.cos(theta)
    return float(np.arctan2(rx * y - ry * x, rx * x + ry * y))


def _check_swing(ctx, q, theta0, theta_f):
    """The object must not hit anything while it swings from theta0 to theta_f at pose q."""
    for th in np.linspace(theta0, theta_f, _SWING_CHECKS):
        if not ctx.checker.is_free(q, object_angle=float(th)):
            raise _Fail(f"the object would collide while swinging through "
                        f"{np.rad2deg(th):.1f} deg at the stop pose")


# ---------------------------------------------------------------------------------------------
# eq. 12: split the path


def _success(pivot) -> float:
    """The action's estimated success probability (robust), else its margin as a proxy."""
    p = getattr(pivot.action, "success_probability", None)
    if p is not None and np.isfinite(p):
        return float(p)
    m = getattr(pivot.action, "margin", 0.0)
    return float(m) if m is not None and np.isfinite(m) else 0.0


def _split(ctx, path, qf):
    """Pivot mid-path at the point that transmits best, then re-plan the rest (Algorithm 2)."""
    from .timing import time_path

    rb, sc = ctx.robot, ctx.scene
    theta0 = sc.theta0
    sign = 1.0 if sc.theta_d >= theta0 else -1.0
    n = len(path)
    if n < 8:
        raise _Fail(f"the path has only {n} points; nothing to split")
    try:
        v_end, _ = _end_motion(rb, path)
        end_score = abs(transmission.cos_phi(v_end, rb.plane_frame(path[-1])[:3, :3], theta0))
    except (_Fail, InvalidInputError):
        end_score = 0.0
    scores = np.full(n, -np.inf)
    for i in range(2, n - 3):
        v = rb.jacobian(path[i], point=rb.pivot_point)[:3] @ (path[i + 1] - path[i - 1])
        if np.linalg.norm(v) < 1e-9:
            continue
        try:
            c = transmission.cos_phi(v, rb.plane_frame(path[i])[:3, :3], theta0)
        except InvalidInputError:
            continue
        if transmission.direction_acceptable(c, sign, ctx.cos_range):
            scores[i] = abs(c)
    order = [i for i in np.argsort(-scores) if np.isfinite(scores[i]) and scores[i] > end_score]
    picked: list[int] = []
    for i in order:  # best first, spread along the path
        if all(abs(i - j) > n // 20 for j in picked):
            picked.append(int(i))
        if len(picked) == _SPLIT_CANDIDATES:
            break
    if not picked:
        raise _Fail(f"no path point transmits better than the end (|cos phi| = {end_score:.3f})")
    reasons, found = [], []
    for i in picked:
        # the path as planned up to P_i, and the same stop reached by a joint-space approach
        # that moves the pivot point along r_perp as fast as the velocity limits allow
        u = -sign * rb.r_perp(path[i], theta0)
        q_a = _approach_waypoint(ctx, path[i], u, scales=(0.5, 0.3))
        variants = [path[: i + 1]]
        if q_a is not None:
            try:
                variants.append(_plan(ctx, path[0], path[i], theta0, waypoints=[q_a],
                                      line=False, to_goal=False))  # fmt: skip
            except _Fail as e:
                reasons.append(f"P_{i} approach: {e}")
        for seg_path in variants:
            try:
                segs, pivs = _pivot_at_end(ctx, seg_path, theta0, 0.0)
            except _Fail as e:
                reasons.append(f"P_{i}: {e}")
                continue
            found.append((_success(pivs[0]), i, segs, pivs))
    # the action recomputed at each P_i (eq. 12 ranks by direction); keep the likeliest success
    for _, i, segs, pivs in sorted(found, key=lambda f: -f[0]):
        theta_after = pivs[0].theta_f
        try:
            rest = _plan(ctx, path[i], qf, theta_after, line=False)
            t0 = time.perf_counter()
            traj = time_path(rb, rest, 0.0, n_grid=ctx.n_grid)
            ctx.timings["timing"] += time.perf_counter() - t0
            if not traj.feasible:
                raise _Fail(f"last segment: timing law infeasible ({traj.message})")
        except _Fail as e:
            reasons.append(f"P_{i}: {e}")
            continue
        segs.append(Segment(traj, theta_after, rest, False, pivs[0].t_stop))
        if reasons:
            ctx.fallbacks.append("split points rejected: " + "; ".join(reasons))
        return segs, pivs
    raise _Fail("every split point failed: " + "; ".join(reasons))
