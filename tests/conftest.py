"""Test-suite set-up: JAX's persistent compilation cache (see ``jaxpivot.cli._cache``), shared
with the command line, so that compiled kernels survive between runs of the suite."""

from jaxpivot.cli._cache import enable_compilation_cache

enable_compilation_cache()
