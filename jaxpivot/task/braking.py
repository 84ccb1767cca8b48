"""The pivot with a planned stop (the stop model): brake to rest, open the fingers on the way.

Under ``StopModel.BRAKING`` a pivot segment is timed from rest to rest at the goal pose
(``time_path(..., end_speed=0)``, within the joint velocity, acceleration and effort limits),
and the object is released during the final deceleration:

1. The timing law's minimum-time, rest-to-rest trajectory along the segment's path.
2. The gripper's motion along it (Pinocchio, :mod:`jaxpivot.arm.motion`), sampled every
   ``TABLE_DT`` s, becomes the pivot side's :class:`~jaxpivot.pivot.forcing.Forcing` table on
   the segment's clock, padded with rest samples to a bucket size (so that plans share shapes).
3. The release (d, t_release) is chosen by :func:`jaxpivot.action.release.solve_release` over
   the window from just before the last peak of the pivot-point speed to the arm's rest, robust
   to the scene's noise model; the finger command goes out ``finger_delay`` s before.
4. Checks: the carrying grip at ``d_hold`` holds the object against gravity and the gripper's
   pseudo-forces from the segment start to the release (the margin is reported); the object
   does not hit anything while it swings, at the arm's pose at each instant of the swing.

Angles in rad, lengths in m, times in s from the segment start, world = robot base frame.
"""

from __future__ import annotations

import math
import time

import numpy as np

from jaxpivot.pivot.batching import table_bucket
from jaxpivot.task._context import (
    CandidateFailed,
    PlanningContext,
    end_direction,
    signed_phi,
    timed_path,
)
from jaxpivot.task._context import pivot_position as _pivot_position
from jaxpivot.task.records import GripperEvent, PivotEvent, ReleaseStop, Segment

TABLE_DT = 1e-3  # s between forcing samples
CARRY_DT = 5e-3  # s between the samples of the grip check
PEAK_DT = 5e-3  # s between the samples that locate the last speed peak
LEAD = 0.1  # s before the last speed peak where the release window opens
_SWING_CHECKS = 24  # instants of the swing checked for collisions


def sample_motion(robot, traj, times):
    """The plane channels (:class:`jaxpivot.arm.motion.PlaneChannels`) at ``times`` (s, (M,),
    within the trajectory; a time past its end gives the final pose at rest)."""
    from jaxpivot.arm.motion import gripper_motion, plane_channels

    T = float(traj.duration)
    q, qd, qdd = traj.sample(np.minimum(times, T))
    after = np.asarray(times) > T + 1e-12
    qd[after], qdd[after] = 0.0, 0.0
    return plane_channels(gripper_motion(robot, q, qd, qdd), robot.gravity)


def forcing_table(robot, traj, t_from: float, *, dt: float = TABLE_DT, bucket: bool = True):
    """The :class:`~jaxpivot.pivot.forcing.Forcing` table of ``traj`` from ``t_from`` (s) on.

    Samples every ``dt`` s on a grid that ends exactly at the trajectory's end (its last row
    holds the left limits there; the arm is at rest from then on). With ``bucket`` the table
    reaches further back, to a bucket size of samples (the state at t = 0 repeated before the
    start), so that plans share table shapes; releases never fall in that part.
    """
    from jaxpivot.pivot.forcing import Forcing

    T = float(traj.duration)
    n = max(int(math.ceil((T - t_from) / dt - 1e-9)), 1)
    K = table_bucket(n + 1) if bucket else n + 1
    times = T - dt * (K - 1) + dt * np.arange(K)
    before = int(np.count_nonzero(times < 0.0))  # rows before the start: the state at t = 0
    ch = sample_motion(robot, traj, np.concatenate([[0.0], np.minimum(times[before:], T)]))
    ch = type(ch)(*(np.concatenate([np.repeat(x[:1], before, axis=0), x[1:]]) for x in ch))
    return Forcing(t0=float(times[0]), dt=float(dt), gravity=ch.gravity, accel=ch.accel,
                   omega=ch.omega[:, :2], omega_dot=ch.omega_dot_z)  # fmt: skip


