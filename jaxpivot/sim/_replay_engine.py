"""One replay run in MuJoCo: the arm tracks a reference under its controller, the object swings.

The reference (:func:`reference`) is the segment's timed trajectory, optionally

* with its stop replaced by a linear velocity ramp of ``brake`` s starting at ``t_brake`` (an
  old plan ends at speed v*: the ramp is how the arm stops; ``brake_ms`` on a new plan replaces
  its planned braking from the braking start on);
* run ``speed`` times faster about the release time ``t_r`` (the executed speed error): nominal
  time tau = t_r + speed (t - t_r), so the release still happens where it was planned on the path;
* with its direction changed by a joint-space map ``A`` (the executed direction error):
  q = q_nom + A (q_nom - q_nom(t_r)), so q̇ = (I + A) q̇_nom (see :func:`direction_map`).

The controller (:func:`run`), at every MuJoCo step (zero-order hold over the RK4 step), is the
record it is given (:mod:`jaxpivot.sim._replay_control`: a servo, a lag, a latency); the
default, computed torque:
tau = M_aa(q) (q̈_ref + Kp e + Kd ė) + bias_a(q, q̇), e = q_ref - q, with M_aa the arm block of
MuJoCo's joint-space inertia and bias its Coriolis + gravity torques (``mj_forward``). The
joints of ``robot.gravity_compensated`` carry a spring: a passive torque equal to the joint's
static gravity torque in MuJoCo (``mj_rne`` at zero velocity in a probe copy of the state). The
motor supplies ``tau - spring``, clipped at ``robot.effort_limits``; the largest unclipped
demand per joint, over the limit, is what the report gives. Gains: natural frequency
``omega_n`` (rad/s), critically damped (Kp = omega_n^2, Kd = 2 omega_n).

The grip: the hinge's friction level is ``sigma_k (d0 - d_hold)`` (or locked) until the release
and ``sigma_k (d0 - d)`` from then on (the fingers' own motion is not modelled).

The run ends when the reference is at rest and the object has settled (``|theta'| <= omega_tol``
at two checks 10 ms apart) or at ``t_end + t_swing_max``. With ``handoff`` (default), once the
reference has been at rest for 20 ms, the release is past and every arm joint moves slower than
1e-5 rad/s, the rest of the swing runs on the hinge alone (the same MuJoCo object body in the
plane's gravity field at that pose, :func:`jaxpivot.sim.mujoco_model.build_hinge_model`), about
ten times cheaper per step than the full arm; the arm's remaining motion is its tracking
residual.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from jaxpivot.arm.controller import FirstOrderLag, Servo, default_controller
from jaxpivot.arm.transmission import gravity_in_plane
from jaxpivot.sim import _replay_control as control
from jaxpivot.sim.mujoco_model import ArmModel, build_hinge_model, mujoco_module, settle_rule


class Reference(NamedTuple):
    """The arm's reference on the simulation grid (times from the segment start).

    t0: first time, s. dt: grid step, s. q, qd, qdd: (K, n) rad, rad/s, rad/s^2 at
    t0 + i dt. t_end: time from which the reference holds still, s.
    """

    t0: float
    dt: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    t_end: float


def _nominal(traj, tau, brake, t_brake):
    """q, qd, qdd (M, n) of the nominal motion at nominal times tau (M,), s."""
    T = float(traj.duration)
    stop = T if brake is None else min(float(t_brake), T)
    inside = np.clip(tau, 0.0, stop)
    q, qd, qdd = traj.sample(inside)
    qd, qdd = qd.copy(), qdd.copy()
    after = tau > stop
    if brake is None:  # the trajectory ends at rest (or is held at its end)
        qd[after], qdd[after] = 0.0, 0.0
        return q, qd, qdd
    if not after.any():
        return q, qd, qdd
    qs, vs, _ = traj.sample(np.array([stop]))
    qb, vb = qs[0], vs[0]
    u = np.clip(tau[after] - stop, 0.0, brake)[:, None]
    moving = (tau[after] - stop < brake)[:, None]
    q[after] = qb + vb * (u - u**2 / (2.0 * brake))
    qd[after] = vb * (1.0 - u / brake)
    qdd[after] = np.where(moving, -vb / brake, 0.0)
    return q, qd, qdd


def reference(traj, *, t0: float, t1: float, dt: float, t_r: float, brake: float | None = None,
              t_brake: float | None = None, speed: float = 1.0,
              A: np.ndarray | None = None) -> Reference:  # fmt: skip
    """The reference from t0 to t1 (s from the segment start) on a grid of ``dt`` (see the
    module docstring); ``t_end`` is where it comes to rest for good."""
    T = float(traj.duration)
    stop = T if brake is None else min(float(t_brake if t_brake is not None else T), T)
    tau_end = stop + (0.0 if brake is None else float(brake))
    t_end = t_r + (tau_end - t_r) / speed
    t = t0 + dt * np.arange(max(2, int(math.ceil((t1 - t0) / dt)) + 1))
    tau = t_r + speed * (t - t_r)
    q, qd, qdd = _nominal(traj, tau, brake, stop)
    qd, qdd = qd * speed, qdd * speed**2
    if A is not None:
        q_r = _nominal(traj, np.array([t_r]), brake, stop)[0][0]
        B = np.eye(A.shape[0]) + A
        q = q + (q - q_r) @ A.T
        qd, qdd = qd @ B.T, qdd @ B.T
    return Reference(float(t0), float(dt), q, qd, qdd, float(t_end))


def direction_map(robot, q_r, angle: float) -> np.ndarray:
    """(n, n) joint map A such that (I + A) q̇ moves the pivot point with its velocity
    rotated by ``angle`` (rad) about the plane normal, the gripper's angular velocity
    unchanged, at configuration ``q_r`` (rad): A = J⁺ [(R - I) J_v; 0], J the (6, n)
    LOCAL_WORLD_ALIGNED Jacobian of the pivot point (exact where J has full row rank)."""
    J = robot.jacobian(q_r, point=robot.pivot_point)
    z = robot.plane_frame(q_r)[:3, 2]
    c, s = math.cos(angle), math.sin(angle)
    K = np.array([[0.0, -z[2], z[1]], [z[2], 0.0, -z[0]], [-z[1], z[0], 0.0]])
    R = np.eye(3) + s * K + (1.0 - c) * K @ K
    target = np.vstack([(R - np.eye(3)) @ J[:3], np.zeros((3, J.shape[1]))])
    return np.linalg.pinv(J) @ target


class Grip(NamedTuple):
    """The finger schedule: ``d_hold`` (m, None = locked) before ``t_release`` (s from the
    segment start), ``d`` (m) from then on."""

    t_release: float
    d_hold: float | None
    d: float


def pivot_grip(pin, d=None, t_release=None) -> Grip:
    """The finger schedule of a pivot (``PivotInput``), optionally with another release
    distance ``d`` (m) or time (s)."""
    return Grip(pin.t_release if t_release is None else t_release, pin.d_hold,
                       pin.d if d is None else d)  # fmt: skip


def _t_final(pin) -> float:
    """When the nominal reference is at rest, s from the segment start."""
    T = float(pin.trajectory.duration)
    return T if pin.brake is None else min(pin.t_brake, T) + pin.brake


def pivot_reference(pin, dt: float, *, t0: float, speed: float = 1.0, A=None,
                    latency: float = 0.0) -> Reference:  # fmt: skip
    """The reference of a pivot (``PivotInput``) from t0 (s) until it is at rest, + 10 ms;
    with a command ``latency`` (s) the set-points at time t are the reference's at t − latency
    (before the segment start: its start pose at rest)."""
    t1 = pin.t_release + (_t_final(pin) - pin.t_release) / speed + 0.01
    L = float(latency)
    ref = reference(pin.trajectory, t0=t0 - L, t1=max(t1, t0 + dt), dt=dt, t_r=pin.t_release,
                    brake=pin.brake, t_brake=pin.t_brake, speed=speed, A=A)  # fmt: skip
    return ref if L == 0.0 else ref._replace(t0=float(t0), t_end=ref.t_end + L)



class ArmTrace(NamedTuple):
    """The arm while it was simulated, every ``record`` s: t (M,) s from the segment start;
    q, qd (M, n) executed, rad, rad/s; q_ref, qd_ref (M, n) the reference sent to the
    controller (its latency in it; before a lag's filter)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray

    def error_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref − q, q̇_ref − q̇) at time t (s), interpolated, (n,) each."""
        e, ed = self.q_ref - self.q, self.qd_ref - self.qd
        return (np.array([np.interp(t, self.t, c) for c in e.T]),
                np.array([np.interp(t, self.t, c) for c in ed.T]))  # fmt: skip


class Run(NamedTuple):
    """What one replay run measured (times from the segment start).

    t, theta, omega: (M,) the object's angle (rad) and rate (rad/s) relative to the gripper,
    recorded every ``record`` s. theta_f: the angle where the run ended, rad. t_rest: then, s.
    settled: the stopping rule fired. torque_ratio: (n,) largest |motor torque demand| / effort
    limit per joint. reference_ratio: (n,) the same for the torque exact tracking of the
    reference needs (sampled every ms until the reference is at rest). saturated: share of
    steps with a clipped torque. tracking: largest
    |q_ref - q| over joints until the reference is at rest, rad. slip: largest |theta - theta
    at the start| before the release, rad. theta_release: theta at the release, rad. steps:
    MuJoCo steps taken. t_handoff: when the swing went on on the hinge alone, s (NaN: never).
    arm: the arm's :class:`ArmTrace` (executed and tracked states, every ``record`` s).
    """

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    theta_f: float
    t_rest: float
    settled: bool
    torque_ratio: np.ndarray
    reference_ratio: np.ndarray
    saturated: float
    tracking: float
    slip: float
    theta_release: float
    steps: int
    t_handoff: float
    arm: ArmTrace | None = None


class _Controller:
    """The arm's controller per step, clipping and the gravity spring (module docstring of
    :mod:`jaxpivot.sim._replay_control`)."""

    def __init__(self, arm: ArmModel, robot, ctrl):
        mj = mujoco_module()
        self.mj, self.arm, self.robot = mj, arm, robot
        self.probe = mj.MjData(arm.model)
        self.M = np.zeros((arm.model.nv, arm.model.nv))
        self.rne = np.zeros(arm.model.nv)
        self.idx = np.ix_(arm.dof_adr, arm.dof_adr)
        self.spring = np.asarray(robot.spring_mask, bool)
        self.limit = np.asarray(robot.effort_limits, float)
        self.ctrl = default_controller(len(self.limit)) if isinstance(ctrl, FirstOrderLag) else ctrl
        self.kp, self.kd = self.ctrl.kp, self.ctrl.kd
        self.servo = isinstance(self.ctrl, Servo)
        if self.servo and self.ctrl.gravity_compensation:
            import pinocchio as pin

            self.pin, self.pdata = pin, robot.pin_model.createData()

    def spring_torque(self) -> np.ndarray:
        """Static gravity torque of the spring-carried joints at the current q, N m, (n,)."""
        if not self.spring.any():
            return np.zeros(self.spring.shape)
        mj, m, p = self.mj, self.arm.model, self.probe
        p.qpos[:] = self.arm.data.qpos
        mj.mj_kinematics(m, p)
        mj.mj_comPos(m, p)
        mj.mj_rne(m, p, 0, self.rne)
        return np.where(self.spring, self.rne[self.arm.dof_adr], 0.0)

    def reference_torque(self, q_ref, qd_ref, qdd_ref) -> np.ndarray:
        """Motor torque exact tracking needs at the reference state (rigid-body inverse
        dynamics in MuJoCo, the object held at its current angle, minus the spring at
        q_ref), N m, (n,)."""
        mj, a, p = self.mj, self.arm, self.probe
        dof = a.dof_adr
        p.qpos[:] = a.data.qpos
        p.qpos[a.qpos_adr] = q_ref
        p.qvel[:], p.qacc[:] = 0.0, 0.0
        mj.mj_kinematics(a.model, p)
        mj.mj_comPos(a.model, p)
        mj.mj_comVel(a.model, p)
        mj.mj_rne(a.model, p, 0, self.rne)
        spring = np.where(self.spring, self.rne[dof], 0.0)
        p.qvel[dof], p.qacc[dof] = qd_ref, qdd_ref
        mj.mj_comVel(a.model, p)
        mj.mj_rne(a.model, p, 1, self.rne)
        return self.rne[dof] - spring

    def __call__(self, q_ref, qd_ref, qdd_ref, ff=None) -> np.ndarray:
        """Apply the torque for this step (``ff``: the servo's feed-forward, N m, (n,));
        returns the motor demand (n,), N m."""
        mj, a, d = self.mj, self.arm, self.arm.data
        dof = a.dof_adr
        q = d.qpos[a.qpos_adr]
        e, ed = q_ref - q, qd_ref - d.qvel[dof]
        spring = self.spring_torque()
        if self.servo:
            demand = self.kp * e + self.kd * ed
            if self.ctrl.gravity_compensation:
                g = self.pin.computeGeneralizedGravity(self.robot.pin_model, self.pdata, q.copy())
                demand = demand + np.where(self.spring, 0.0, g)
            if ff is not None:
                demand = demand + ff
        else:
            mj.mj_forward(a.model, d)
            mj.mj_fullM(a.model, d, self.M)
            tau = self.M[self.idx] @ (qdd_ref + self.kp * e + self.kd * ed) + d.qfrc_bias[dof]
            demand = tau - spring
        d.qfrc_applied[dof] = np.clip(demand, -self.limit, self.limit) + spring
        return demand


class _Meter:
    """The run's running measurements (see :class:`Run`)."""

    def __init__(self, n: int, theta0: float):
        self.peak, self.peak_ref = np.zeros(n), np.zeros(n)
        self.clipped, self.tracking, self.slip, self.steps = 0, 0.0, 0.0, 0
        self.theta0 = theta0

    def torque(self, demand, limit) -> None:
        ratio = np.abs(demand) / limit
        self.peak = np.maximum(self.peak, ratio)
        self.clipped += int(ratio.max() > 1.0)
        self.steps += 1

    def reference(self, tau_ref, limit) -> None:
        self.peak_ref = np.maximum(self.peak_ref, np.abs(tau_ref) / limit)


def run(arm: ArmModel, robot, ref: Reference, grip: Grip, theta0: float, theta_dot0: float = 0.0,
        *, controller=None, start_error=None, t_swing_max: float = 10.0,
        omega_tol: float = 1e-6, record: float = 1e-3, handoff: bool = True) -> Run:  # fmt: skip
    """Replay from ``ref.t0`` (arm on the reference, or ``start_error`` (e, ė) (n,) each,
    rad, rad/s, behind it; object at theta0 rad, rate theta_dot0 rad/s relative to the
    gripper) until the object settles (see the module docstring), the arm under
    ``controller`` (a :mod:`jaxpivot.arm.controller` record; default: the robot file's,
    :func:`jaxpivot.sim._replay_control.resolve`). ``ref`` is what the controller is sent
    (its latency already in it: :func:`pivot_reference`)."""
    mj = mujoco_module()
    dt = float(arm.model.opt.timestep)
    ctrl, track, ff, (q0, qd0) = _setup(arm, robot, ref, controller, start_error)
    meter = _Meter(len(arm.dof_adr), theta0)
    arm.set_state(q0, qd0, theta0, theta_dot0)
    raw, ref = ref, track
    arm.set_grip(grip.d_hold if ref.t0 < grip.t_release else grip.d)
    i_rel = int(round((grip.t_release - ref.t0) / dt))
    i_end = int(math.ceil((ref.t_end - ref.t0) / dt))
    n_max = i_end + int(math.ceil(t_swing_max / dt))
    chunk, every, every_ref = (max(1, round(x / dt)) for x in (0.01, record, 1e-3))
    theta_rel, calm, rec, hinge, arm_rec = theta0, 0, [], None, []
    d, h, dof = arm.data, arm.hinge_qpos, arm.hinge_dof
    i = 0
    while i < n_max:
        if i == i_rel:
            theta_rel = float(d.qpos[h])
            arm.set_grip(grip.d)
        j = min(i, ref.q.shape[0] - 1)
        if i % every == 0:
            rec.append((ref.t0 + i * dt, float(d.qpos[h]), float(d.qvel[dof])))
            arm_rec.append((ref.t0 + i * dt, *d.qpos[arm.qpos_adr], *d.qvel[arm.dof_adr],
                            *raw.q[min(j, len(raw.q) - 1)], *raw.qd[min(j, len(raw.q) - 1)]))
        if i <= i_end and i % every_ref == 0:
            meter.reference(ctrl.reference_torque(ref.q[j], ref.qd[j], ref.qdd[j]), ctrl.limit)
        demand = ctrl(ref.q[j], ref.qd[j], ref.qdd[j], None if ff is None else ff[j])
        meter.torque(demand, ctrl.limit)
        if i <= i_end:
            e = float(np.abs(ref.q[j] - d.qpos[arm.qpos_adr]).max())
            meter.tracking = max(meter.tracking, e)
        if i < i_rel:
            meter.slip = max(meter.slip, abs(float(d.qpos[h]) - theta0))
        mj.mj_step(arm.model, d)
        i += 1
        if i > max(i_end, i_rel) and i % chunk == 0:
            calm = calm + 1 if settle_rule(d.qvel[dof], omega_tol) else 0
            if calm >= 2:
                break
            if handoff and i > max(i_end + 2 * chunk, i_rel) and _arm_still(arm):
                hinge = _on_hinge(arm, i, n_max, rec, ref.t0, chunk, omega_tol)
                break
    theta_f, omega_f, t_hand = float(d.qpos[h]), float(d.qvel[dof]), math.nan
    if hinge is not None:
        t_hand = ref.t0 + i * dt
        theta_f, omega_f, i, calm = hinge
    rec.append((ref.t0 + i * dt, theta_f, omega_f))
    arr, n = np.array(rec), len(arm.dof_adr)
    a = np.array(arm_rec).reshape(-1, 1 + 4 * n)
    states = ArmTrace(a[:, 0], *(a[:, 1 + k * n:1 + (k + 1) * n] for k in range(4)))
    return Run(arr[:, 0], arr[:, 1], arr[:, 2], theta_f, ref.t0 + i * dt, calm >= 2,
               meter.peak, meter.peak_ref, meter.clipped / max(meter.steps, 1), meter.tracking,
               meter.slip, theta_rel if i_rel < i else theta_f, i, t_hand, states)  # fmt: skip


def _setup(arm, robot, ref, controller, start_error):
    """(the step controller, the reference it tracks (a lag's filtered one), its feed-forward
    (K, n) N m or None, the arm's start (q, q̇)) for :func:`run`."""
    c = control.resolve(robot, controller)
    lag = isinstance(c, FirstOrderLag)
    track = control.lag_reference(ref, c, start_error) if lag else ref
    ff = None
    if isinstance(c, Servo) and c.feed_forward:
        ff = control.feed_forward(robot, c, track.q, track.qd, track.qdd)
    if lag or start_error is None:   # the lag's filter starts behind by the error already
        start = (track.q[0], track.qd[0])
    else:
        start = (track.q[0] - start_error[0], track.qd[0] - start_error[1])
    return _Controller(arm, robot, c), track, ff, start


def _arm_still(arm: ArmModel, tol: float = 1e-5) -> bool:
    return bool(np.abs(arm.data.qvel[arm.dof_adr]).max() < tol)


def _on_hinge(arm: ArmModel, i: int, n_max: int, rec: list, t0: float, chunk: int,
              omega_tol: float) -> tuple[float, float, int, int]:  # fmt: skip
    """Continue the swing on the hinge alone from the arm model's state at step ``i``,
    recording every ``chunk`` steps; returns (theta_f, theta_f', steps, calm count)."""
    mj = mujoco_module()
    dt = float(arm.model.opt.timestep)
    g_p, alpha = gravity_in_plane(arm.plane_frame()[:3, :3], arm.model.opt.gravity)
    model, d = build_hinge_model(arm.params, g_p, alpha, dt=dt)
    model.dof_frictionloss[0] = arm.model.dof_frictionloss[arm.hinge_dof]
    d.qpos[0], d.qvel[0] = arm.data.qpos[arm.hinge_qpos], arm.data.qvel[arm.hinge_dof]
    calm = 0
    while i < n_max and calm < 2:
        k = min(chunk, n_max - i)
        mj.mj_step(model, d, nstep=k)
        i += k
        calm = calm + 1 if settle_rule(d.qvel[0], omega_tol) else 0
        rec.append((t0 + i * dt, float(d.qpos[0]), float(d.qvel[0])))
    return float(d.qpos[0]), float(d.qvel[0]), i, calm
