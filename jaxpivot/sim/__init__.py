"""Executing a plan under the paper's error sources: success rates, corrective re-pivots and
their figures, the on-line estimation loop; replaying a plan in MuJoCo (the optional extra
``jaxpivot[mujoco]``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "CorrectionActions": "jaxpivot.sim.correction",
    "CorrectionPlan": "jaxpivot.sim.correction",
    "ReturnLine": "jaxpivot.sim.correction",
    "plan_corrections": "jaxpivot.sim.correction",
    "BrakingCorrections": "jaxpivot.sim.braking_correction",
    "MonteCarloReplay": "jaxpivot.sim.mujoco_replay",
    "PivotReplay": "jaxpivot.sim.mujoco_replay",
    "ReplayReport": "jaxpivot.sim.mujoco_replay",
    "replay": "jaxpivot.sim.mujoco_replay",
    "SimulationResult": "jaxpivot.sim.execution",
    "simulate": "jaxpivot.sim.execution",
    "OnlineExecution": "jaxpivot.sim.executor",
    "Station": "jaxpivot.sim.executor",
    "execute_online": "jaxpivot.sim.executor",
    "mismatched": "jaxpivot.sim.executor",
    "replan": "jaxpivot.sim.executor",
    "stations_along": "jaxpivot.sim.executor",
    "POLICIES": "jaxpivot.sim.report",
    "plot_errors": "jaxpivot.sim.report",
    "success_table": "jaxpivot.sim.report",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.sim.braking_correction import BrakingCorrections
    from jaxpivot.sim.correction import (
        CorrectionActions,
        CorrectionPlan,
        ReturnLine,
        plan_corrections,
    )
    from jaxpivot.sim.execution import SimulationResult, simulate
    from jaxpivot.sim.executor import (
        OnlineExecution,
        Station,
        execute_online,
        mismatched,
        replan,
        stations_along,
    )
    from jaxpivot.sim.mujoco_replay import MonteCarloReplay, PivotReplay, ReplayReport, replay
    from jaxpivot.sim.report import POLICIES, plot_errors, success_table
