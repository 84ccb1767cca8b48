"""The servo's torque reserve: time a reference so that the servo's torques stay within limits.

The timing law (:func:`jaxpivot.timing.law.time_path`) bounds the motor torques the
*reference* needs. A computed-torque controller asks for those torques (plus a small
correction); a PD servo without feed-forward does not: its torque is Kp e + Kd ė (+ gravity),
driven by the tracking error, which peaks as the braking ends and grows faster with the speed
than the reference's demand. When the arm runs a little faster than planned (the noise model's
speed error), the servo then asks for more than the motors have.

:func:`fit_servo_effort` predicts the servo's commanded torques
(:func:`jaxpivot.timing.tracking.predict_execution`) on the reference run k
times faster (:func:`sped_up`: q(k t); k = 1 + 3 sigma of the noise model's speed error) and,
where they exceed the effort limits, slows the whole reference uniformly until they fit: the
largest ratio |τ| / limit at the sped-up execution is brought to ``AIM`` (accepted up to 1).
The slowed reference stays within every limit the timing law enforced (velocities scale by
1/c, accelerations and the inertial torques by 1/c², gravity's stays). Under any other
controller the reference is returned as it is.

Units: SI (s, rad, N·m); a slowdown c ≥ 1 multiplies the duration.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from jaxpivot.errors import TimingError, TimingInputError

__all__ = ["AIM", "MAX_SLOWDOWN", "SPEED_SIGMAS", "ServoFit", "fit_servo_effort", "sped_up"]

SPEED_SIGMAS = 3.0  # the reserve covers the arm running 1 + this many sigma of its speed error fast
AIM = 0.97  # largest effort ratio aimed at when slowing (accepted up to 1)
MAX_SLOWDOWN = 2.0  # slower than this the reference is given up
_TRIES = 6  # predictions spent on the slowdown after the first check


class ServoFit(NamedTuple):
    """The reference fitted to the servo's torques.

    Attributes:
        trajectory: the reference to run (the input itself where no slowdown was needed).
        slowdown: its duration over the input's, ≥ 1 (1: unchanged).
        ratio: the servo's largest |τ| / effort limit predicted at ``speed_margin`` times the
            returned reference's speed (NaN where the controller is not a servo).
        ratio_before: the same on the input reference (NaN where not a servo).
    """

    trajectory: object
    slowdown: float
    ratio: float
    ratio_before: float


def sped_up(traj, k: float):
    """``traj`` run ``k`` times faster (k > 0; k < 1 slower): q'(t) = q(k t), q̇' = k q̇,
    q̈' = k² q̈, duration T / k. Exact: the s-profile's ṡ² is scaled by k² (or, for a
    trajectory without one, the Hermite samples are). The stored efforts are dropped."""
    k = float(k)
    if not (math.isfinite(k) and k > 0.0):
        raise TimingInputError(f"a speed factor must be a finite number > 0, got {k!r}")
    b = None if traj.b is None else np.asarray(traj.b, float) * k**2
    arrays = [np.asarray(traj.t, float) / k, np.array(traj.q, dtype=float),
              np.asarray(traj.qd, float) * k, np.asarray(traj.qdd, float) * k**2]
    for a in arrays:
        a.setflags(write=False)
    return dataclasses.replace(
        traj, t=arrays[0], q=arrays[1], qd=arrays[2], qdd=arrays[3], b=b, effort=None,
        duration=float(traj.duration) / k, end_velocity=np.asarray(traj.end_velocity) * k,
        message=f"{traj.message} (run {k:.4g} times as fast)".strip())  # fmt: skip


def _servo(robot):
    from jaxpivot.arm.controller import Servo

    ctrl = getattr(getattr(robot, "spec", None), "controller", None)
    return ctrl if isinstance(ctrl, Servo) else None


def _ratio(robot, ctrl, traj, speed: float, tail: float) -> float:
    """The servo's largest |τ| / limit tracking ``traj`` run ``speed`` times faster, until
    ``tail`` s after its end."""
    from jaxpivot.timing.tracking import predict_execution

    fast = sped_up(traj, speed)
    ex = predict_execution(robot, fast, ctrl, t_end=float(fast.duration) + tail)
    return ex.max_effort_ratio(robot.effort_limits)


def fit_servo_effort(robot, traj, speed_sigma: float, *, sigmas: float = SPEED_SIGMAS,
                     tail: float = 0.3) -> ServoFit:  # fmt: skip
    """``traj`` slowed (uniformly) until the robot file's servo tracks it, run
    k = 1 + ``sigmas`` ``speed_sigma`` times faster, within the effort limits (module docstring).

    Args:
        robot: the arm; its controller is ``robot.spec.controller``.
        traj: the timed reference, rest to rest (a :class:`~jaxpivot.timing.trajectory.Trajectory`).
        speed_sigma: the standard deviation of the relative speed error (``NoiseModel.speed``,
            0.05 = 5 %), ≥ 0.
        sigmas: how many of them the reserve covers (k = 1 + sigmas speed_sigma).
        tail: s of the prediction after the reference's end (the servo settles then).

    Returns a :class:`ServoFit`; ``traj`` itself (slowdown 1) unless the controller is a
    servo whose predicted torques exceed the limits. Raises TimingError when even
    ``MAX_SLOWDOWN`` times slower does not fit, TimingInputError on a bad sigma.
    """
    k = 1.0 + float(sigmas) * float(speed_sigma)
    if not (math.isfinite(k) and k >= 1.0 and speed_sigma >= 0.0):
        raise TimingInputError(f"speed_sigma and sigmas must be finite numbers >= 0, got "
                               f"{speed_sigma!r} and {sigmas!r}")
    ctrl = _servo(robot)
    if ctrl is None or getattr(robot, "effort_limits", None) is None:
        return ServoFit(traj, 1.0, math.nan, math.nan)
    first = _ratio(robot, ctrl, traj, k, tail)
    if first <= 1.0:
        return ServoFit(traj, 1.0, first, first)
    # secant on (speed², ratio): the servo's demand beyond gravity grows about as the square of
    # the speed; the first guess takes all of it to scale so (too slow, if anything)
    pts = [(k * k, first)]
    c = min(math.sqrt(first / AIM), MAX_SLOWDOWN)
    best, tried = None, set()
    for _ in range(_TRIES):
        if c in tried:
            break  # the secant came back to a slowdown already tried (e.g. MAX_SLOWDOWN)
        tried.add(c)
        r = _ratio(robot, ctrl, traj, k / c, tail)
        if r <= 1.0 and (best is None or c < best[0]):
            best = (c, r)
        if best is not None and abs(r - AIM) < 0.02:
            break
        pts.append(((k / c) ** 2, r))
        (x0, r0), (x1, r1) = pts[-2], pts[-1]
        x = x1 + (AIM - r1) * (x1 - x0) / (r1 - r0) if r1 != r0 else x1 / 1.1
        c = min(max(k / math.sqrt(max(x, 1e-6)), 1.0), MAX_SLOWDOWN)
        if best is not None and c >= best[0]:
            break  # the secant asks for slower than what already fits
    if best is None:
        raise TimingError(f"the servo's torques exceed the effort limits (ratio {first:.2f} at "
                          f"{k:.3g} times the planned speed) even when the motion is slowed "
                          f"{MAX_SLOWDOWN:g} times")  # fmt: skip
    return ServoFit(sped_up(traj, 1.0 / best[0]), best[0], best[1], first)
