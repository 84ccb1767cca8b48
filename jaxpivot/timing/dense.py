"""The dense check of a timed path: every limit evaluated between the grid points.

The profile b = ṡ² is linear in s on each grid interval (constant s̈); the check evaluates q, q̇,
q̈ at ``factor + 1`` evenly spaced points of every interval (the two ends included) and, when
they are limited, the motor torque (one RNEA per point) and the gripper speed (one Jacobian per
point) at ``min(factor, SLOW_POINTS) + 1`` of them (the ends, the midpoint and the quarter
points for the default ``factor`` of 10: these smooth quantities overshoot between grid points
by O(Δ²), like the acceleration), and records, **per interval**, the largest relative excess
of each limit, so that the timing law can repair only the intervals that overshoot.

Relative excess: max |x| / limit − 1 for velocity, acceleration, torque (motor torque, see
:mod:`jaxpivot.timing.torque`) and gripper speed (|J_lin(q) q̇| of the gripper frame's origin,
m/s); for position, the overshoot beyond [lower, upper] over the joint range. The keys are the
keys of ``Trajectory.violations``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxpivot.timing import torque as torque_mod
from jaxpivot.timing.trajectory import _joint_motion

REPAIRABLE = ("velocity", "acceleration", "torque", "gripper_speed")   # timing can fix these
SLOW_POINTS = 4   # sub-steps per interval for the torque and gripper-speed checks (at most)


class Limits(NamedTuple):
    """Nominal limits: joint velocity (rad/s), acceleration (rad/s²), position (rad), each (n,);
    motor torque (N·m, (n,)) and gripper speed (m/s) or None when not limited."""

    vmax: np.ndarray
    amax: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    tau: np.ndarray | None = None
    grip: float | None = None


class DenseCheck(NamedTuple):
    """Largest relative excess per interval and column: ``excess[kind]`` is (N-1, k), k = n for
    the joint limits and 1 for the gripper speed."""

    excess: dict[str, np.ndarray]

    def per_column(self, kind: str) -> np.ndarray:
        """Largest excess of ``kind`` over the path, per column (k,)."""
        return self.excess[kind].max(axis=0)

    def worst(self) -> tuple[str, float, int]:
        """(kind, excess, column) of the largest excess (the first of equals, in key order)."""
        kind = max(self.excess, key=lambda k: self.excess[k].max())
        col = self.per_column(kind)
        return kind, float(col.max()), int(np.argmax(col))

    def interval_excess(self) -> np.ndarray:
        """Largest excess of the repairable limits in each interval, (N-1,)."""
        return np.max([self.excess[k].max(axis=1) for k in REPAIRABLE if k in self.excess],
                      axis=0)

    def violations(self) -> dict[str, float]:
        """Largest excess of each limit, clipped at 0 (``Trajectory.violations``)."""
        return {k: max(0.0, float(v.max())) for k, v in self.excess.items()}


def gripper_speed_rate(robot, q, dq) -> np.ndarray:
    """|J_lin(q) q'| (M, 1): gripper-origin speed per unit ṡ (m) at M path points."""
    return np.linalg.norm(robot.point_velocities(q, dq), axis=1)[:, None]


def dense_check(robot, spl, grid, b, lim: Limits, factor: int) -> DenseCheck:
    """Per-interval excess of every limit on ``factor`` sub-steps per interval of ``grid``."""
    delta = np.diff(grid)[:, None]
    a = np.diff(b) / (2.0 * delta[:, 0])
    u = np.linspace(0.0, 1.0, factor + 1)[None, :]
    s = (grid[:-1, None] + delta * u).reshape(-1)
    bb = (b[:-1, None] + 2.0 * a[:, None] * delta * u).reshape(-1)
    sd = np.sqrt(np.maximum(bb, 0.0))
    q, qd, qdd = _joint_motion(spl, s, sd, np.repeat(a, factor + 1))
    shape = (a.shape[0], factor + 1, -1)

    def worst(x):
        return np.max(x.reshape(shape), axis=1)

    rng = np.where(np.isfinite(lim.upper - lim.lower), lim.upper - lim.lower, 1.0)
    out = {"velocity": worst(np.abs(qd) / lim.vmax) - 1.0,
           "acceleration": worst(np.abs(qdd) / lim.amax) - 1.0,
           "position": worst(np.maximum(q - lim.upper, lim.lower - q)) / rng}
    if lim.tau is None and lim.grip is None:
        return DenseCheck(out)
    # the robot-model checks (RNEA, Jacobians) on at most SLOW_POINTS + 1 of the sub-steps
    cols = np.unique(np.round(np.linspace(0, factor, min(factor, SLOW_POINTS) + 1)).astype(int))
    pick = (np.arange(a.shape[0])[:, None] * (factor + 1) + cols[None, :]).reshape(-1)
    sub = (a.shape[0], cols.shape[0], -1)
    if lim.tau is not None:
        tau = torque_mod.motor_torques(robot, q[pick], qd[pick], qdd[pick])
        out["torque"] = np.max((np.abs(tau) / lim.tau).reshape(sub), axis=1) - 1.0
    if lim.grip is not None:
        _, dq, _ = spl.derivatives(s[pick])
        speed = gripper_speed_rate(robot, q[pick], dq) * sd[pick, None] / lim.grip
        out["gripper_speed"] = np.max(speed.reshape(sub), axis=1) - 1.0
    return DenseCheck(out)
