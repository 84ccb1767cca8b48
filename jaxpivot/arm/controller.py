"""The arm's joint controller, as a robot file describes it (``[controller]`` in robot.toml).

Three kinds (:class:`ControllerKind`), one frozen record each; all torques are motor torques
(the springs of ``gravity_compensated`` joints carry their static gravity load g_s = S g(q)
on top of them), e = q_ref − q, ė = q̇_ref − q̇, per joint:

* :class:`ComputedTorque`: τ = M(q) (q̈_ref + Kp e + Kd ė) + h(q, q̇) − g_s(q); the arm follows
  the reference up to the integration error (what ``jaxpivot replay`` runs). Kp in 1/s²,
  Kd in 1/s (acceleration gains).
* :class:`Servo`: τ = Kp e + Kd ė, plus g_m(q), plus τ_ff(t) − g_m(q_ref(t)): a joint-space PD
  servo, with the motors' share of gravity g_m = (I − S) g(q) at the measured q when
  ``gravity_compensation``, and the exported feed-forward efforts τ_ff
  (:func:`jaxpivot.timing.torque.feedforward_efforts`, which hold the gravity at the
  reference) when ``feed_forward``: less that gravity when the servo compensates it already
  (what a user sends to an arm with gravity compensation on). Kp in N·m/rad, Kd in N·m·s/rad.
* :class:`FirstOrderLag`: no dynamics, a kinematic model of a tracking loop:
  q̇ = (q_ref − q) / T per joint, T the time constant, s.

Every kind has a command ``latency`` (s): the reference reaches the controller that much late
(the set-points are delayed; the feedback loop itself is not). Gains and time constants are
(n,) arrays, one per arm joint (a robot file may give one number for all joints).

:func:`jaxpivot.timing.tracking.predict_execution` predicts the executed trajectory under a
controller. The default (:func:`default_controller`, and a robot file without ``[controller]``)
is the computed-torque tracking of the MuJoCo replay: natural frequency 100 rad/s, critically
damped (Kp = 10⁴ 1/s², Kd = 200 1/s), no latency.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from jaxpivot.errors import InvalidInputError

__all__ = ["ComputedTorque", "Controller", "ControllerKind", "FirstOrderLag", "Servo",
           "default_controller", "perturbed"]  # fmt: skip

OMEGA_N = 100.0
"""Natural frequency of the default computed-torque tracking, rad/s (as ``jaxpivot replay``)."""


class ControllerKind(enum.StrEnum):
    """What law the arm's controller runs (the robot file's ``controller.kind``)."""

    COMPUTED_TORQUE = "computed_torque"
    SERVO = "servo"
    FIRST_ORDER_LAG = "first_order_lag"


def _frozen(x) -> np.ndarray:
    arr = np.array(x, dtype=np.float64).reshape(-1)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ComputedTorque:
    """τ = M(q)(q̈_ref + Kp e + Kd ė) + h(q, q̇) − g_s(q). ``kp`` 1/s², ``kd`` 1/s, (n,) each;
    ``latency`` s."""

    kp: np.ndarray
    kd: np.ndarray
    latency: float = 0.0
    kind: ClassVar[ControllerKind] = ControllerKind.COMPUTED_TORQUE

    def __post_init__(self):
        object.__setattr__(self, "kp", _frozen(self.kp))
        object.__setattr__(self, "kd", _frozen(self.kd))


@dataclass(frozen=True, eq=False)
class Servo:
    """τ = Kp e + Kd ė, plus g_m(q) with ``gravity_compensation``, plus τ_ff with
    ``feed_forward`` (less g_m(q_ref) with both; see the module docstring). ``kp`` N·m/rad,
    ``kd`` N·m·s/rad, (n,) each; ``latency`` s."""

    kp: np.ndarray
    kd: np.ndarray
    gravity_compensation: bool = True
    feed_forward: bool = False
    latency: float = 0.0
    kind: ClassVar[ControllerKind] = ControllerKind.SERVO

    def __post_init__(self):
        object.__setattr__(self, "kp", _frozen(self.kp))
        object.__setattr__(self, "kd", _frozen(self.kd))


@dataclass(frozen=True, eq=False)
class FirstOrderLag:
    """q̇ = (q_ref − q) / T per joint: ``time_constant`` T, s, (n,); ``latency`` s."""

    time_constant: np.ndarray
    latency: float = 0.0
    kind: ClassVar[ControllerKind] = ControllerKind.FIRST_ORDER_LAG

    def __post_init__(self):
        object.__setattr__(self, "time_constant", _frozen(self.time_constant))


Controller = ComputedTorque | Servo | FirstOrderLag
"""Any of the three controller records."""


def default_controller(n: int) -> ComputedTorque:
    """The computed-torque tracking of ``jaxpivot replay`` for n joints (Kp = ω², Kd = 2ω,
    ω = :data:`OMEGA_N`), no latency."""
    return ComputedTorque(np.full(n, OMEGA_N**2), np.full(n, 2.0 * OMEGA_N), 0.0)


def perturbed(controller: Controller, gain_factor: float = 1.0,
              extra_latency: float = 0.0) -> Controller:  # fmt: skip
    """``controller`` with its gains scaled by ``gain_factor`` (Kp and Kd; a lag's bandwidth
    1/T, i.e. T / gain_factor) and ``extra_latency`` s added to its latency (the result at
    least 0 s): one draw of :class:`~jaxpivot.action.noise.NoiseModel`'s tracking errors
    (``NoiseSample.gain_factor``, ``NoiseSample.latency``)."""
    import dataclasses

    g = float(gain_factor)
    if not (np.isfinite(g) and g > 0.0 and np.isfinite(extra_latency)):
        raise InvalidInputError(f"gain_factor must be finite and > 0, extra_latency finite; got "
                                f"{gain_factor!r}, {extra_latency!r}")
    latency = max(controller.latency + float(extra_latency), 0.0)
    if isinstance(controller, FirstOrderLag):
        return FirstOrderLag(controller.time_constant / g, latency)
    return dataclasses.replace(controller, kp=controller.kp * g, kd=controller.kd * g,
                               latency=latency)  # fmt: skip
