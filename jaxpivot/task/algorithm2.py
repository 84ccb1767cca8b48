"""Algorithm 2 of the integrated planner: the pivot at the end of a path, and the split (eq. 12).

``pivot_at_end`` times a path so that the arm stops at its end with the velocity v* (eq. 10)
that starts the chosen pivoting action; ``split`` pivots mid-path where the motion direction
transmits best and re-plans the rest. Both raise ``CandidateFailed`` with the reason when they
cannot (its subclass ``TimingInfeasible`` when the arm's limits are what fails: the planner then
re-plans the path with a new seed, sec. V-C).
Angles in rad, lengths in m, world = robot base frame.
"""

from __future__ import annotations

import time

import numpy as np

from jaxpivot.arm import transmission
from jaxpivot.errors import InvalidInputError
from jaxpivot.task._context import (
    CandidateFailed,
    PlanningContext,
    StopModel,
    TimingInfeasible,
    end_direction,
    plan_segment_path,
    signed_phi,
    timed_path,
)
from jaxpivot.task._context import approach_waypoint as _approach_waypoint
from jaxpivot.task._context import pivot_position as _pivot_position
from jaxpivot.task.braking import (
    finish_braking,
    pivot_with_braking,
    prepare_braking,
    release_command,
)
from jaxpivot.task.choices import SplitRule
from jaxpivot.task.records import GripperEvent, PivotEvent, Segment
from jaxpivot.task.split_search import SplitCandidate, by_promise, mark
from jaxpivot.task.split_search import success_estimate as _success_estimate

_SPLIT_CANDIDATES = 6  # eq. 12 points tried, best first
_SWING_CHECKS = 12  # object angles checked for collisions during the swing
# turned pivot poses (jaxpivot.task.pivot_pose) are tried at the best eq.-12 point and at these
# shares of the path's length: the best-transmitting points may lie where no turned pose is
# reachable (exp3: high up, the head in the way), and the run-up sets the direction anyway
_TURN_SHARES = (0.5, 0.75)


# ---------------------------------------------------------------------------------------------
# the pivot at the end of a path


def _action_at_stop(ctx: PlanningContext, theta0, g_p, alpha, omega_cap, cos_phi):
    """The pivoting action (d*, omega0*) from theta0 to theta_d at this stop, |omega0| capped
    at what the arm can start (rad/s); raises CandidateFailed when none lands within delta
    (TimingInfeasible when the arm's cap, not the scene's omega_max, was the bound)."""
    from jaxpivot.action.solve import solve_action

    t0 = time.perf_counter()
    integ = ctx.scene.integration
    omega_max = float(min(integ.omega_max, omega_cap))
    if omega_max <= 0:
        raise CandidateFailed("the arm cannot move the pivot point in a transmitting direction "
                              "here")
    options = dict(ctx.action_options)
    if ctx.method == "robust" and "noise" not in options:
        options["noise"] = _action_noise(cos_phi)
    try:
        act = solve_action(ctx.params, theta0, ctx.scene.theta_d, g_p, alpha, method=ctx.method,
                           d_set=integ.d_set, omega_max=omega_max, delta=integ.delta,
                           seed=ctx.seed, **options)  # fmt: skip
    finally:
        ctx.timings.action += time.perf_counter() - t0
    if not act.feasible:
        # the arm's limits capped omega0 below the scene's bound: v* exceeds them (sec. V-C)
        fail = TimingInfeasible if omega_cap < integ.omega_max else CandidateFailed
        raise fail(f"no action within |omega0| <= {omega_max:.3g} rad/s lands within "
                    f"{np.rad2deg(integ.delta):.2f} deg of theta_d at g_p = {g_p:.3f}, "
                    f"alpha = {np.rad2deg(alpha):.1f} deg (nearest theta_f "
                    f"{np.rad2deg(act.theta_f):.2f} deg)")  # fmt: skip
    return act


