"""Executing a plan under the paper's error sources: success rates, corrective re-pivots and
their figures.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "CorrectionPlan": "jaxpivot.sim.correction",
    "ReturnLine": "jaxpivot.sim.correction",
    "plan_corrections": "jaxpivot.sim.correction",
    "SimulationResult": "jaxpivot.sim.execution",
    "plot_errors": "jaxpivot.sim.execution",
    "simulate": "jaxpivot.sim.execution",
    "success_table": "jaxpivot.sim.execution",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.sim.correction import CorrectionPlan, ReturnLine, plan_corrections
    from jaxpivot.sim.execution import SimulationResult, plot_errors, simulate, success_table
