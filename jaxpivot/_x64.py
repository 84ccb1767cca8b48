"""Float64 without flipping JAX's global switch.

The pivot physics needs float64 (the tests ask for 1e-8 rad against closed forms). Rather than
setting ``jax_enable_x64`` for the whole process, which would change the dtypes of a user's
float32 program, every public entry point runs its JAX work inside ``jax.enable_x64(True)``,
a thread-local context. Jitted functions compiled there are cached separately from a user's
float32 ones. Users who call the pure core (``jaxpivot.pivot.dynamics.swing_core``) inside their own
``jit`` should enable x64 themselves; the core then sees float64 inputs.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

import jax

F = TypeVar("F", bound=Callable)


def x64(fn: F) -> F:
    """Decorator: run ``fn`` with JAX 64-bit types enabled (thread-local)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with jax.enable_x64(True):
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def x64_enabled() -> bool:
    """True where JAX currently creates float64 arrays by default."""
    return bool(jax.config.read("jax_enable_x64"))