def _action_noise(cos_phi):
    """The robust solver's noise at this stop: the paper's error sources (``NoiseModel.paper``)
    with the direction error on phi folded into the relative omega0 error,
    omega0 (1 + e_v) cos(phi + e_phi) / cos(phi) ~ omega0 (1 + e_v - tan(phi) e_phi)."""
    from jaxpivot.action.noise import NoiseModel

    nm = NoiseModel.paper()
    tan = np.sqrt(max(1.0 - cos_phi**2, 0.0)) / max(abs(cos_phi), 1e-6)
    rel = float(np.hypot(nm.speed, tan * nm.direction))
    return NoiseModel(finger_distance=nm.finger_distance, speed=rel, theta0=nm.reading_std)


def pivot_at_end(ctx: PlanningContext, path, theta0: float, t_start: float,
                 segment: int = 0) -> tuple[list[Segment], list[PivotEvent]]:  # fmt: skip
    """Time ``path`` (N, n joint path, rad) so the arm stops at its end with the v* that pivots
    the object from ``theta0`` (rad) to theta_d; the segment starts at ``t_start`` (s).

    Returns ([Segment], [PivotEvent]); raises CandidateFailed with the reason otherwise.
    """

    if ctx.stop_model == StopModel.BRAKING:
        return pivot_with_braking(ctx, path, theta0, t_start, segment)
    rb, sc = ctx.robot, ctx.scene
    q_end = path[-1]
    g_p, alpha = rb.gravity_in_plane(q_end)
    end = end_direction(ctx, path, theta0)
    v_hat, g_ratio, c, R = end.v_hat, end.gripper_ratio, end.cos_phi, end.R
    probe = timed_path(ctx, path, 0.0, "timing (fastest stop)", reserve=False)
    r = float(np.asarray(ctx.params.r))
    _, norm = transmission.planar_projection(v_hat, R)
    # the fastest pivot speed the limits allow -> the fastest omega0 (eqs. 7, 9)
    ratio = _impulse_ratio(ctx, path, theta0) if ctx.stop_model == StopModel.IMPULSE else 1.0
    omega_cap = 0.98 * probe.max_end_speed / g_ratio * norm * abs(c) / r * ratio
    ctx.stages.step("action")
    act = _action_at_stop(ctx, theta0, g_p, alpha, omega_cap, c)
    v_star = transmission.end_velocity(v_hat, R, theta0, r, float(act.omega0)) / ratio
    speed = float(np.linalg.norm(v_star))
    traj = timed_path(ctx, path, speed * g_ratio, "timing", require="")
    _check_swing(ctx, q_end, theta0, float(act.theta_f))
    t_stop = t_start + float(traj.duration)
    seg = Segment(traj, theta0, path, True, t_start,
                  gripper_events=(release_command(rb, traj.duration, act.d),))
    piv = PivotEvent(
        theta0=theta0, theta_d=sc.theta_d, d=float(act.d), omega0=float(act.omega0),
        g_p=float(g_p), alpha=float(alpha), theta_f=float(act.theta_f), v_star=v_star,
        cos_phi=c, phi=signed_phi(v_hat, R, theta0), q_stop=q_end.copy(),
        position=_pivot_position(rb, q_end), t_stop=t_stop,
        segment=segment, r_perp=rb.r_perp(q_end, theta0), gripper_end_speed=speed * g_ratio,
        action=act, stop_model=str(ctx.stop_model),
        t_rest=t_stop + _swing_time(ctx, theta0, act, g_p, alpha),
    )  # fmt: skip
    return [seg], [piv]


def _swing_time(ctx: PlanningContext, theta0: float, act, g_p: float, alpha: float) -> float:
    """How long the object swings after an instantaneous stop with this action, s (eq. 1)."""
    from jaxpivot.pivot.dynamics import swing

    res = swing(ctx.params, theta0, float(act.omega0), float(act.d), float(g_p), float(alpha))
    t = float(res.t_stop)
    if not np.isfinite(t) or t < 0.0:
        raise CandidateFailed(f"the predicted swing has no finite rest time (t = {t!r} s)")
    return t


