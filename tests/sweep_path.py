"""A short joint path timed in several tests of the timing law (shared by them)."""

from __future__ import annotations

import numpy as np

from jaxpivot.task.options import TORQUE_RESERVE


def shoulder_elbow_sweep(robot) -> tuple[np.ndarray, np.ndarray]:
    """(path (12, 7) rad, torque limits (7,) N m): a 0.9 rad sweep of the shoulder and elbow
    from the robot's neutral pose, and 95 % of its effort limits (the planner's reserve)."""
    q0 = robot.neutral.copy()
    path = np.linspace(q0, q0 + np.array([0.5, 0.3, 0.0, -0.5, 0.0, 0.2, 0.0]), 12)
    return path, TORQUE_RESERVE * np.asarray(robot.effort_limits, float)


def sampled_motion(robot, traj, dt: float = 0.002):
    """(t, q, qd, qdd, motor torques) of ``traj`` every ``dt`` s, its ends included."""
    t = np.linspace(0.0, traj.duration, int(traj.duration / dt) + 2)
    q, qd, qdd = traj.sample(t)
    motor = np.array([robot.motor_torque(*x) for x in zip(q, qd, qdd, strict=True)])
    return t, q, qd, qdd, motor
