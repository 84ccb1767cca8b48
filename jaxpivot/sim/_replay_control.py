"""The replay's arm controllers: the robot file's controller record turned into MuJoCo torques.

A :mod:`jaxpivot.arm.controller` record drives the per-step engine
(:func:`jaxpivot.sim._replay_engine.run`) as :func:`jaxpivot.timing.tracking.predict_execution`
models it, so that the replay judges the prediction on an independent physics engine:

* :class:`~jaxpivot.arm.controller.ComputedTorque`: τ = M_aa(q)(q̈_ref + Kp e + Kd ė) +
  bias_a(q, q̇) − spring, MuJoCo's own inertia and bias (the object included).
* :class:`~jaxpivot.arm.controller.Servo`: τ = Kp e + Kd ė, plus the arm's motor gravity
  g_m(q) at the measured q (Pinocchio's model of the arm, without the object: what the arm's
  own controller knows) with ``gravity_compensation``, plus the exported feed-forward efforts
  (:func:`jaxpivot.timing.torque.motor_torques` at the reference, less g_m(q_ref) when the
  servo compensates gravity) with ``feed_forward``.
* :class:`~jaxpivot.arm.controller.FirstOrderLag`: a kinematic tracking loop: the reference is
  filtered, q̇_lag = (q_ref − q_lag) / T per joint (:func:`lagged`, exact for a reference that
  is linear over a step), and the arm tracks the filtered reference by the default computed
  torque.

The per-step engine holds each step's torque over the step (MuJoCo's ``qfrc_applied``): a
servo's damping is then explicit, its fastest mode decays by 1 − λ dt per step and chatters at
the step rate once λ dt > 2 (λ: :func:`jaxpivot.timing.tracking.closed_loop_step`'s 1/λ; on
exp3's turned pose the wrist's λ ≈ 2.7e4 1/s, at dt = 1e-4 s a chatter of ±0.2 rad/s that asked
for 1.8x the wrist's effort limit where the continuous servo needs 0.11x). :func:`servo_step`
gives the step the replay runs a servo at: ``dt`` divided until λ dt ≤ ``SERVO_STEP``.

The latency L of every kind delays the set-points: the reference is built from L earlier
(:func:`jaxpivot.sim._replay_engine.pivot_reference`'s ``latency``). The motor supplies τ
clipped at the effort limits; the springs of ``robot.gravity_compensated`` carry their static
gravity load as before.
"""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.arm.controller import (
    ComputedTorque,
    Controller,
    FirstOrderLag,
    Servo,
    default_controller,
)
from jaxpivot.errors import InvalidInputError

__all__ = ["SERVO_STEP", "describe", "engine_for", "feed_forward", "lag_reference", "lagged",
           "resolve", "servo_step"]

SERVO_STEP = 1.5
"""The largest λ dt a servo is stepped at (its explicit damping is stable below 2)."""


def resolve(robot, controller) -> Controller:
    """``controller``, or the robot file's (``robot.spec.controller``), or the default
    computed torque; refused when it is not a controller record or has the wrong joint count."""
    if controller is None:
        ctrl = getattr(getattr(robot, "spec", None), "controller", None)
        controller = default_controller(len(robot.joint_names)) if ctrl is None else ctrl
    if not isinstance(controller, ComputedTorque | Servo | FirstOrderLag):
        raise InvalidInputError(f"controller must be a jaxpivot.arm.controller record "
                                f"(ComputedTorque, Servo, FirstOrderLag), got "
                                f"{type(controller).__name__}")  # fmt: skip
    n = len(robot.joint_names)
    gains = (controller.time_constant,) if isinstance(controller, FirstOrderLag) else (
        controller.kp, controller.kd)  # fmt: skip
    if any(g.shape not in ((1,), (n,)) for g in gains):
        raise InvalidInputError(f"the controller's gains must have one value or {n} (one per "
                                f"joint), got shapes {[g.shape for g in gains]}")  # fmt: skip
    return controller


def servo_step(robot, ctrl: Controller, trajectories, dt: float, gain: float = 1.0) -> float:
    """MuJoCo's time step for replaying ``trajectories`` under ``ctrl``: ``dt`` (s) itself unless
    ``ctrl`` is a servo whose stiffest closed-loop mode, its gains scaled by ``gain`` (≥ 1: the
    largest drawn factor), has λ dt > ``SERVO_STEP`` (module docstring); then ``dt / k`` with the
    smallest whole k that brings it there."""
    if not isinstance(ctrl, Servo):
        return float(dt)
    from jaxpivot.timing.tracking import closed_loop_step

    h = min(closed_loop_step(robot, ctrl, tr, math.inf) for tr in trajectories)
    lam = max(float(gain), 1.0) / h
    return float(dt) / max(1, math.ceil(lam * float(dt) / SERVO_STEP - 1e-9))


