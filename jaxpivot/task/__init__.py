"""Where the arm and the pivot meet: scene files, Algorithms 1 and 2 of the paper, the plan
records and their output files.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "plan_task": "jaxpivot.task.algorithm1",
    "check_output": "jaxpivot.task.output",
    "write_plan": "jaxpivot.task.output",
    "PivotEvent": "jaxpivot.task.records",
    "Plan": "jaxpivot.task.records",
    "Segment": "jaxpivot.task.records",
    "WaypointAttempt": "jaxpivot.task.records",
    "IntegrationSettings": "jaxpivot.task.scene",
    "ObjectSpec": "jaxpivot.task.scene",
    "ObstacleSpec": "jaxpivot.task.scene",
    "PlannerSettings": "jaxpivot.task.scene",
    "Scene": "jaxpivot.task.scene",
    "Target": "jaxpivot.task.scene",
    "load_scene": "jaxpivot.task.scene",
    "pose_from_xyz_rpy": "jaxpivot.task.scene",
    "rpy_to_matrix": "jaxpivot.task.scene",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.output import check_output, write_plan
    from jaxpivot.task.records import PivotEvent, Plan, Segment, WaypointAttempt
    from jaxpivot.task.scene import (
        IntegrationSettings,
        ObjectSpec,
        ObstacleSpec,
        PlannerSettings,
        Scene,
        Target,
        load_scene,
        pose_from_xyz_rpy,
        rpy_to_matrix,
    )
