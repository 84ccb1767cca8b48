"""The largest budgets the release solver takes (:func:`jaxpivot.action.release.solve_release`).

No JAX here: the planner's option records (:mod:`jaxpivot.task.options`) check against these
before JAX is imported. Beyond them a search costs minutes and gains nothing: a window's grid
finer than its 1 ms forcing table, more candidates or finger distances than the Monte Carlo
can tell apart. The draws' bound is :data:`jaxpivot._checks.MAX_DRAWS`.
"""

from __future__ import annotations

__all__ = ["MAX_CANDIDATES", "MAX_D", "MAX_TIMES"]

MAX_TIMES = 4096  # release times of the grid over the window
MAX_CANDIDATES = 256  # candidates given a Monte Carlo estimate
MAX_D = 1000  # finger distances of the continuous search's first grid