def engine_for(engine, ctrl, engines, *, gains_drawn: bool = False) -> str:
    """The Monte Carlo's engine: ``engine`` (one of ``engines``); by default batch under
    computed torque, where it agrees with the per-step engine to 0.03 deg, and step under a
    servo (the batch engine's servo lands up to 0.17 deg from the per-step one on exp1, a gap
    not yet explained) or a lag (which the batch engine refuses), and where the samples'
    controller gains are drawn (``gains_drawn``: the noise model's ``tracking_gain``; the
    batch engine runs one set of gains for all samples)."""
    lag = isinstance(ctrl, FirstOrderLag)
    if engine is None:
        return "batch" if isinstance(ctrl, ComputedTorque) and not gains_drawn else "step"
    if engine not in engines:
        raise InvalidInputError(f"engine must be one of {', '.join(engines)}, got {engine!r}")
    if engine == "batch" and lag:
        raise InvalidInputError("the batch engine runs computed torque and servos; the "
                                "controller is a first_order_lag: use engine 'step'")
    if engine == "batch" and gains_drawn:
        raise InvalidInputError("the batch engine runs one set of controller gains for all "
                                "samples; the noise model draws them (tracking_gain > 0): use "
                                "engine 'step'")  # fmt: skip
    return engine


def describe(ctrl: Controller) -> str:
    """A short name of the controller with its gains (the report's lines)."""
    lat = f", latency {ctrl.latency * 1e3:g} ms" if ctrl.latency else ""
    if isinstance(ctrl, FirstOrderLag):
        return f"first-order lag T {_g(ctrl.time_constant * 1e3)} ms{lat}"
    if isinstance(ctrl, ComputedTorque):
        return f"computed torque Kp {_g(ctrl.kp)} 1/s^2, Kd {_g(ctrl.kd)} 1/s{lat}"
    parts = [f"servo Kp {_g(ctrl.kp)} Nm/rad, Kd {_g(ctrl.kd)} Nm s/rad"]
    parts.append("gravity compensation" if ctrl.gravity_compensation else "no gravity comp.")
    parts.append("+ exported efforts" if ctrl.feed_forward else "no feed-forward")
    return ", ".join(parts) + lat


def _g(a) -> str:
    a = np.asarray(a, float)
    return f"{a[0]:g}" if np.allclose(a, a[0]) else "[" + " ".join(f"{x:g}" for x in a) + "]"


def feed_forward(robot, ctrl: Controller, q, qd, qdd) -> np.ndarray:
    """The servo's feed-forward on a reference grid (K, n), N m: the exported efforts
    τ_m(q, q̇, q̈) (rnea less the springs' gravity), less g_m(q) when the servo compensates
    gravity itself; zeros for other controllers or a servo without feed-forward."""
    if not (isinstance(ctrl, Servo) and ctrl.feed_forward):
        return np.zeros_like(q)
    from jaxpivot.timing.torque import motor_gravity, motor_torques

    ff = motor_torques(robot, q, qd, qdd)
    return ff - motor_gravity(robot, q) if ctrl.gravity_compensation else ff


def lagged(q_ref: np.ndarray, qd_ref: np.ndarray, dt: float, T: np.ndarray,
           q0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The first-order lag's output on a grid of step ``dt`` (s): q_lag (K, n) with
    q̇_lag = (q_ref − q_lag) / T (T (n,) s), from q_lag = ``q0`` (rad); returns (q, q̇, q̈)
    with q̇ = (q_ref − q) / T and q̈ = (q̇_ref − q̇) / T. Exact for q_ref linear over each step."""
    T = np.broadcast_to(np.asarray(T, float), q0.shape)
    a = np.exp(-dt / T)
    b = 1.0 - (T / dt) * (1.0 - a)   # weight of the step's end value in the exact update
    q = np.empty_like(q_ref)
    q[0] = q0
    for k in range(len(q_ref) - 1):
        q[k + 1] = a * q[k] + (1.0 - a - b) * q_ref[k] + b * q_ref[k + 1]
    qd = (q_ref - q) / T
    return q, qd, (qd_ref - qd) / T


def lag_reference(ref, ctrl: FirstOrderLag, start_error=None):
    """``ref`` (a :class:`jaxpivot.sim._replay_engine.Reference`) through the lag, starting
    ``start_error`` (e, ė) behind it (None: on it)."""
    e = np.zeros(ref.q.shape[1]) if start_error is None else np.asarray(start_error[0], float)
    settle = 12.0 * float(np.max(ctrl.time_constant))   # e^-12 of the lag left: at rest
    pad = int(np.ceil(settle / ref.dt))
    q_ref = np.vstack([ref.q, np.repeat(ref.q[-1:], pad, 0)])
    qd_ref = np.vstack([ref.qd, np.zeros((pad, ref.q.shape[1]))])
    q, qd, qdd = lagged(q_ref, qd_ref, ref.dt, ctrl.time_constant, ref.q[0] - e)
    return ref._replace(q=q, qd=qd, qdd=qdd, t_end=ref.t_end + settle)
