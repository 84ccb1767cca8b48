"""The arm's motion as the pivot side's forcing: the braking stop model's tables.

The gripper's motion along a trajectory (Pinocchio, :mod:`jaxpivot.arm.motion`), sampled
every ``TABLE_DT`` s, becomes a :class:`~jaxpivot.pivot.forcing.Forcing` table on the
segment's clock, padded with rest samples to a bucket size (so that plans share shapes). Under
a servo controller the table is taken on the motion the arm executes
(:func:`executed_motion`), not on the reference.

Times in s from the segment start, world = robot base frame.
"""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.pivot.batching import table_bucket
from jaxpivot.task._context import EXECUTED_TAIL

TABLE_DT = 1e-3  # s between forcing samples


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
