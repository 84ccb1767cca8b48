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
# s of a preceding motion that a table holds before its start (20 sigma of the paper's release
# jitter; sampling a whole back-off cost 18 ms a table, 0.3 s of exp1's plan)
LEAD_IN = 0.1


def sample_motion(robot, traj, times):
    """The plane channels (:class:`jaxpivot.arm.motion.PlaneChannels`) at ``times`` (s, (M,));
    a time past the trajectory's end gives the final pose at rest, one before its start the
    first pose at rest."""
    from jaxpivot.arm.motion import gripper_motion, plane_channels

    T = float(traj.duration)
    times = np.asarray(times, float)
    q, qd, qdd = traj.sample(np.clip(times, 0.0, T))
    still = (times > T + 1e-12) | (times < -1e-12)
    qd[still], qdd[still] = 0.0, 0.0
    return plane_channels(gripper_motion(robot, q, qd, qdd), robot.gravity)


def forcing_table(robot, traj, t_from: float, *, dt: float = TABLE_DT, bucket: bool = True,
                  before=None):  # fmt: skip
    """The :class:`~jaxpivot.pivot.forcing.Forcing` table of ``traj`` from ``t_from`` (s) on.

    Samples every ``dt`` s on a grid that ends exactly at the trajectory's end (its last row
    holds the left limits there; the arm is at rest from then on). With ``bucket`` the table
    reaches further back, to a bucket size of samples, so that plans share table shapes. Those
    rows before the start hold the state at t = 0 repeated, or with ``before`` (the trajectory
    that ``traj`` follows without a stop, ending at rest where ``traj`` starts: a flick's
    back-off) that trajectory's last ``LEAD_IN`` s, ``before``'s end at t = 0 (its first row
    repeated where the table reaches further back, where no release is drawn): a release
    jittered to before the start sees the braking it lets go in.
    """
    from jaxpivot.pivot.forcing import Forcing

    T = float(traj.duration)
    n = max(int(math.ceil((T - t_from) / dt - 1e-9)), 1)
    K = table_bucket(n + 1) if bucket else n + 1
    times = T - dt * (K - 1) + dt * np.arange(K)
    early = int(np.count_nonzero(times < 0.0))  # rows before the start
    ch = sample_motion(robot, traj, np.concatenate([[0.0], np.minimum(times[early:], T)]))
    if before is None or early == 0:  # the state at t = 0
        head = type(ch)(*(np.repeat(x[:1], early, axis=0) for x in ch))
    else:  # the preceding motion's last LEAD_IN s, its first row repeated before them
        n_in = min(early, int(math.ceil(LEAD_IN / dt)))
        got = sample_motion(robot, before, float(before.duration) + times[early - n_in:early])
        head = type(ch)(*(np.concatenate([np.repeat(x[:1], early - n_in, axis=0), x])
                          for x in got))  # fmt: skip
    ch = type(ch)(*(np.concatenate([h, x[1:]]) for h, x in zip(head, ch, strict=True)))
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
