"""Local grid refinement: bisect chosen intervals of the timing-law grid.

Two reasons to add grid points, both local:

* the dense check finds an excess in an interval (:mod:`jaxpivot.timing.repair`); the
  overshoot between grid points shrinks like O(Δ²) when the interval is bisected;
* the discretisation costs time there. With s̈ constant on an interval, the binding limit can
  be reached at one end only while the optimal s̈ varies inside: the other end keeps a slack
  σ_i (the difference, in fractions of the limit, of the binding row between the two ends; up
  to 2 where the profile switches from accelerating to braking). The time lost in interval i
  is about ``LOSS_FACTOR`` · σ_i · (t_{i+1} − t_i) and halves when it is bisected, so the
  duration converges like O(Δ). :func:`duration_refinement` picks the intervals that lose
  the most (half of the estimated loss, within a point budget) while the estimate is above
  the target; the timing law re-solves and repeats (twice at most). ``LOSS_FACTOR`` = 0.35 was fitted on Baxter paths against a fine-grid reference
  (benchmarks/timing.py): the true loss was 0.14–0.42 × Σσ dt, so the estimate is pessimistic
  on smooth and long curvy paths and about right on sharp ones.
"""

from __future__ import annotations

import numpy as np

from jaxpivot.timing import topp

LOSS_FACTOR = 0.35


def bisect(grid: np.ndarray, fac: dict, bad: np.ndarray):
    """Insert the midpoints of the intervals ``bad`` (bool (N-1,)) into ``grid`` (N,).

    ``fac`` maps names to per-point arrays (N, k); the inserted points get the smaller of
    their two neighbours' values. Returns the new grid and dict.
    """
    idx = np.flatnonzero(bad)
    new = 0.5 * (grid[idx] + grid[idx + 1])
    order = np.argsort(np.concatenate([grid, new]), kind="stable")
    out = {k: np.concatenate([f, np.minimum(f[idx], f[idx + 1])])[order] for k, f in fac.items()}
    return np.concatenate([grid, new])[order], out


def interval_loss(prob: topp.GridProblem, b: np.ndarray) -> np.ndarray:
    """Estimated time lost to the discretisation in each interval, s (N-1,).

    The stage rows of ``prob`` are the point rows at s_i (first half) and at s_{i+1} (second
    half, :func:`jaxpivot.timing.constraints.stage_rows`).
    """
    a = np.diff(b) / (2.0 * prob.delta)
    v = prob.c * a[:, None] + prob.d * b[:-1, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(v >= 0.0, v / prob.hi, -v / prob.lo)       # signed fraction of the bound
        u = np.where(np.isfinite(u), u, 0.0) * np.where(v >= 0.0, 1.0, -1.0)
    m = u.shape[1] // 2
    left, right = u[:, :m], u[:, m:]
    top = np.maximum(np.abs(left), np.abs(right))
    j = np.argmax(top, axis=1)
    i = np.arange(a.shape[0])
    sigma = np.where(top[i, j] > 0.999, np.abs(left[i, j] - right[i, j]), 0.0)
    return LOSS_FACTOR * sigma * np.diff(topp.traversal_times(b, prob.delta))


def duration_refinement(prob: topp.GridProblem, b: np.ndarray, target: float,
                        budget: int) -> np.ndarray:
    """Intervals to bisect (bool (N-1,)): none if the estimated relative time loss is below
    ``target``; else the largest losses that make up half of it, at most ``budget``."""
    loss = interval_loss(prob, b)
    total = float(loss.sum())
    bad = np.zeros(loss.shape[0], dtype=bool)
    if total <= target * float(topp.traversal_times(b, prob.delta)[-1]) or budget <= 0:
        return bad
    order = np.argsort(loss)[::-1]
    k = int(np.searchsorted(np.cumsum(loss[order]), 0.5 * total)) + 1
    bad[order[:min(k, budget)]] = True
    return bad
