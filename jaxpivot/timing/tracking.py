"""The trajectory an arm executes under its controller: :func:`predict_execution`.

Given the timed reference (t, q, q̇, q̈) of a :class:`~jaxpivot.timing.trajectory.Trajectory`
and a controller record (:mod:`jaxpivot.arm.controller`), integrate the rigid arm

    M(q) q̈ + h(q, q̇) = τ_m + g_s(q),     g_s = S g(q) (the springs' share of gravity),

with τ_m the controller's motor torque, clipped at ``robot.effort_limits`` as a motor would
(:class:`~jaxpivot.arm.controller.FirstOrderLag` has no dynamics: q̇ = (q_ref − q) / T). The
latency L delays the reference the controller sees: it tracks q_ref(t − L). Before the start
the reference is the start pose at rest; after its end the controller holds the end pose
(zero velocity), as a trajectory controller holds its last set-point.

Integration: classical RK4 with a fixed step, at most ``dt`` and small enough for the stiffest
closed-loop mode (1/λ, λ the largest of Kd/M and √(Kp/M) over a few poses, or 1/T). Forward
dynamics by Pinocchio's ABA, the torques by its RNEA, all on ``robot.pin_model`` (Numpy arm side).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxpivot.arm.controller import (
    ComputedTorque,
    Controller,
    FirstOrderLag,
    Servo,
    default_controller,
)
from jaxpivot.errors import TimingInputError
from jaxpivot.timing.torque import motor_gravity, motor_torques
from jaxpivot.timing.trajectory import Trajectory

__all__ = ["Execution", "closed_loop_step", "executed_trajectory", "predict_execution"]


class Execution(NamedTuple):
    """The executed trajectory predicted under a controller (SI units, radians).

    Attributes:
        t: times, s, (M,), from 0 on the trajectory's clock.
        q, qd, qdd: executed joint positions (rad), velocities (rad/s) and accelerations
            (rad/s²), (M, n).
        q_ref, qd_ref: the reference at the same times (undelayed), (M, n).
        tau: commanded motor torque before clipping, N·m, (M, n) (zeros for a first-order
            lag, which has no torque model).
        controller: the controller it was predicted under.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    tau: np.ndarray
    controller: Controller

    @property
    def error(self) -> np.ndarray:
        """Tracking error q_ref − q, rad, (M, n)."""
        return self.q_ref - self.q

    @property
    def max_error(self) -> float:
        """Largest |q_ref − q| over the times and joints, rad."""
        return float(np.max(np.abs(self.error))) if self.t.size else 0.0

    def max_effort_ratio(self, limits) -> float:
        """Largest |τ| / limit of the commanded motor torques (``limits`` (n,), N·m)."""
        return float(np.max(np.abs(self.tau) / np.asarray(limits, dtype=float)))


def _reference(traj, times: np.ndarray):
    """q, q̇, q̈ (each (K, n)) of ``traj`` at ``times`` (s): the start at rest before 0, the
    end pose at rest after the duration."""
    T = float(traj.duration)
    q, qd, qdd = traj.sample(np.clip(times, 0.0, T))
    outside = (times < 0.0) | (times > T)
    qd[outside], qdd[outside] = 0.0, 0.0
    return q, qd, qdd


def closed_loop_step(robot, ctrl, traj, dt: float) -> float:
    """The RK4 step: ≤ ``dt`` and ≤ 1/λ of the stiffest closed-loop mode (module docstring),
    s; λ (1/s) over 5 poses of ``traj`` for a servo (the largest eigenvalue of
    √Kd M⁻¹ √Kd, and √ of √Kp M⁻¹ √Kp's), from the gains for computed torque and a lag."""
    if isinstance(ctrl, FirstOrderLag):
        return min(dt, 0.5 * float(np.min(ctrl.time_constant)))
    if isinstance(ctrl, ComputedTorque):
        lam = float(np.max(np.maximum(ctrl.kd, np.sqrt(ctrl.kp))))
        return min(dt, 1.0 / lam)
    import pinocchio as pin

    model = robot.pin_model
    data = model.createData()
    lam = 0.0
    for q in traj.sample(np.linspace(0.0, traj.duration, 5))[0]:
        Minv = np.linalg.inv(pin.crba(model, data, q))
        Minv = 0.5 * (Minv + Minv.T)
        for gain, power in ((ctrl.kd, 1.0), (ctrl.kp, 0.5)):
            s = np.sqrt(gain)
            lam = max(lam, float(np.max(np.linalg.eigvalsh(s[:, None] * Minv * s))) ** power)
    return min(dt, 1.0 / lam) if lam > 0.0 else dt


