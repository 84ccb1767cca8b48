"""Gain nodes: a few controller gain factors at which an executed motion is predicted, and the
blend between them at a drawn factor (issue 30's tracking errors). Pure numpy, shared by the
release solver's Monte Carlo (:mod:`jaxpivot.action.tracking_mc`), the planner
(:mod:`jaxpivot.task.tracking_tables`) and ``simulate`` / the MuJoCo replay
(:mod:`jaxpivot.sim.tracking_draws`, which documents the model): a sample's outcome is
interpolated linearly in its gain factor between the two nodes around it; a command latency
longer by ``e`` delays the whole executed motion (:func:`delays`).

Gain factors are multipliers of the robot file's gains (1: as there); times in s.
"""

from __future__ import annotations

import numpy as np

__all__ = ["GAIN_NODES", "delays", "gain_nodes", "interpolate", "node_weights"]

GAIN_NODES = 7
"""Gain factors at which the servo's execution is predicted per pivot (linear interpolation
between them: over the ±3 sigma span of a 10 % gain error, 0.1 apart)."""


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