def _impulse_ratio(ctx: PlanningContext, path, theta0: float) -> float:
    """omega0 of an impulsive stop over the paper's eq.-6 omega0 for the same end velocity.

    Both are linear in the path speed at the end: the momentum balance about the pivot axis
    gives omega_g + (m r^2 / J) (v_P . r_perp) / r, eq. 6 gives (v_P . r_perp) / r, with v_P
    and the gripper's rate omega_g about the plane normal per unit path speed from the spline's
    end tangent. Raises CandidateFailed when the impulse would turn the object the wrong way.
    """
    from jaxpivot.pivot.forcing import impulse_omega, paper_omega
    from jaxpivot.timing.spline import JointSpline

    rb = ctx.robot
    q1, dq1, _ = JointSpline.from_waypoints(path).derivatives(np.array([1.0]))
    R = rb.plane_frame(q1[0])[:3, :3]
    J = rb.jacobian(q1[0], point=rb.pivot_point)
    v_perp = float((J[:3] @ dq1[0]) @ rb.r_perp(q1[0], theta0))  # m per unit path speed
    paper = float(paper_omega(ctx.params, v_perp))
    impulse = float(impulse_omega(ctx.params, v_perp, float((J[3:] @ dq1[0]) @ R[:, 2])))
    if paper == 0.0 or impulse / paper <= 0.0:
        raise CandidateFailed(f"an impulsive stop at the end of this path turns the object "
                              f"against eq. 6's direction (omega0 per unit speed {impulse:.3g} "
                              f"vs {paper:.3g} rad/s)")
    return impulse / paper


def _check_swing(ctx: PlanningContext, q, theta0: float, theta_f: float) -> None:
    """The object must not hit anything while it swings from theta0 to theta_f at pose q."""
    for th in np.linspace(theta0, theta_f, _SWING_CHECKS):
        if not ctx.checker.is_free(q, object_angle=float(th)):
            raise CandidateFailed(f"the object would collide while swinging through "
                                  f"{np.rad2deg(th):.1f} deg at the stop pose")


# ---------------------------------------------------------------------------------------------
# eq. 12: split the path


def _pivot_or_defer(ctx: PlanningContext, seg_path, theta0: float):
    """(segments, pivots, None) of the pivot at the end of ``seg_path``; under the braking
    stop model with a screened timing family (None, None, the PreparedBraking) instead, its
    full release left to :func:`jaxpivot.task.split_search.by_promise`. Raises CandidateFailed."""
    if ctx.stop_model != StopModel.BRAKING:
        return (*pivot_at_end(ctx, seg_path, theta0, 0.0), None)
    prep = prepare_braking(ctx, seg_path, theta0)
    if prep.estimate is None:
        return (*finish_braking(ctx, prep, 0.0), None)
    return None, None, prep


def split(ctx: PlanningContext, path, qf) -> tuple[list[Segment], list[PivotEvent]]:
    """Pivot mid-path at the point that transmits best, then re-plan the rest (Algorithm 2).

    ``path`` (N, n) is the planned joint path P_0 -> P_f, ``qf`` the goal joint vector (rad).
    Returns (segments, pivots): P_0 -> P_i ending with the pivot, then P_i -> P_f carrying the
    object at its new angle. Raises CandidateFailed with every candidate's reason.

    With the scene's ``pivot_orientation_tolerance`` > 0 (and the ``SplitRule.SUCCESS`` rule)
    the candidates also include P_i's position with the gripper turned so that gravity helps
    (:mod:`jaxpivot.task.pivot_pose`); the likeliest success is kept, turned or not.
    """
    n = len(path)
    if n < 8:
        raise CandidateFailed(f"the path has only {n} points; nothing to split")
    reasons: list[str] = []
    paper = ctx.split_rule == SplitRule.EQ12
    picked = _split_points(ctx, path)
    # the paper: the one point that transmits best, along the planned path; ours: the action
    # recomputed at each of the best P_i, with an approach variant; keep the likeliest success
    found = _pivot_candidates(ctx, path, picked[:1] if paper else picked, reasons,
                              approach=not paper)  # fmt: skip
    if not paper:  # the pivot pose's orientation, where the scene allows it (sec. VII)
        points = [picked[0]] + [int(f * (n - 1)) for f in _TURN_SHARES]
        found += _turned_candidates(ctx, path, list(dict.fromkeys(points)), reasons)
    for cand in by_promise(ctx, found, reasons):
        ctx.stages.enter(f"split P_{cand.index}, last segment")
        try:
            rest = _last_segment(ctx, cand.pivots[0].q_stop, qf, cand.pivots[0])
        except CandidateFailed as e:
            reasons.append(f"P_{cand.index}: {e}")
            mark(ctx, cand, "failed", f"last segment: {e}")
            continue
        if reasons:
            ctx.fallbacks.append("split points rejected: " + "; ".join(reasons))
        _mark_chosen(ctx, found, cand)
        return cand.segments + [rest], cand.pivots
    raise CandidateFailed("every split point failed: " + "; ".join(reasons))