EXECUTED_TAIL = 0.3  # s of the predicted execution after the reference's end (a servo's lag)


def executed_motion(robot, traj):
    """What the arm executes of ``traj`` under the robot file's controller: ``traj`` itself
    unless that is a servo (:class:`jaxpivot.arm.controller.Servo`); then the servo's predicted
    response (:func:`jaxpivot.timing.tracking.predict_execution` until ``EXECUTED_TAIL`` s
    after the end, as a trajectory), so that the release is chosen on the motion the arm makes."""
    from jaxpivot.arm.controller import Servo

    ctrl = getattr(getattr(robot, "spec", None), "controller", None)
    if not isinstance(ctrl, Servo):
        return traj
    from jaxpivot.timing.tracking import executed_trajectory, predict_execution

    ex = predict_execution(robot, traj, ctrl, t_end=float(traj.duration) + EXECUTED_TAIL)
    return executed_trajectory(ex, traj)


def _release_window(robot, traj, finger_delay: float) -> tuple[float, float, float]:
    """(lo, hi, t_peak), s: release times from LEAD s before the last peak of the pivot speed
    to the end; never before the finger command could be sent (``finger_delay``)."""
    T = float(traj.duration)
    t = np.linspace(0.0, T, max(int(T / PEAK_DT), 2) + 1)
    q, qd, _ = traj.sample(t)
    speed = [np.linalg.norm(robot.jacobian(qi, point=robot.pivot_point)[:3] @ vi)
             for qi, vi in zip(q, qd, strict=True)]  # fmt: skip
    t_peak = float(t[int(np.argmax(speed))])
    lo = max(t_peak - LEAD, finger_delay, 0.0)
    if lo >= T:
        raise CandidateFailed(f"the segment ({T:.3f} s) is shorter than the finger delay "
                              f"({finger_delay:.3f} s): no release can be commanded in time")
    return lo, T, t_peak


def _release(ctx: PlanningContext, theta0: float, forcing, window):
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.action.release import solve_release

    ctx.stages.step("release")
    integ = ctx.scene.integration
    options = dict(ctx.action_options)
    noise = options.pop("noise", NoiseModel.paper())
    t0 = time.perf_counter()
    try:
        act = solve_release(ctx.params, theta0, ctx.scene.theta_d, forcing, d_set=integ.d_set,
                            window=window, delta=integ.delta, noise=noise, seed=ctx.seed,
                            **options)  # fmt: skip
    finally:
        ctx.timings.action += time.perf_counter() - t0
    if not act.feasible:
        raise CandidateFailed(act.reason)
    return act


def _hold(ctx: PlanningContext, traj, theta0: float, t_release: float) -> float:
    """The grip check from the segment start to the release: the margin, N m (raises
    CandidateFailed when the object would slip at d_hold)."""
    from jaxpivot.pivot.stop import hold_margin

    d_hold = ctx.robot.d_hold
    carry = forcing_table(ctx.robot, traj, 0.0, dt=CARRY_DT)
    margin = float(hold_margin(ctx.params, theta0, d_hold, carry, t_stop=t_release))
    if not margin >= 0.0:
        raise CandidateFailed(f"the carrying grip slips: at d_hold = {d_hold * 1e3:.2f} mm static "
                              f"friction falls {-margin:.3g} N m short of the torque on the "
                              f"object before the release")  # fmt: skip
    return margin


def _check_swing(ctx: PlanningContext, traj, t, theta) -> None:
    """The object must not hit anything while it swings, with the arm where it is then."""
    T = float(traj.duration)
    idx = np.unique(np.linspace(0, len(t) - 1, _SWING_CHECKS).round().astype(int))
    q = traj.sample(np.minimum(np.asarray(t)[idx], T))[0]
    for qi, th in zip(q, np.asarray(theta)[idx], strict=True):
        if not ctx.checker.is_free(qi, object_angle=float(th)):
            raise CandidateFailed(f"the object would collide while swinging through "
                                  f"{math.degrees(th):.1f} deg during the stop")


