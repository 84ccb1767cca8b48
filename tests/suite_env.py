"""The environment that points a child Python's JAX at the test suite's compilation cache
(conftest.py turns it on for the suite's own process): for a test whose subject is not the
cold start (tests/test_cold_start.py's) and whose child does not turn the cache on itself (a
script of examples/, a ``python -c`` program). JAX's own variables, read at its import."""

from __future__ import annotations

from jaxpivot.cache import enable_compilation_cache


def suite_cache_env() -> dict[str, str]:
    """``JAX_COMPILATION_CACHE_DIR`` and the thresholds that cache every compilation, for the
    folder the suite uses; empty where the cache is off (``JAXPIVOT_XLA_CACHE=off``)."""
    folder = enable_compilation_cache()  # the folder conftest.py turned on (the same settings)
    if folder is None:
        return {}
    return {"JAX_COMPILATION_CACHE_DIR": str(folder),
            "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
            "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0"}  # fmt: skip
