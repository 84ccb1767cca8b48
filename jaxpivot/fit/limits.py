"""The friction fit's largest iteration budget (no JAX here: the ``fit`` command checks its
``--max-iter`` against it before JAX is imported)."""

from __future__ import annotations

__all__ = ["MAX_ITER"]

MAX_ITER = 10_000  # Levenberg-Marquardt iterations; converged fits take 5-50
