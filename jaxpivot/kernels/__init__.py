"""The compile machinery: compiled kernels kept on disk between processes
(:mod:`~jaxpivot.kernels.store`) and compilations running ahead on background threads
(:mod:`~jaxpivot.kernels.pending`).

It knows no physics and no robot: it runs jitted functions that it is given, under keys that it
is given. The pivot physics (``jaxpivot.pivot``) runs its kernels through it, and the layers
above (``jaxpivot.sweeps.ahead``, the planner) start compilations through it, so it sits below
both. Nothing here is public API: the user-facing switches are
:func:`jaxpivot.cache.enable_compilation_cache` and :func:`jaxpivot.sweeps.compile_ahead`.
"""

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {}  # no public names (module docstring)

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)
