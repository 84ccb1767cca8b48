"""The friction fit's largest budgets (no JAX here: the ``fit`` command checks its
``--max-iter`` against it before JAX is imported)."""

from __future__ import annotations

__all__ = ["MAX_ITER", "MAX_RESAMPLES"]

MAX_ITER = 10_000  # Levenberg-Marquardt iterations; converged fits take 5-50
MAX_RESAMPLES = 100_000  # a bootstrap's refits (1000 take about 2 s; its spread is settled)
