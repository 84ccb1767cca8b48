"""Algorithm 2 of the integrated planner: the pivot at the end of a path, and the split (eq. 12).

``pivot_at_end`` times a path so that the arm stops at its end with the velocity v* (eq. 10)
that starts the chosen pivoting action; ``split`` pivots mid-path where the motion direction
transmits best and re-plans the rest. Both raise ``Fail`` with the reason when they cannot.
Angles in rad, lengths in m, world = robot base frame.
"""

from __future__ import annotations

import time

import numpy as np

from jaxpivot.arm import transmission
from jaxpivot.errors import InvalidInputError
from jaxpivot.task._context import Fail as _Fail
from jaxpivot.task._context import approach_waypoint as _approach_waypoint
from jaxpivot.task._context import pivot_position as _pivot_position
from jaxpivot.task._context import plan_segment_path
from jaxpivot.task.records import PivotEvent, Segment

_SPLIT_CANDIDATES = 6  # eq. 12 points tried, best first
_SWING_CHECKS = 12  # object angles checked for collisions during the swing
_MIN_PLANAR = 0.25  # smallest share of the final velocity that must lie in the rotation plane


# ---------------------------------------------------------------------------------------------
# the pivot at the end of a path


def _end_motion(robot, path):
    """Pivot-point direction (3,) at the end of the spline through ``path`` and the ratio of
    the gripper-frame speed to the pivot-point speed there."""
    from jaxpivot.timing.law import path_end_velocity

    vp = path_end_velocity(robot, path, point=robot.pivot_point)
    vg = path_end_velocity(robot, path)
    n = float(np.linalg.norm(vp))
    if n < 1e-12:
        raise _Fail("the pivot point does not move at the end of the path")
    return vp / n, float(np.linalg.norm(vg)) / n


def _solve(ctx, theta0, g_p, alpha, omega_cap, cos_phi):
    from jaxpivot.action.solve import solve_action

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
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.action.robust import ActionNoise

    nm = NoiseModel.paper()
    tan = np.sqrt(max(1.0 - cos_phi**2, 0.0)) / max(abs(cos_phi), 1e-6)
    rel = float(np.hypot(nm.speed, tan * nm.direction))
    return ActionNoise(d_halfwidth=nm.finger_distance, omega_rel_std=rel, theta0_std=nm.theta0)


def pivot_at_end(ctx, path, theta0, t_start, segment=0):
    """Time ``path`` so the arm stops at its end with the v* that pivots the object.

    Returns ([Segment], [PivotEvent]); raises _Fail with the reason otherwise.
    """
    from jaxpivot.timing.law import time_path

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


def split(ctx, path, qf):
    """Pivot mid-path at the point that transmits best, then re-plan the rest (Algorithm 2)."""
    from jaxpivot.timing.law import time_path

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
                variants.append(plan_segment_path(ctx, path[0], path[i], theta0, waypoints=[q_a],
                                      line=False, to_goal=False))  # fmt: skip
            except _Fail as e:
                reasons.append(f"P_{i} approach: {e}")
        for seg_path in variants:
            try:
                segs, pivs = pivot_at_end(ctx, seg_path, theta0, 0.0)
            except _Fail as e:
                reasons.append(f"P_{i}: {e}")
                continue
            found.append((_success(pivs[0]), i, segs, pivs))
    # the action recomputed at each P_i (eq. 12 ranks by direction); keep the likeliest success
    for _, i, segs, pivs in sorted(found, key=lambda f: -f[0]):
        theta_after = pivs[0].theta_f
        try:
            rest = plan_segment_path(ctx, path[i], qf, theta_after, line=False)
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
