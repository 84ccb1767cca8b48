"""A family of rest-to-rest timings around a release: run up, cruise at a chosen speed, brake.

Under the braking stop model the object is released while the arm moves and comes to rest
after it (:mod:`jaxpivot.pivot.stop`). How fast the pivot point moves when the fingers open,
and how the arm brakes afterwards, is part of the pivoting action: a release during a steady
cruise is insensitive to the release instant's jitter, and the cruise speed sets the energy
the braking hands the object. This module times one path ``members`` ways, each from rest to
rest within the joint velocity, acceleration and effort limits:

* share 1 (the time optimum, :func:`jaxpivot.timing.law.time_path` with ``end_speed = 0``): the
  pivot point reaches its peak speed and brakes at once;
* share k < 1: the same limits plus a cap on the gripper's speed, k times the optimum's peak:
  the arm runs up time-optimally to that speed, cruises, and brakes time-optimally to rest
  (``gripper_speed_limit`` of :func:`~jaxpivot.timing.law.time_path`).

With ``brakes`` (shares in (0, 1], :func:`check_brakes`) each cruise is also timed with a
gentler braking: the same speed-up, then a braking that uses at most that share of the
acceleration and torque limits' room (``brake_share`` of :func:`~jaxpivot.timing.law.time_path`),
a longer and softer deceleration to rest.

Each member's release window (:func:`release_window`) opens ``lead`` s before the last instant
at (nearly) its peak pivot speed: the end of the cruise, or the optimum's single peak. The
release solver (:func:`jaxpivot.action.release.solve_release`) then picks (d, t_release) on
each member, and the planner keeps the likeliest success (:mod:`jaxpivot.task.braking`).
Units: SI (m, s, rad); speeds are of the gripper frame's origin unless said otherwise.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from jaxpivot.errors import TimingInputError

__all__ = ["DEFAULT_BRAKES", "DEFAULT_SHARES", "PLATEAU", "TimedMember", "check_brakes",
           "release_window", "timing_family"]

DEFAULT_SHARES = (1.0, 0.9, 0.8)  # cruise speed caps, shares of the time optimum's peak speed
DEFAULT_BRAKES = (1.0,)  # braking shares of the limits' room (1: the time-optimal braking)
PLATEAU = 0.995  # a sample at this share of the peak pivot speed or more belongs to the peak
_PEAK_DT = 5e-3  # s between the samples that locate the peak


class TimedMember(NamedTuple):
    """One timing of the family.

    Attributes:
        share: the cruise cap as a share of the time optimum's peak gripper speed (1: none).
        speed_cap: the cap, m/s (``inf`` for the optimum).
        trajectory: the :class:`~jaxpivot.timing.trajectory.Trajectory`, rest to rest.
        brake: the braking's share of the limits' room (1: time-optimal braking).
    """

    share: float
    speed_cap: float
    trajectory: object
    brake: float = 1.0


def _unit_shares(values, what: str) -> tuple[float, ...]:
    """``values`` as a tuple of floats in (0, 1], 1 first, duplicates dropped; raises
    TimingInputError saying ``what`` they are otherwise."""
    try:
        vals = [float(x) for x in np.atleast_1d(np.asarray(values, dtype=float))]
    except (TypeError, ValueError):
        vals = [math.nan]
    if not vals or not all(0.0 < v <= 1.0 for v in vals):
        raise TimingInputError(f"{what} must be numbers in (0, 1], got {values!r}")
    return tuple(dict.fromkeys([1.0] + sorted(vals, reverse=True)))


def check_shares(shares) -> tuple[float, ...]:
    """The cruise caps ``shares`` as a tuple of floats in (0, 1], 1 first, duplicates dropped;
    raises TimingInputError naming what is allowed otherwise."""
    return _unit_shares(shares, "speed shares (shares of the time optimum's peak speed)")


def check_brakes(brakes) -> tuple[float, ...]:
    """The braking shares ``brakes`` as a tuple of floats in (0, 1], 1 first, duplicates
    dropped; raises TimingInputError naming what is allowed otherwise."""
    return _unit_shares(brakes, "brake shares (shares of the limits' room the braking uses)")


def peak_speed(robot, traj, *, point=None, dt: float = _PEAK_DT) -> tuple[np.ndarray, np.ndarray]:
    """(t (M,), speed (M,)): the speed of the gripper origin (or of ``point``, m in the gripper
    frame) along ``traj`` every ``dt`` s, its end included."""
    T = float(traj.duration)
    t = np.linspace(0.0, T, max(int(T / dt), 2) + 1)
    q, qd, _ = traj.sample(t)
    return t, np.linalg.norm(robot.point_velocities(q, qd, point), axis=1)


def release_window(robot, traj, finger_delay: float, lead: float) -> tuple[float, float, float]:
    """(lo, hi, t_peak), s: releases from ``lead`` s before the last instant at the peak pivot
    speed (within ``PLATEAU``: the end of a cruise) to the trajectory's end, never before the
    finger command can be sent (``finger_delay``). Raises TimingInputError when the
    trajectory is shorter than the finger delay."""
    T = float(traj.duration)
    t, speed = peak_speed(robot, traj, point=robot.pivot_point)
    t_peak = float(t[np.nonzero(speed >= PLATEAU * speed.max())[0][-1]])
    lo = max(t_peak - lead, finger_delay, 0.0)
    if lo >= T:
        raise TimingInputError(f"the segment ({T:.3f} s) is shorter than the finger delay "
                               f"({finger_delay:.3f} s): no release can be commanded in time")
    return lo, T, t_peak


def timing_family(robot, path, shares=DEFAULT_SHARES, *, brakes=DEFAULT_BRAKES, optimum=None,
                  **timing_options) -> list[TimedMember]:  # fmt: skip
    """The family's feasible members on ``path`` ((N, n) joint waypoints, rad), optimum first.

    Args:
        robot, path, timing_options: as for :func:`jaxpivot.timing.law.time_path` (its
            ``gripper_speed_limit``, if given, also bounds every member's cap).
        shares: cruise caps as shares of the optimum's peak gripper speed, each in (0, 1]
            (1, the optimum itself, is always included).
        brakes: braking shares of the limits' room, each in (0, 1] (1 always included):
            every cruise is timed with each (shares x brakes members); a ``brake_share`` of
            ``timing_options`` scales them all.
        optimum: the time-optimal rest-to-rest trajectory if already computed.

    Returns:
        [TimedMember], the optimum first, then by share (each share's brakes in order);
        members whose timing is infeasible are left out (the optimum is returned even when
        infeasible, for its reason).
    """
    from jaxpivot.timing.law import time_path

    shares, brakes = check_shares(shares), check_brakes(brakes)
    base = optimum if optimum is not None else time_path(robot, path, 0.0, **timing_options)
    out = [TimedMember(1.0, math.inf, base)]
    if not base.feasible or len(shares) * len(brakes) == 1:
        return out
    v_peak = float(peak_speed(robot, base)[1].max())
    outer = timing_options.pop("gripper_speed_limit", None)
    outer_brake = float(timing_options.pop("brake_share", 1.0))  # the options' own, if any
    for k in shares:
        cap = k * v_peak if outer is None else min(k * v_peak, float(outer))
        for kb in brakes:
            if k == 1.0 and kb == 1.0:
                continue  # the optimum itself
            limit = None if k == 1.0 and outer is None else cap
            kb = kb * outer_brake
            traj = time_path(robot, path, 0.0, gripper_speed_limit=limit, brake_share=kb,
                             **timing_options)  # fmt: skip
            if traj.feasible:
                out.append(TimedMember(k, math.inf if limit is None else cap, traj, kb))
    return out
