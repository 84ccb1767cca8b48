"""Where a release candidate's rest angle meets its aim: two batched zooms on its grid bracket.

The release solver (:mod:`jaxpivot.action.release`) finds, on its grid of release times, the
interval [a, b] (s) where a candidate's nominal rest angle theta_f(t) crosses its aim (or, for
a run of release times that lands within delta without crossing it, the grid points around
its best one). :func:`refine` locates the crossing in every candidate at once:

1. **Zoom 1.** ``ZOOM`` release times evenly spread over each candidate's [a, b] (C x ZOOM
   lanes, one call of the stop model); the sign change of theta_f - aim nearest the
   candidate's start is the new bracket, its linear interpolation the new estimate (without a
   sign change: the smallest |theta_f - aim| and its neighbours).
2. **Zoom 2.** The same inside that bracket (one more call): the bracket is then
   (b - a) / (ZOOM - 1)^2 wide (16 us on a 16 ms grid step), and the linear interpolation of
   the crossing is within ~1e-8 rad of the aim on the braking's smooth stretches.

The stop model's cost per call is dominated by its step count (the table's length from the
earliest release on), not by the lanes (a few hundred cost little more than a few), so two
calls of C x ZOOM lanes replace a secant iteration's six calls of C lanes (the solver's
before). The rest angle at the final time is computed by the caller (with the Monte Carlo,
in the same call).
Units: s, rad.
"""

from __future__ import annotations

import numpy as np

from jaxpivot.action._release_mc import release_rest_angles

__all__ = ["ZOOM", "refine"]

ZOOM = 32  # release times per candidate in each zoom


def _zoom(params, theta0, forcing, d, aim, a, b, t_start):
    """One zoom: theta_f - aim at ZOOM times in each [a_c, b_c] (C,), one batched call.
    Returns (t estimate, slope d theta_f / d t (NaN where unknown), new bracket lo, hi)."""
    u = np.linspace(0.0, 1.0, ZOOM)
    tt = a[:, None] + (b - a)[:, None] * u[None, :]
    e = release_rest_angles(params, theta0, d[:, None], forcing, tt) - aim[:, None]
    C = len(d)
    t_est, slope = t_start.copy(), np.full(C, np.nan)
    lo, hi = a.copy(), b.copy()
    for c in range(C):
        ec, tc = e[c], tt[c]
        fin = np.isfinite(ec[:-1]) & np.isfinite(ec[1:])
        cross = np.flatnonzero(fin & ((ec[:-1] == 0) | (ec[:-1] * ec[1:] < 0)))
        if cross.size:
            j = int(cross[np.argmin(np.abs(tc[cross] - t_start[c]))])
            de = ec[j] - ec[j + 1]
            w = ec[j] / de if de != 0 else 0.0
            t_est[c] = tc[j] + w * (tc[j + 1] - tc[j])
            slope[c] = -de / (tc[j + 1] - tc[j])
            lo[c], hi[c] = tc[j], tc[j + 1]
        elif np.isfinite(ec).any():
            j = int(np.nanargmin(np.abs(ec)))
            i0, i1 = max(j - 1, 0), min(j + 1, ZOOM - 1)
            t_est[c] = tc[j]
            if np.isfinite(ec[i0]) and np.isfinite(ec[i1]) and i1 > i0:
                slope[c] = (ec[i1] - ec[i0]) / (tc[i1] - tc[i0])
            lo[c], hi[c] = tc[i0], tc[i1]
    return t_est, slope, lo, hi


def refine(params, theta0, forcing, d, aim, a, b, t_start):
    """The release time of each candidate where its rest angle meets ``aim`` (rad, (C,)), by
    two zooms (module docstring) on its bracket ``a``, ``b`` (s, (C,)) around ``t_start`` (its
    grid estimate, s): (t (C,), slope d theta_f / d t (C,), rad/s, NaN where the zooms found
    no finite neighbours). The caller evaluates theta_f at t. 2 * C * ZOOM rollouts."""
    d, aim = np.asarray(d, float), np.asarray(aim, float)
    a, b, t_start = (np.asarray(x, float) for x in (a, b, t_start))
    t1, _, lo, hi = _zoom(params, theta0, forcing, d, aim, a, b, t_start)
    t2, slope, _, _ = _zoom(params, theta0, forcing, d, aim, lo, hi, t1)
    return t2, slope
