"""Limits along a path written as the grid rows of :mod:`jaxpivot.timing.topp`.

Every limit the timing law honours is, at a path point s, linear in (s̈, ṡ²) = (a, b):

* joint acceleration, q̈ = q'(s) a + q''(s) b:                         −A_j ≤ q̈_j ≤ A_j
* motor torque, τ = A(s) a + B(s) b + g_m(s) (:mod:`jaxpivot.timing.torque`):
  −τ_j − g_m,j ≤ A_j a + B_j b ≤ τ_j − g_m,j
* joint velocity, q̇ = q'(s) ṡ:                                 b ≤ v_j² / q'_j(s)²
* gripper speed, |J_lin(q(s)) q'(s)| ṡ ≤ v_g:                  b ≤ v_g² / |J_lin q'|²

A :class:`PointRows` holds the first kind at the grid points ((N, m) arrays); :func:`stage_rows`
turns them into the stage rows of the LP with TOPP-RA's "interpolation" discretisation: each
point constraint holds at both ends of every interval, the one at s_{i+1} rewritten in
(a_i, b_i) through b_{i+1} = b_i + 2Δ_i a_i. Velocity-type limits are bounds on b
(:func:`speed_cap`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class PointRows(NamedTuple):
    """Point constraints lo ≤ F a + G b ≤ hi at the N grid points, each (N, m).

    ``labels`` names the m columns, e.g. ``("acceleration", "right_s0")``; ``scale`` (m,) is
    the nominal limit of each column (for relative excesses and messages).
    """

    F: np.ndarray
    G: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    labels: tuple[tuple[str, str], ...]
    scale: np.ndarray

    def join(self, other: PointRows) -> PointRows:
        """Both sets of columns side by side (m + m')."""
        return PointRows(*(np.concatenate([x, y], axis=1) for x, y in
                           zip(self[:4], other[:4], strict=True)),
                         self.labels + other.labels,
                         np.concatenate([self.scale, other.scale]))


def acceleration_rows(dq, ddq, amax, names, nominal) -> PointRows:
    """|q'_j a + q''_j b| ≤ A_j at the grid points (q', q'' (N, n); A (N, n) or (n,), rad/s²;
    ``nominal`` (n,): the untightened limits, the columns' scale)."""
    A = np.broadcast_to(np.asarray(amax, dtype=float), dq.shape)
    return PointRows(np.asarray(dq), np.asarray(ddq), -A, A,
                     tuple(("acceleration", j) for j in names), np.asarray(nominal, dtype=float))


def stage_rows(pts: PointRows, delta: np.ndarray):
    """(c, d, lo, hi), each (N-1, 2m): the point rows at s_i and at s_{i+1}, in (a_i, b_i)."""
    dcol = np.asarray(delta, dtype=float)[:, None]
    c = np.concatenate([pts.F[:-1], pts.F[1:] + 2.0 * dcol * pts.G[1:]], axis=1)
    d = np.concatenate([pts.G[:-1], pts.G[1:]], axis=1)
    lo = np.concatenate([pts.lo[:-1], pts.lo[1:]], axis=1)
    hi = np.concatenate([pts.hi[:-1], pts.hi[1:]], axis=1)
    return c, d, lo, hi


def speed_cap(rate, vmax) -> np.ndarray:
    """Bound on b = ṡ² (N,) from |rate_k| ṡ ≤ vmax_k for every column k.

    ``rate``: (N, k) velocities per unit ṡ (joint q' in rad, or the gripper's |J_lin q'| in m);
    ``vmax``: (k,) limits. Columns with rate 0 bound nothing (inf).
    """
    rate = np.abs(np.asarray(rate, dtype=float))
    with np.errstate(divide="ignore"):
        return np.min(np.where(rate > 0.0, np.asarray(vmax) ** 2 / rate**2, np.inf), axis=1)
