"""NoiseModel's tracking errors drawn through the arm's controller (issue 30).

A draw of :class:`~jaxpivot.action.noise.NoiseSample` carries a gain factor g and an extra
command latency e per sample: the arm runs ``perturbed(controller, g, e)``
(:func:`jaxpivot.arm.controller.perturbed`) instead of its robot file's controller. ``simulate``
(:mod:`jaxpivot.sim.execution`) and the MuJoCo replay's Monte Carlo
(:mod:`jaxpivot.sim._replay_mc`) draw them the same way:

* **Latency**: the arm starts at rest and every controller is time invariant, so a latency
  longer by s = max(L + e, 0) − L (:func:`delays`; L the robot file's latency, the total never
  below 0 s) runs the same executed motion s later, exactly. A release at t on it is the
  release at t − s on the unshifted motion; the arm's tracking error at t is the unshifted
  one's at t − s.
* **Gains** (only under a :class:`~jaxpivot.arm.controller.Servo`, the controller whose
  executed motion the planner predicts, :func:`jaxpivot.task.braking.executed_motion`; computed
  torque follows its reference whatever its gains): the servo's response to the pivot segment's
  reference is predicted (:func:`jaxpivot.timing.tracking.predict_execution`) at
  ``GAIN_NODES`` factors evenly spanning the drawn ones (:func:`gain_nodes`); a sample's
  outcome is interpolated linearly in g between the two nodes around its factor
  (:func:`node_weights`). So a pivot costs ``GAIN_NODES`` predictions (about 1 s each on the
  demo's segments), not one per sample; each node's outcomes are one batched call.

Times in s on the segment's clock, angles in rad.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxpivot.arm.controller import Controller, Servo, default_controller, perturbed
from jaxpivot.gain_nodes import GAIN_NODES, delays, gain_nodes, interpolate, node_weights

__all__ = ["GAIN_NODES", "GainNodes", "active", "delays", "forcing_nodes", "gain_nodes",
           "interpolate", "node_weights", "predict_nodes", "robot_controller"]  # fmt: skip
# GAIN_NODES, delays, gain_nodes, interpolate, node_weights: jaxpivot.gain_nodes (pure numpy,
# shared with the release solver's Monte Carlo and the planner), re-exported here


def active(noise) -> bool:
    """True when ``noise`` (a NoiseModel) has a tracking error (gain or latency) to draw."""
    return bool(getattr(noise, "tracking_gain", 0.0) or getattr(noise, "latency_jitter", 0.0))


def robot_controller(robot) -> Controller:
    """The robot file's controller (``robot.spec.controller``), the default computed torque
    without one."""
    ctrl = getattr(getattr(robot, "spec", None), "controller", None)
    return default_controller(int(robot.nq)) if ctrl is None else ctrl


class GainNodes(NamedTuple):
    """The servo's predicted executions at the gain factors ``factors`` (G,): ``executions``
    (G :class:`~jaxpivot.timing.tracking.Execution`, each under ``perturbed(servo, f)``, on one
    time grid) and ``reference``, the trajectory they track."""

    factors: np.ndarray
    executions: tuple
    reference: object

    def trajectories(self) -> list:
        """The executions as trajectories (``executed_trajectory``), one per node."""
        from jaxpivot.timing.tracking import executed_trajectory

        return [executed_trajectory(ex, self.reference) for ex in self.executions]

    def state_offset(self, factors, t) -> tuple[np.ndarray, np.ndarray]:
        """How far each sample's arm (gain factor ``factors`` (n,)) is ahead of the arm under
        the nominal gains at times ``t`` (s, (n,)): (q_g − q_1, q̇_g − q̇_1), (n, nq) each, rad
        and rad/s, both arms interpolated between the nodes (factor 1 clipped into their
        span)."""
        t = np.asarray(t, float)
        q = np.stack([_at(ex.t, ex.q, t) for ex in self.executions])
        qd = np.stack([_at(ex.t, ex.qd, t) for ex in self.executions])
        w = node_weights(self.factors, factors)
        one = node_weights(self.factors, np.ones(t.shape))
        return interpolate(q, w) - interpolate(q, one), interpolate(qd, w) - interpolate(qd, one)


def _at(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``values`` (M, nq) sampled at ``times`` (M,), linearly interpolated at ``t`` (n,):
    (n, nq)."""
    return np.stack([np.interp(t, times, c) for c in values.T], axis=-1)


_CACHE: dict = {}
_CACHE_SIZE = 8  # pivots whose gain nodes are kept (simulate and the replay call again)


def predict_nodes(robot, traj, servo: Servo, factors, t_end: float) -> GainNodes:
    """The executions of ``traj`` under ``servo`` with its gains scaled by each of
    ``factors`` (G,), predicted until ``t_end`` (s) by
    :func:`~jaxpivot.timing.tracking.predict_execution`; the last few are kept (the same
    robot, trajectory, servo, factors and t_end give the same nodes)."""
    from jaxpivot.timing.tracking import predict_execution

    f = np.asarray(factors, float)
    key = (id(robot), id(traj), servo.kind, tuple(servo.kp), tuple(servo.kd), servo.latency,
           servo.gravity_compensation, servo.feed_forward, tuple(f), float(t_end))  # fmt: skip
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is robot and hit[1].reference is traj:
        return hit[1]
    out = tuple(predict_execution(robot, traj, perturbed(servo, float(g)), t_end=t_end)
                for g in f)  # fmt: skip
    nodes = GainNodes(f, out, traj)
    while len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (robot, nodes)
    return nodes


def forcing_nodes(robot, traj, forcing, factors, spread: float = 0.0):
    """The stop model's forcing tables of a braking pivot under the robot file's servo with
    its gains scaled: (nodes (G,), G :class:`~jaxpivot.pivot.forcing.Forcing`), the nodes
    from :func:`gain_nodes` of the drawn ``factors`` (n,) and ``spread``, each table the
    executed motion of ``traj`` (the pivot segment's reference, predicted until
    ``EXECUTED_TAIL`` s after its end, as :func:`jaxpivot.task.braking.executed_motion`
    does) from the plan's table ``forcing``'s start on (its grid, for a plan made for this
    servo). None when the robot file's controller is not a servo (its gains do not move the
    executed motion)."""
    from jaxpivot.task.braking import EXECUTED_TAIL, forcing_table

    servo = robot_controller(robot)
    if not isinstance(servo, Servo):
        return None
    nodes = gain_nodes(factors, spread)
    gn = predict_nodes(robot, traj, servo, nodes, float(traj.duration) + EXECUTED_TAIL)
    t0 = float(forcing.t0)
    return nodes, [forcing_table(robot, tr, t0, bucket=False) for tr in gn.trajectories()]