class _Arm:
    """q̈ of the rigid arm under a torque law (see the module docstring)."""

    def __init__(self, robot, ctrl):
        import pinocchio as pin

        self.pin, self.model = pin, robot.pin_model
        self.data = self.model.createData()
        self.ctrl = ctrl
        self.spring = np.asarray(getattr(robot, "spring_mask", np.zeros(self.model.nq, bool)))
        limits = getattr(robot, "effort_limits", None)
        self.limit = np.full(self.model.nq, np.inf) if limits is None else np.asarray(limits)

    def __call__(self, q, v, ref, ff):
        """(q̈, commanded motor torque) at state (q, v), reference (q_r, q̇_r, q̈_r), feed-forward."""
        pin, m, d, c = self.pin, self.model, self.data, self.ctrl
        g = pin.computeGeneralizedGravity(m, d, q)
        g_s = np.where(self.spring, g, 0.0)
        e, ed = ref[0] - q, ref[1] - v
        if isinstance(c, ComputedTorque):
            tau = pin.rnea(m, d, q, v, ref[2] + c.kp * e + c.kd * ed) - g_s
        else:
            tau = c.kp * e + c.kd * ed
            if c.gravity_compensation:
                tau = tau + (g - g_s)
            if c.feed_forward:
                tau = tau + ff
        applied = np.clip(tau, -self.limit, self.limit) + g_s
        return pin.aba(m, d, q, v, applied), tau


def _resolve(robot, controller) -> Controller:
    if controller is not None:
        return controller
    spec = getattr(robot, "spec", None)
    ctrl = getattr(spec, "controller", None)
    return default_controller(int(robot.nq)) if ctrl is None else ctrl


def predict_execution(robot, traj, controller: Controller | None = None, *, dt: float = 5e-4,
                      t_end: float | None = None) -> Execution:  # fmt: skip
    """Predict what the arm executes when ``controller`` tracks ``traj``.

    Args:
        robot: the arm (a :class:`~jaxpivot.arm.robot.Robot`: ``pin_model``, ``spring_mask``,
            ``effort_limits``).
        traj: the reference, a timed trajectory starting at rest.
        controller: a :mod:`jaxpivot.arm.controller` record (default: the robot file's,
            ``robot.spec.controller``).
        dt: the largest integration step, s (the step is also bounded by the stiffness).
        t_end: integrate until then, s (default: the trajectory's duration); past the
            duration the controller holds the end pose.

    Returns an :class:`Execution` sampled at every step.
    """
    ctrl = _resolve(robot, controller)
    T = float(traj.duration) if t_end is None else float(t_end)
    if not (np.isfinite(T) and T > 0.0 and np.isfinite(dt) and dt > 0.0):
        raise TimingInputError(f"predict_execution needs t_end > 0 s and dt > 0 s; got "
                               f"t_end={T!r}, dt={dt!r}")
    h = closed_loop_step(robot, ctrl, traj, float(dt))
    K = max(int(np.ceil(T / h)), 1)
    h = T / K
    half = np.arange(2 * K + 1) * (0.5 * h)               # the RK4 stage times
    ref = _reference(traj, half - ctrl.latency)
    nominal = _reference(traj, half[::2])
    if isinstance(ctrl, FirstOrderLag):
        q, qd, qdd = _integrate_lag(ctrl, ref[0], ref[1][::2], h, K)
        return Execution(half[::2], q, qd, qdd, nominal[0], nominal[1], np.zeros_like(q), ctrl)
    ff = _feed_forward(robot, ctrl, ref)
    q, qd, qdd, tau = _integrate_arm(_Arm(robot, ctrl), ref, ff, h, K)
    return Execution(half[::2], q, qd, qdd, nominal[0], nominal[1], tau, ctrl)


