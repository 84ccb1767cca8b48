"""The pivot physics (eqs. 1-4): object parameters, the batched swing to rest, sweeps.

Pure JAX, float64 inside each public call; knows nothing of robots.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "Regime": "jaxpivot.pivot.dynamics",
    "SwingResult": "jaxpivot.pivot.dynamics",
    "rest_angle": "jaxpivot.pivot.dynamics",
    "rest_band": "jaxpivot.pivot.dynamics",
    "static_equilibrium": "jaxpivot.pivot.dynamics",
    "swing": "jaxpivot.pivot.dynamics",
    "swing_core": "jaxpivot.pivot.dynamics",
    "ObjectParams": "jaxpivot.pivot.params",
    "PARAM_FIELDS": "jaxpivot.pivot.params",
    "PARAM_UNITS": "jaxpivot.pivot.params",
    "SweepResult": "jaxpivot.pivot.sweeps",
    "sweep": "jaxpivot.pivot.sweeps",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.pivot.dynamics import (
        Regime,
        SwingResult,
        rest_angle,
        rest_band,
        static_equilibrium,
        swing,
        swing_core,
    )
    from jaxpivot.pivot.params import PARAM_FIELDS, PARAM_UNITS, ObjectParams
    from jaxpivot.pivot.sweeps import SweepResult, sweep
