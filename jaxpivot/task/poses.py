"""Rigid poses from the numbers a scene file gives: roll-pitch-yaw angles and positions.

Angles in rad, positions in m; a pose is a homogeneous (4, 4) matrix mapping a body frame into
the robot base frame.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["pose_from_xyz_rpy", "readonly_array", "rpy_to_matrix"]


def rpy_to_matrix(rpy) -> np.ndarray:
    """Rotation matrix (3, 3) from roll, pitch, yaw in rad (fixed axes x, y, z: R = Rz Ry Rx)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def pose_from_xyz_rpy(position, rpy) -> np.ndarray:
    """Homogeneous pose (4, 4) from a position in m (3,) and roll-pitch-yaw in rad (3,)."""
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(rpy)
    T[:3, 3] = np.asarray(position, dtype=float)
    return T


def readonly_array(a) -> np.ndarray:
    """A float copy of ``a`` that cannot be written to (for the frozen scene records)."""
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a