def _mark_chosen(ctx: PlanningContext, found: list[SplitCandidate], chosen) -> None:
    """The chosen candidate's attempt ``"used"``; the other planned turns' reasons say what
    they were compared with."""
    what = f"P_{chosen.index}" + ("" if chosen.attempt >= 0 else " in the path's orientation")
    for c in found:
        if c is chosen:
            mark(ctx, c, "used", f"success estimate {c.success:.3f}, the likeliest of "
                  f"{len(found)} split candidates")  # fmt: skip
        elif c.attempt >= 0 and ctx.attempts[c.attempt].status == "not_better":
            screened = " (screened; not solved in full)" if c.prepared is not None else ""
            mark(ctx, c, "not_better", f"success estimate {c.success:.3f}{screened} vs "
                  f"{chosen.success:.3f} ({what})")  # fmt: skip


def _turned_candidates(ctx: PlanningContext, path, picked: list[int],
                       reasons: list[str]) -> list[SplitCandidate]:  # fmt: skip
    """The pivot at each picked P_i's position with the gripper turned so that gravity helps
    (:func:`jaxpivot.task.pivot_pose.pivot_turns`, within the scene's
    ``pivot_orientation_tolerance``; none at 0): IK with the object held (limits,
    collisions), a run-up along r_perp there, the action solved: turns in :func:`pivot_turns`'
    order, per point the first of each family (``PivotTurn.family``: the hanging turns, the
    tilted ones) that has a planned run-up, the half turn only where neither has (on exp3 the
    half turns solved beside the hanging ones never won, at 1.4x the planning time; a tilted
    pose won at P_246, benchmarks/RESULTS.md). Each try is a
    :class:`~jaxpivot.task.pivot_pose.PivotPoseAttempt` in ``ctx.attempts``, ``"not_better"``
    until :func:`split` keeps one (``"used"``); failures also go to ``reasons``."""
    from jaxpivot.task import pivot_pose as pp

    tol = float(ctx.scene.integration.pivot_orientation_tolerance)
    rb, theta0 = ctx.robot, ctx.scene.theta0
    sign = 1.0 if ctx.scene.theta_d >= theta0 else -1.0
    found = []
    for i in picked:
        solved: set[str] = set()  # the families with a planned run-up at this point
        for turn in pp.pivot_turns(rb.plane_frame(path[i])[:3, :3], ctx.scene.theta_d,
                                   rb.gravity, tol):  # fmt: skip
            if turn.family in solved or (turn.family == "half" and solved):
                continue
            tag = f"P_{i} turned {np.rad2deg(turn.angle):.1f} deg ({turn.label})"
            ctx.stages.enter(f"split candidate {tag}")
            try:
                q_t = pp.resolve_turn(ctx, path[i], turn)
                q_a = _approach_waypoint(ctx, q_t, -sign * rb.r_perp(q_t, theta0),
                                         scales=(1.0, 0.5, 0.3, 0.2))  # fmt: skip
                if q_a is None:
                    raise CandidateFailed("no run-up along r_perp within the joint limits")
                seg_path = plan_segment_path(ctx, path[0], q_t, theta0, waypoints=[q_a],
                                             line=False, to_goal=False)  # fmt: skip
                solved.add(turn.family)  # the costly part: one per family and point
                segs, pivs, prep = _pivot_or_defer(ctx, seg_path, theta0)
            except CandidateFailed as e:
                reasons.append(f"{tag}: {e}")
                ctx.attempts.append(pp.turn_attempt(i, turn, ctx.seed, "failed", str(e)))
                continue
            p = prep.estimate if prep is not None else _success_estimate(pivs[0])
            ctx.attempts.append(pp.turn_attempt(i, turn, ctx.seed, "not_better",
                                                "another split candidate was likelier",
                                                success=p))  # fmt: skip
            found.append(SplitCandidate(p, i, segs, pivs, len(ctx.attempts) - 1, prep))
    return found


