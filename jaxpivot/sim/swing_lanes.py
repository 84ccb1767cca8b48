"""The swing of eqs. 1-4 on numpy arguments of any broadcast shape, for the simulations.

:func:`swing_flat` flattens the broadcast arguments and pads them to a power-of-two lane count
(at least 64) so that batches of nearby sizes share one compilation of
:func:`jaxpivot.pivot.dynamics.swing`; the corrective re-pivot, the execution's Monte Carlo and
the on-line loop's instantaneous pivots call it. Angles in rad, rates in rad/s, lengths in m.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxpivot.pivot.batching import pad_lanes, padded_length
from jaxpivot.pivot.dynamics import swing
from jaxpivot.pivot.params import ObjectParams


def swing_flat(params: ObjectParams, theta0, omega0, d, g_p, alpha, **options):
    """:func:`jaxpivot.pivot.dynamics.swing` on the broadcast arguments, flattened and padded to a
    power-of-two lane count so that batches of nearby sizes share one compilation.

    Array fields of ``params`` broadcast too. Returns (theta_f, regime) as numpy arrays of the
    broadcast shape (rad; ``Regime`` codes).
    """
    fields = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    arrays = {k: v for k, v in fields.items() if v is not None and np.ndim(v) > 0}
    args = [np.asarray(a, float) for a in (theta0, omega0, d, g_p, alpha)]
    shape = np.broadcast_shapes(*(a.shape for a in args), *(np.shape(v) for v in arrays.values()))
    size = int(np.prod(shape))
    lanes = padded_length(size, minimum=64, power_of_two=True)

    def flat(a):
        return pad_lanes(np.broadcast_to(np.asarray(a, float), shape).reshape(-1), lanes)

    if arrays:
        params = params.replace(**{k: flat(v) for k, v in arrays.items()})
    r = swing(params, *(flat(a) for a in args), **options)
    cut = lambda x: np.asarray(x)[:size].reshape(shape)  # noqa: E731
    return cut(r.theta_f), cut(r.regime)