def _feed_forward(robot, ctrl, ref) -> np.ndarray:
    """The servo's feed-forward at the reference (K, n), N·m: the exported efforts, less the
    gravity g_m(q_ref) they contain when the servo compensates gravity itself; zeros for
    other controllers or without feed-forward."""
    if not (isinstance(ctrl, Servo) and ctrl.feed_forward):
        return np.zeros_like(ref[0])
    ff = motor_torques(robot, *ref)
    return ff - motor_gravity(robot, ref[0]) if ctrl.gravity_compensation else ff


def _integrate_arm(arm: _Arm, ref, ff, h: float, K: int):
    """RK4 of (q, v) over K steps of h; ``ref``/``ff`` at the half steps (2K + 1 rows)."""
    n = ref[0].shape[1]
    q, v, acc, tau = (np.empty((K + 1, n)) for _ in range(4))
    q[0], v[0] = ref[0][0], np.zeros(n)
    for k in range(K):
        r = [tuple(x[2 * k + j] for x in ref) for j in range(3)]
        f = [ff[2 * k + j] for j in range(3)]
        a1, tau[k] = arm(q[k], v[k], r[0], f[0])
        acc[k] = a1
        q2, v2 = q[k] + 0.5 * h * v[k], v[k] + 0.5 * h * a1
        a2, _ = arm(q2, v2, r[1], f[1])
        q3, v3 = q[k] + 0.5 * h * v2, v[k] + 0.5 * h * a2
        a3, _ = arm(q3, v3, r[1], f[1])
        q4, v4 = q[k] + h * v3, v[k] + h * a3
        a4, _ = arm(q4, v4, r[2], f[2])
        q[k + 1] = q[k] + h / 6.0 * (v[k] + 2.0 * v2 + 2.0 * v3 + v4)
        v[k + 1] = v[k] + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    acc[K], tau[K] = arm(q[K], v[K], tuple(x[2 * K] for x in ref), ff[2 * K])
    return q, v, acc, tau


def _integrate_lag(ctrl: FirstOrderLag, q_ref: np.ndarray, qd_ref: np.ndarray, h: float, K: int):
    """RK4 of q̇ = (q_ref − q) / T over K steps of h; ``q_ref`` at the half steps, ``qd_ref``
    at the steps. Returns q, q̇ and q̈ = (q̇_ref − q̇) / T at the steps."""
    inv = 1.0 / ctrl.time_constant
    q = np.empty((K + 1, q_ref.shape[1]))
    q[0] = q_ref[0]
    for k in range(K):
        r0, r1, r2 = q_ref[2 * k], q_ref[2 * k + 1], q_ref[2 * k + 2]
        k1 = (r0 - q[k]) * inv
        k2 = (r1 - q[k] - 0.5 * h * k1) * inv
        k3 = (r1 - q[k] - 0.5 * h * k2) * inv
        k4 = (r2 - q[k] - h * k3) * inv
        q[k + 1] = q[k] + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    qd = (q_ref[::2] - q) * inv
    return q, qd, (qd_ref - qd) * inv


def executed_trajectory(ex: Execution, reference) -> Trajectory:
    """The predicted execution as a :class:`~jaxpivot.timing.trajectory.Trajectory` (samples
    at every step, quintic Hermite between them; duration = the last step): what the stop
    model's forcing table (:func:`jaxpivot.task.braking.forcing_table`) can take in place of
    the reference, for the release the arm will actually execute. ``reference``: the
    trajectory it tracked (its joint names, end speed and status are kept; the executed end
    velocity is not computed, zeros)."""
    arrays = [np.array(x, dtype=float) for x in (ex.t, ex.q, ex.qd, ex.qdd)]
    for a in arrays:
        a.setflags(write=False)
    return Trajectory(
        tuple(reference.joint_names), *arrays, duration=float(ex.t[-1]),
        end_velocity=np.zeros(3), end_speed=float(reference.end_speed),
        feasible=bool(reference.feasible), reason=reference.reason,
        max_end_speed=float(reference.max_end_speed), violations={},
        message=f"predicted execution under {ex.controller.kind.value} "
                f"(largest tracking error {ex.max_error:.3g} rad)")  # fmt: skip
