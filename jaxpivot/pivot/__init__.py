"""The pivot physics (eqs. 1-4): object parameters, the batched swing to rest, and the stop in
the moving gripper (forcing table, stop_swing).

Pure JAX, float64 inside each public call; knows nothing of robots. Running it at scale or
ahead of time (sweeps, their Zarr store and ``jax.distributed`` fill, compiling the stop
ahead) is :mod:`jaxpivot.sweeps`, one floor up; the kernel store and the pending compilations
it runs through are :mod:`jaxpivot.kernels`, one floor down.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "Regime": "jaxpivot.pivot.dynamics",
    "SwingResult": "jaxpivot.pivot.dynamics",
    "rest_angle": "jaxpivot.pivot.dynamics",
    "rest_band": "jaxpivot.pivot.statics",
    "static_equilibrium": "jaxpivot.pivot.statics",
    "swing": "jaxpivot.pivot.dynamics",
    "swing_core": "jaxpivot.pivot.dynamics",
    "Forcing": "jaxpivot.pivot.forcing",
    "impulse_omega": "jaxpivot.pivot.forcing",
    "paper_omega": "jaxpivot.pivot.forcing",
    "plane_torque": "jaxpivot.pivot.forcing",
    "ObjectParams": "jaxpivot.pivot.params",
    "PARAM_FIELDS": "jaxpivot.pivot.params",
    "PARAM_UNITS": "jaxpivot.pivot.params",
    "StopResult": "jaxpivot.pivot.stop",
    "hold_margin": "jaxpivot.pivot.stop",
    "hold_torque": "jaxpivot.pivot.stop",
    "stop_core": "jaxpivot.pivot.stop",
    "stop_swing": "jaxpivot.pivot.stop",
    "stop_trace": "jaxpivot.pivot.stop",
}

# names that moved to jaxpivot.sweeps: still found here, with a DeprecationWarning
_MOVED = {name: "jaxpivot.sweeps" for name in (
    "AheadOfTime", "compile_ahead", "DistributedSweepError", "StoredSweep", "SweepResult", "sweep")}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS, _MOVED)

if TYPE_CHECKING:
    from jaxpivot.pivot.dynamics import (
        Regime,
        SwingResult,
        rest_angle,
        swing,
        swing_core,
    )
    from jaxpivot.pivot.forcing import Forcing, impulse_omega, paper_omega, plane_torque
    from jaxpivot.pivot.params import PARAM_FIELDS, PARAM_UNITS, ObjectParams
    from jaxpivot.pivot.statics import rest_band, static_equilibrium
    from jaxpivot.pivot.stop import (
        StopResult,
        hold_margin,
        hold_torque,
        stop_core,
        stop_swing,
        stop_trace,
    )
