"""Two small pieces every simulated re-pivot shares: the draws' friction applied to the object,
and the chance that an object is already within the tolerance given the camera's reading."""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.pivot.params import ObjectParams

__all__ = ["p_within", "perturbed"]

_erf = np.vectorize(math.erf, otypes=[float])


def p_within(perceived_error, delta, sigma):
    """P(|true error| <= delta | perceived error (rad)), camera error normal(0, ``sigma`` rad),
    flat prior; NaN counts as far off."""
    e = np.nan_to_num(np.asarray(perceived_error, float), nan=np.inf)
    if sigma == 0:
        return (np.abs(e) <= delta).astype(float)
    s = sigma * math.sqrt(2.0)
    return 0.5 * (_erf((delta - e) / s) - _erf((-delta - e) / s))


def perturbed(params: ObjectParams, mu_factor, sigma_k_factor, spread: float) -> ObjectParams:
    """``params`` with per-sample friction factors (unchanged when the spread is 0)."""
    if spread == 0.0:
        return params
    return params.replace(mu=params.mu * mu_factor, sigma_k=params.sigma_k * sigma_k_factor,
                          sigma_k_static=None if params.sigma_k_static is None
                          else params.sigma_k_static * sigma_k_factor)  # fmt: skip
