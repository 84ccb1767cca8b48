"""A persistent XLA compilation cache for the command line and the test suite.

Compiling the batched swing and the action solvers costs seconds per new batch shape, far more
than running them. The CLI (an application, not the library) turns JAX's persistent cache on
so that a second ``jaxpivot demo`` starts warm. The folder is ``$JAXPIVOT_XLA_CACHE`` or
``~/.cache/jaxpivot/xla``; ``JAXPIVOT_XLA_CACHE=off`` disables it. Importing ``jaxpivot`` as a
library never does this.
"""

from __future__ import annotations

import os
from pathlib import Path


def enable_compilation_cache() -> str | None:
    """Point JAX's persistent compilation cache at the jaxpivot folder; returns it (or None)."""
    where = os.environ.get("JAXPIVOT_XLA_CACHE", str(Path.home() / ".cache" / "jaxpivot" / "xla"))
    if where.lower() in ("", "0", "off", "no", "none"):
        return None
    import jax

    Path(where).mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", where)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    return where
