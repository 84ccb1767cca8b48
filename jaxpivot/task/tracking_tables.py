"""The noise model as the release solver draws it: the controller's tracking errors attached.

Where the scene's noise model has a tracking-error source (``tracking_gain``,
``latency_jitter``; :meth:`jaxpivot.action.noise.NoiseModel.paper_tracking`), the braking
pivot's release is chosen under those draws, as ``simulate`` executes them
(:mod:`jaxpivot.sim.tracking_draws`): :func:`tracked_noise` predicts the robot file's servo
tracking the pivot's reference at the gain nodes (:func:`jaxpivot.gain_nodes.gain_nodes`:
``GAIN_NODES`` factors over 1 ± 3 ``tracking_gain``;
:func:`jaxpivot.timing.tracking.predict_execution` until ``EXECUTED_TAIL`` s after its end),
turns each executed motion into a forcing table on the release table's clock, and attaches
them with the robot file's latency (:class:`jaxpivot.action.tracking_mc.TrackedNoise`). Under
a controller whose gains do not move the executed motion (computed torque, a lag) or without
a gain error the one table is the release's own (the latency still drawn). Without a
tracking source the noise model is returned as it is.

Cost: ``GAIN_NODES`` servo predictions per pivot trajectory (about 1 s each on the demo's
segments, idle), kept for the last few trajectories. Times in s, angles in rad.
"""

from __future__ import annotations

import numpy as np

__all__ = ["tracked_noise"]

_CACHE: dict = {}
_CACHE_SIZE = 8


def _active(noise) -> bool:
    return bool(getattr(noise, "tracking_gain", 0.0) or getattr(noise, "latency_jitter", 0.0))


def _node_tables(robot, traj, servo, factors, t0: float, table) -> tuple:
    """The forcing tables (``table(executed trajectory, t0)``) of ``traj`` executed under
    ``servo`` with its gains scaled by each of ``factors``; the last few kept (same robot,
    trajectory, servo, factors and clock)."""
    from jaxpivot.arm.controller import perturbed
    from jaxpivot.task._context import EXECUTED_TAIL
    from jaxpivot.timing.tracking import executed_trajectory, predict_execution

    key = (id(robot), id(traj), repr(servo), tuple(np.asarray(factors, float)), float(t0))
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is robot and hit[1] is traj:
        return hit[2]
    t_end = float(traj.duration) + EXECUTED_TAIL
    out = []
    for g in factors:
        ex = predict_execution(robot, traj, perturbed(servo, float(g)), t_end=t_end)
        out.append(table(executed_trajectory(ex, traj), t0))
    while len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (robot, traj, tuple(out))
    return tuple(out)


def tracked_noise(robot, traj, forcing, noise, table):
    """``noise`` with the executed motions of ``traj`` (the pivot's reference, rest to rest)
    under the robot file's controller attached for the release's Monte Carlo (module
    docstring); ``forcing``: the release's table (the executed motion at the robot file's
    gains, from the release window's start); ``table(trajectory, t0)``: the forcing table of
    a motion from ``t0`` s on on ``forcing``'s grid (the braking pivot's ``forcing_table``
    without the bucket). ``noise`` itself where it is None or has no tracking source."""
    if noise is None or not _active(noise):
        return noise
    from jaxpivot.action.tracking_mc import TrackingTables, tracked
    from jaxpivot.arm.controller import Servo, default_controller
    from jaxpivot.gain_nodes import gain_nodes

    ctrl = getattr(getattr(robot, "spec", None), "controller", None)
    ctrl = default_controller(int(robot.nq)) if ctrl is None else ctrl
    factors, tables = np.ones(1), (forcing,)
    if isinstance(ctrl, Servo) and noise.tracking_gain:
        factors = gain_nodes(np.ones(1), noise.tracking_gain)
        tables = _node_tables(robot, traj, ctrl, factors, float(forcing.t0), table)
    return tracked(noise, TrackingTables(factors, tables, float(ctrl.latency)))
