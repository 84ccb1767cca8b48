"""The release solver's candidates on its grid of (d, t_release): the runs of release times that
land within delta of the aim, each with its start time, bracket and ends.

For each finger distance d the nominal errors e(t) = theta_f - aim on the grid of release
times are cut into runs of consecutive times with |e| <= delta; a run gives one candidate
(:func:`window`): its start time (the first crossing e = 0 by linear interpolation, else the
smallest |e|), the grid's estimate of e there, the grid bracket a refinement searches
(:mod:`jaxpivot.action._release_refine`) and the run's ends where |e| = delta. Units: s, rad.
"""

from __future__ import annotations

import numpy as np

__all__ = ["candidates", "edge", "runs", "window"]


def runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [i, j] (inclusive) of consecutive True values of a 1-D bool array."""
    out, start = [], None
    for i, v in enumerate(ok):
        if v and start is None:
            start = i
        if not v and start is not None:
            out.append((start, i - 1))
            start = None
    if start is not None:
        out.append((start, len(ok) - 1))
    return out


def edge(t, e, i_in, i_out, delta) -> float:
    """Where |e| = delta between grid points i_in (inside) and i_out (outside), by linear
    interpolation of |e|; the grid point itself past either end of the grid."""
    if i_out < 0 or i_out >= len(t):
        return float(t[i_in])
    a, b = abs(e[i_in]), abs(e[i_out])
    u = (delta - a) / (b - a) if b != a else 0.0
    return float(t[i_in] + min(max(u, 0.0), 1.0) * (t[i_out] - t[i_in]))


def candidates(t, e, d_set, delta, aims=((0.0, 0.0),)) -> list[dict]:
    """One candidate per success run per d and aim: its start time (crossing or middle) and
    window. ``aims``: (offset, shift) pairs, rad: the candidate lands within delta of
    theta_d + shift (``offset`` = |shift|, 0 for theta_d itself; see ``_aims`` of
    :mod:`jaxpivot.action.release`)."""
    out = []
    for off, shift in aims:
        ea = e - shift  # theta_f minus the aim
        for k, d in enumerate(d_set):
            for i, j in runs(np.abs(ea[k]) <= delta):
                out.append({"d": float(d), **window(t, ea[k], i, j, delta), "shift": shift,
                            "offset": off})  # fmt: skip
    return out


def window(t, e, i, j, delta) -> dict:
    """The start time (the first crossing e = 0, else the smallest |e|), the grid's estimate
    of e there (``e``, rad: 0 at a crossing), the grid bracket around it (``a``, ``b``, s: the
    crossing's grid interval, else the best point's neighbours inside the run's ends) and the
    ends of the success run [i, j] of one finger distance's errors ``e`` (T,)."""
    lo, hi = edge(t, e, i, i - 1, delta), edge(t, e, j, j + 1, delta)
    cross = [m for m in range(i, j) if e[m] == 0 or e[m] * e[m + 1] < 0]
    if cross:
        m = cross[0]
        u = e[m] / (e[m] - e[m + 1]) if e[m] != e[m + 1] else 0.0
        tc, e_t = float(t[m] + u * (t[m + 1] - t[m])), 0.0
        a, b = float(t[m]), float(t[m + 1])
    else:
        m = int(i + np.argmin(np.abs(e[i:j + 1])))
        tc, e_t = float(t[m]), float(e[m])
        a, b = max(float(t[max(m - 1, 0)]), lo), min(float(t[min(m + 1, len(t) - 1)]), hi)
    return {"t": tc, "lo": lo, "hi": hi, "a": a, "b": b, "e": e_t}
