"""Local grid refinement: split chosen intervals of the timing-law grid.

Two reasons to add grid points, both local:

* the dense check finds an excess in an interval (:mod:`jaxpivot.timing.repair`); the
  overshoot between grid points shrinks like O(Δ²) when the interval is bisected;
* the discretisation costs time there. With s̈ constant on an interval, the binding limit can
  be reached at one end only while the optimal s̈ varies inside: the other end keeps a slack
  σ_i (the difference, in fractions of the limit, of the binding row between the two ends; up
  to 2 where the profile switches from accelerating to braking). The time lost in interval i
  is about ``LOSS_FACTOR`` · σ_i · (t_{i+1} − t_i) and shrinks k-fold when the interval is
  split into k, so the duration converges like O(Δ). :func:`duration_refinement` splits the
  intervals in proportion to the square root of their loss (what minimises the remaining loss
  for a given number of new points) until the estimate meets the target or the budget is
  spent. ``LOSS_FACTOR`` = 0.35 was fitted on Baxter paths against a fine-grid reference
  (benchmarks/timing.py): the true loss was 0.14–0.42 × Σσ dt, so the estimate is
  pessimistic on smooth and long curvy paths and about right on sharp ones.
"""

from __future__ import annotations

import numpy as np

from jaxpivot.timing import topp

LOSS_FACTOR = 0.35
MAX_PARTS = 8


def subdivide(grid: np.ndarray, fac: dict, parts: np.ndarray):
    """Split interval i of ``grid`` (N,) into ``parts[i]`` ≥ 1 equal intervals (ints (N-1,)).

    ``fac`` maps names to per-point arrays (N, k); the inserted points get the smaller of
    their interval's two end values. Returns the new grid and dict.
    """
    parts = np.asarray(parts, dtype=int)
    idx = np.repeat(np.arange(parts.shape[0]), parts - 1)
    first = np.cumsum(parts - 1) - (parts - 1)             # where each interval's points start
    frac = (np.arange(idx.shape[0]) - first[idx] + 1) / parts[idx]
    new = grid[idx] + frac * (grid[idx + 1] - grid[idx])
    order = np.argsort(np.concatenate([grid, new]), kind="stable")
    out = {k: np.concatenate([f, np.minimum(f[idx], f[idx + 1])])[order] for k, f in fac.items()}
    return np.concatenate([grid, new])[order], out


def bisect(grid: np.ndarray, fac: dict, bad: np.ndarray):
    """Insert the midpoints of the intervals ``bad`` (bool (N-1,)); see :func:`subdivide`."""
    return subdivide(grid, fac, np.where(bad, 2, 1))


def overshoot_parts(excess: np.ndarray, tol: float) -> np.ndarray:
    """Parts to split each interval into (ints (N-1,)) so that an overshoot ``excess`` (N-1,)
    above ``tol`` falls to about tol / 2: it shrinks like O(Δ²), so k = ⌈√(2 excess / tol)⌉,
    at least 2 for a bad interval, at most ``MAX_PARTS``; 1 where excess ≤ tol."""
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.ceil(np.sqrt(2.0 * np.maximum(excess, 0.0) / max(tol, 1e-12)))
    return np.where(excess > tol, np.clip(k, 2, MAX_PARTS), 1).astype(int)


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
    """How many parts to split each interval into (ints (N-1,), 1 = keep).

    Splitting interval i into k_i parts divides its estimated loss by k_i; with at most
    ``budget`` new points, k_i ∝ √loss_i minimises the remaining loss (capped at
    ``MAX_PARTS``). Nothing is split when the estimated relative loss is below ``target``;
    otherwise the split stops at the target or the budget.
    """
    loss = interval_loss(prob, b)
    goal = target * float(topp.traversal_times(b, prob.delta)[-1])
    keep = np.ones(loss.shape[0], dtype=int)
    if loss.sum() <= goal or budget <= 0:
        return keep
    root = np.sqrt(loss)

    def parts(scale):
        return np.clip(np.ceil(root / scale), 1, MAX_PARTS).astype(int)

    lo, hi = 0.0, float(root.max())        # scale: small = many points
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        k = parts(mid)
        if (k - 1).sum() > budget or (loss / k).sum() < goal:
            lo = mid
        else:
            hi = mid
    return parts(hi)
