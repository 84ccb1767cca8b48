"""The pivot physics run at scale or ahead of time: batched parameter sweeps (in memory, out
of core in a Zarr store, filled by ``jax.distributed`` processes) and the stop model's kernels
compiled ahead while a planner works.

Pure JAX on top of :mod:`jaxpivot.pivot`, whose swing it runs; knows nothing of robots.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "AheadOfTime": "jaxpivot.sweeps.ahead",
    "compile_ahead": "jaxpivot.sweeps.ahead",
    "DistributedSweepError": "jaxpivot.sweeps.distributed",
    "StoredSweep": "jaxpivot.sweeps.store",
    "SweepResult": "jaxpivot.sweeps.result",
    "sweep": "jaxpivot.sweeps.grid",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.sweeps.ahead import AheadOfTime, compile_ahead
    from jaxpivot.sweeps.distributed import DistributedSweepError
    from jaxpivot.sweeps.grid import sweep
    from jaxpivot.sweeps.result import SweepResult
    from jaxpivot.sweeps.store import StoredSweep
