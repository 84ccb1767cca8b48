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

__all__ = ["GAIN_NODES", "GainNodes", "active", "delays", "forcing_nodes", "gain_nodes",
           "interpolate", "node_weights", "predict_nodes", "robot_controller"]  # fmt: skip

GAIN_NODES = 7
"""Gain factors at which the servo's execution is predicted per pivot (linear interpolation
between them: over the ±3 sigma span of a 10 % gain error, 0.1 apart)."""


def active(noise) -> bool:
    """True when ``noise`` (a NoiseModel) has a tracking error (gain or latency) to draw."""
    return bool(getattr(noise, "tracking_gain", 0.0) or getattr(noise, "latency_jitter", 0.0))


def robot_controller(robot) -> Controller:
    """The robot file's controller (``robot.spec.controller``), the default computed torque
    without one."""
    ctrl = getattr(getattr(robot, "spec", None), "controller", None)
    return default_controller(int(robot.nq)) if ctrl is None else ctrl


def delays(latency: float, extra) -> np.ndarray:
    """How much later the arm runs than under its nominal ``latency`` (s) when the latency is
    ``extra`` (s, (n,)) longer, the total kept at 0 s or more (as ``perturbed``): (n,), s."""
    L = float(latency)
    return np.maximum(L + np.asarray(extra, float), 0.0) - L


def gain_nodes(factors, spread: float = 0.0, count: int = GAIN_NODES) -> np.ndarray:
    """``count`` gain factors evenly over the span of 1 (the robot file's gains), 1 ± 3
    ``spread`` (the noise model's ``tracking_gain``; at least 0.1, as the draws) and the drawn
    ``factors`` ((n,) multipliers, > 0): the same nodes for every draw of a noise model but
    the rare one past 3 sigma. One node where all are 1."""
    f = np.asarray(factors, float)
    s = 3.0 * float(spread)
    lo, hi = min(float(f.min()), max(1.0 - s, 0.1)), max(float(f.max()), 1.0 + s)
    return np.array([lo]) if hi - lo <= 1e-12 * hi else np.linspace(lo, hi, int(count))


def node_weights(nodes: np.ndarray, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(i0, i1, w) per value of ``x`` (n,): ``x = (1 - w) nodes[i0] + w nodes[i1]`` with
    neighbouring nodes (``nodes`` increasing, (G,); x clipped into their span)."""
    nodes = np.asarray(nodes, float)
    x = np.clip(np.asarray(x, float), nodes[0], nodes[-1])
    if nodes.size == 1:
        z = np.zeros(x.shape, int)
        return z, z, np.zeros(x.shape)
    i1 = np.clip(np.searchsorted(nodes, x, side="right"), 1, nodes.size - 1)
    i0 = i1 - 1
    return i0, i1, (x - nodes[i0]) / (nodes[i1] - nodes[i0])


def interpolate(values, weights) -> np.ndarray:
    """Per sample, ``values`` (G, n, ...) at the samples' nodes blended by ``weights``
    (:func:`node_weights`): (n, ...)."""
    i0, i1, w = weights
    v = np.asarray(values, float)
    cols = np.arange(v.shape[1])
    w = w.reshape(w.shape + (1,) * (v.ndim - 2))
    return (1.0 - w) * v[i0, cols] + w * v[i1, cols]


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
