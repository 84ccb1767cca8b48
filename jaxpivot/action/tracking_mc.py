"""The arm controller's tracking errors in the release solver's Monte Carlo (issue 30).

``simulate`` draws :class:`~jaxpivot.action.noise.NoiseModel`'s ``tracking_gain`` and
``latency_jitter`` through the robot file's controller (:mod:`jaxpivot.sim.tracking_draws`):
a sample's arm runs late by its extra latency, and under a servo on the servo's executed motion
at its gain factor (interpolated between a few predicted gain nodes). The release solver sees
only forcing tables, so the planner hands it those motions: :class:`TrackedNoise` is the
scene's noise model with :class:`TrackingTables` attached (the executed motion's forcing table
at each gain node, on the release window's clock, and the robot file's latency;
:func:`jaxpivot.task.tracking_tables.tracked_noise` builds it). Its Monte Carlo
(:func:`jaxpivot.action._release_mc.success_rates`) then draws per sample a gain factor
``max(1 + tracking_gain z, 0.1)`` and an extra latency ``latency_jitter z`` (two more
Latin-hypercube columns, drawn after the others: the other errors' draws are unchanged) and
lands each release as ``simulate`` does: the fingers' command meets the arm
:func:`~jaxpivot.gain_nodes.delays` s later on its path, the swing runs on the two gain nodes'
tables around the sample's factor, blended linearly. A plain NoiseModel (no tables) keeps the
old Monte Carlo, whatever its tracking fields.

Units: SI, angles in rad, times on the forcing table's clock (s).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from jaxpivot.action.noise import NoiseModel, normal_quantile
from jaxpivot.errors import InvalidInputError
from jaxpivot.gain_nodes import delays, node_weights

__all__ = ["TrackedNoise", "TrackingTables", "draws", "shift", "tracked", "tracked_rest_angles"]


class TrackingTables(NamedTuple):
    """The arm's executed motion at a few controller gain factors, for the release's Monte Carlo.

    Attributes:
        factors: (G,) increasing gain factors (1: the robot file's gains); ``(1.0,)`` where
            the gains do not move the executed motion (not a servo, or no gain error).
        forcings: G :class:`~jaxpivot.pivot.forcing.Forcing` tables, one per factor, on one
            clock (the release window's table's start ``t0``).
        latency: the robot file's command latency L, s (a drawn extra ``e`` delays the arm by
            ``max(L + e, 0) - L``).
    """

    factors: np.ndarray
    forcings: tuple
    latency: float = 0.0


class TrackedNoise(NoiseModel):
    """A :class:`~jaxpivot.action.noise.NoiseModel` with the controller's executed motions
    attached (``tables``, a :class:`TrackingTables`): the release solver's Monte Carlo draws
    the tracking errors on them (module docstring). Made by :func:`tracked`; its fields and
    checks are the NoiseModel's (``replace`` returns a plain copy without the tables)."""

    tables: TrackingTables | None = None

    def replace(self, **changes) -> NoiseModel:
        """A plain NoiseModel with some fields changed (the tables stay behind)."""
        return NoiseModel(**{**self.to_dict(), **changes})


def tracked(noise: NoiseModel, tables: TrackingTables) -> TrackedNoise:
    """``noise`` with ``tables`` attached (a :class:`TrackedNoise`); refused where ``tables``
    does not give one forcing table per gain factor, factors increasing and > 0."""
    f = np.asarray(tables.factors, float)
    if f.ndim != 1 or f.size == 0 or len(tables.forcings) != f.size or np.any(f <= 0) or np.any(
            np.diff(f) <= 0):  # fmt: skip
        raise InvalidInputError(f"tracking tables need one forcing table per gain factor, the "
                                f"factors increasing and > 0; got factors {f.tolist()} and "
                                f"{len(tables.forcings)} tables")  # fmt: skip
    out = TrackedNoise(**noise.to_dict())
    object.__setattr__(out, "tables", TrackingTables(f, tuple(tables.forcings),
                                                     float(tables.latency)))  # fmt: skip
    return out


def draws(noise: NoiseModel, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Latin-hypercube draws (n,) of the gain factor (``"gain"``, ``max(1 + tracking_gain z,
    0.1)``, as :meth:`NoiseModel.sample`) and the extra latency (``"latency"``, s)."""
    u = (np.stack([rng.permutation(n) for _ in range(2)]) + rng.uniform(size=(2, n))) / n
    z = normal_quantile(np.clip(u, 1e-12, 1 - 1e-12))
    return {"gain": np.maximum(1.0 + noise.tracking_gain * z[0], 0.1),
            "latency": noise.latency_jitter * z[1]}  # fmt: skip


def shift(tables: TrackingTables, latency) -> np.ndarray:
    """How much later the arm runs (s, (n,)) at extra latencies ``latency`` (s, (n,))."""
    return delays(tables.latency, latency)


def tracked_rest_angles(rest_angles, tables: TrackingTables, gain, theta0, d, t, speed_scale,
                        turn) -> np.ndarray:  # fmt: skip
    """Rest angles (rad) of releases on the executed motion at each lane's gain factor: every
    argument broadcast together (the last axis: the samples, ``gain`` (n,) along it), each
    lane swung on the two gain nodes' tables around its factor (one ``rest_angles`` call per
    node on the lanes that need it) and blended linearly. ``rest_angles(theta0, d, forcing,
    t, speed_scale, turn)`` swings flat lanes on one table."""
    shape = np.broadcast_shapes(*(np.shape(x) for x in (theta0, d, t, speed_scale, turn, gain)))
    lanes: list[Any] = [np.broadcast_to(np.asarray(x, float), shape).ravel()
                        for x in (theta0, d, t, speed_scale, turn)]  # fmt: skip
    i0, i1, w = (np.broadcast_to(a, shape).ravel() for a in node_weights(tables.factors, gain))
    lo, hi = np.zeros(w.shape), np.zeros(w.shape)
    for j, forcing in enumerate(tables.forcings):
        need = (i0 == j) | (i1 == j)
        if not need.any():
            continue
        th = np.asarray(rest_angles(*(x[need] for x in lanes[:2]), forcing,
                                    *(x[need] for x in lanes[2:])), float)  # fmt: skip
        lo[need & (i0 == j)] = th[(i0 == j)[need]]
        hi[need & (i1 == j)] = th[(i1 == j)[need]]
    return ((1.0 - w) * lo + w * hi).reshape(shape)