def _impulse_equivalent(ctx: PlanningContext, traj, theta0: float, t_release: float):
    """At the release: pivot velocity (world (3,)), the gripper's rate about the plane normal
    (rad/s) and the omega0 an instantaneous stop would give from there (rad/s)."""
    from jaxpivot.arm.motion import gripper_motion
    from jaxpivot.pivot.forcing import impulse_omega

    mo = gripper_motion(ctx.robot, *traj.sample([t_release]))
    R = mo.R[0]
    omega_g = float(mo.omega[0] @ R[:, 2])
    v_perp = float(mo.velocity[0] @ (R @ np.array([-math.sin(theta0), math.cos(theta0), 0.0])))
    return mo.velocity[0].copy(), omega_g, float(impulse_omega(ctx.params, v_perp, omega_g))


def pivot_with_braking(ctx: PlanningContext, path, theta0: float, t_start: float,
                       segment: int = 0) -> tuple[list[Segment], list[PivotEvent]]:  # fmt: skip
    """Time ``path`` (N, n, rad) from rest to rest and release the object during the braking so
    that it comes to rest at theta_d; the segment starts at ``t_start`` (s, plan clock).

    Returns ([Segment], [PivotEvent]); raises CandidateFailed with the reason otherwise.
    """
    from jaxpivot.pivot.stop import stop_trace

    rb, sc, p = ctx.robot, ctx.scene, ctx.params
    if rb.d_hold is None:
        raise CandidateFailed(f"robot {rb.name!r} has no carrying grip (gripper.d_hold) in its "
                              "robot file; the braking stop model needs one")
    end = end_direction(ctx, path, theta0)
    traj = timed_path(ctx, path, 0.0, "timing (rest to rest)", require="")
    lo, hi, t_peak = _release_window(rb, traj, rb.finger_delay)
    forcing = forcing_table(rb, executed_motion(rb, traj), lo)
    act = _release(ctx, theta0, forcing, (lo, hi))
    margin = _hold(ctx, traj, theta0, act.t_release)
    t, theta, _ = stop_trace(p, theta0, act.d, forcing, act.t_release)
    t, theta = np.asarray(t, float), np.asarray(theta, float)
    _check_swing(ctx, traj, t, theta)
    v_rel, omega_g, w_equiv = _impulse_equivalent(ctx, traj, theta0, act.t_release)
    q_end, T = path[-1], float(traj.duration)
    g_p, alpha = rb.gravity_in_plane(q_end)
    stop = ReleaseStop(
        t_release=act.t_release, d_hold=float(rb.d_hold), braking=(t_peak, T), predicted_t=t,
        predicted_theta=theta, hold_margin=margin, v_release=v_rel, omega_gripper=omega_g,
        t_settled=float(t[-1]), forcing=forcing)
    event = GripperEvent(act.t_release - rb.finger_delay, act.d, rb.finger_delay, "release")
    seg = Segment(traj, theta0, path, True, t_start, gripper_events=(event,))
    piv = PivotEvent(
        theta0=theta0, theta_d=sc.theta_d, d=float(act.d), omega0=w_equiv, g_p=float(g_p),
        alpha=float(alpha), theta_f=float(act.theta_f), v_star=v_rel, cos_phi=end.cos_phi,
        phi=signed_phi(end.v_hat, end.R, theta0), q_stop=q_end.copy(),
        position=_pivot_position(rb, q_end), t_stop=t_start + T, segment=segment,
        r_perp=rb.r_perp(q_end, theta0), gripper_end_speed=0.0, action=act,
        stop_model="braking", stop=stop, t_rest=t_start + max(float(t[-1]), T))  # fmt: skip
    return [seg], [piv]
