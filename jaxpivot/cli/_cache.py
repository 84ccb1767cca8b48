"""The command line's compilation cache: :func:`jaxpivot.cache.enable_compilation_cache`, on
unless ``JAXPIVOT_XLA_CACHE=off`` (the CLI is an application, so it may configure JAX)."""

from __future__ import annotations

from jaxpivot.cache import enable_compilation_cache

__all__ = ["enable_compilation_cache"]