def _split_points(ctx: PlanningContext, path) -> list[int]:
    """Indices of the path points whose motion direction transmits best (eq. 12), best first,
    spread along the path, at most ``_SPLIT_CANDIDATES``; only points that beat the path's end."""
    rb, theta0 = ctx.robot, ctx.scene.theta0
    sign = 1.0 if ctx.scene.theta_d >= theta0 else -1.0
    n = len(path)
    try:
        v_end = end_direction(ctx, path, theta0, check=False).v_hat
        end_score = abs(transmission.cos_phi(v_end, rb.plane_frame(path[-1])[:3, :3], theta0))
    except (CandidateFailed, InvalidInputError):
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
        raise CandidateFailed(f"no path point transmits better than the end "
                              f"(|cos phi| = {end_score:.3f})")  # fmt: skip
    return picked


def _pivot_candidates(ctx: PlanningContext, path, picked: list[int], reasons: list[str], *,
                      approach: bool = True) -> list[SplitCandidate]:  # fmt: skip
    """Time a stop with a pivot at each picked P_i; failures are appended to ``reasons``.

    Two variants per point: the path as planned up to P_i, and (with ``approach``) the same
    stop reached by a joint-space approach that moves the pivot point along r_perp as fast as
    the velocity limits allow.
    """
    rb, theta0 = ctx.robot, ctx.scene.theta0
    sign = 1.0 if ctx.scene.theta_d >= theta0 else -1.0
    found = []
    for i in picked:
        ctx.stages.enter(f"split candidate P_{i}")
        u = -sign * rb.r_perp(path[i], theta0)
        q_a = _approach_waypoint(ctx, path[i], u, scales=(1.0, 0.5, 0.3)) if approach else None
        variants = [path[: i + 1]]
        if q_a is not None:
            try:
                variants.append(plan_segment_path(ctx, path[0], path[i], theta0, waypoints=[q_a],
                                                  line=False, to_goal=False))  # fmt: skip
            except CandidateFailed as e:
                reasons.append(f"P_{i} approach: {e}")
        for seg_path in variants:
            try:
                segs, pivs, prep = _pivot_or_defer(ctx, seg_path, theta0)
            except CandidateFailed as e:
                reasons.append(f"P_{i}: {e}")
                continue
            p = prep.estimate if prep is not None else _success_estimate(pivs[0])
            found.append(SplitCandidate(p, i, segs, pivs, prepared=prep))
    return found


def _last_segment(ctx: PlanningContext, q_i, qf, pivot: PivotEvent) -> Segment:
    """The segment P_i -> P_f after the pivot, carrying the object at its new angle, timed to
    end at rest; raises CandidateFailed.

    Its timeline (plan clock): the arm rests at P_i from ``pivot.t_stop``; when the swing has
    settled (``pivot.t_rest``, every stop model) the fingers are commanded to d_hold (the
    robot file's carrying grip; the pivot's d where it has none) and the motion starts when
    they have closed, ``finger_delay`` s later.
    """
    theta_after = pivot.theta_f
    rest = plan_segment_path(ctx, q_i, qf, theta_after, line=False)
    traj = timed_path(ctx, rest, 0.0, "timing", require="last segment: ")
    delay = float(ctx.robot.finger_delay)
    settled = pivot.t_stop if pivot.t_rest is None else max(pivot.t_rest, pivot.t_stop)
    d_grip = pivot.d if ctx.robot.d_hold is None else float(ctx.robot.d_hold)
    grip = GripperEvent(-delay, float(d_grip), delay, "grip")
    return Segment(traj, theta_after, rest, False, settled + delay, gripper_events=(grip,))
