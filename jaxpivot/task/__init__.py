"""Where the arm and the pivot meet: scene files, Algorithms 1 and 2 of the paper, the plan
records and their output files.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "StopModel": "jaxpivot.task._context",
    "Strategy": "jaxpivot.task.algorithm1",
    "FingerDistances": "jaxpivot.task.choices",
    "SplitRule": "jaxpivot.task.choices",
    "StrategyOrder": "jaxpivot.task.choices",
    "WaypointRetry": "jaxpivot.task.choices",
    "plan_task": "jaxpivot.task.algorithm1",
    "ActionOptions": "jaxpivot.task.options",
    "PlanOptions": "jaxpivot.task.options",
    "StrategyOptions": "jaxpivot.task.options",
    "TimingOptions": "jaxpivot.task.options",
    "check_output": "jaxpivot.task.output",
    "write_plan": "jaxpivot.task.output",
    "write_rosbag": "jaxpivot.task.rosbag",
    "GripperEvent": "jaxpivot.task.records",
    "PivotEvent": "jaxpivot.task.records",
    "ReleaseStop": "jaxpivot.task.records",
    "Plan": "jaxpivot.task.records",
    "Segment": "jaxpivot.task.records",
    "StrategyAttempt": "jaxpivot.task.records",
    "WaypointAttempt": "jaxpivot.task.records",
    "IntegrationSettings": "jaxpivot.task.scene_records",
    "ObjectSpec": "jaxpivot.task.scene_records",
    "ObstacleKind": "jaxpivot.task.scene_records",
    "ObstacleSpec": "jaxpivot.task.scene_records",
    "PathKind": "jaxpivot.task.scene_records",
    "PlannerSettings": "jaxpivot.task.scene_records",
    "Scene": "jaxpivot.task.scene_records",
    "Target": "jaxpivot.task.scene_records",
    "WaypointKind": "jaxpivot.task.scene_records",
    "load_scene": "jaxpivot.task.scene",
    "pose_from_xyz_rpy": "jaxpivot.task.poses",
    "rpy_to_matrix": "jaxpivot.task.poses",
    "rolled_pose": "jaxpivot.task.roll",
    "Repivot": "jaxpivot.task.repivot",
    "extend_plan": "jaxpivot.task.repivot",
    "plan_repivot": "jaxpivot.task.repivot",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.task._context import StopModel
    from jaxpivot.task.algorithm1 import Strategy, plan_task
    from jaxpivot.task.choices import FingerDistances, SplitRule, StrategyOrder, WaypointRetry
    from jaxpivot.task.options import ActionOptions, PlanOptions, StrategyOptions, TimingOptions
    from jaxpivot.task.output import check_output, write_plan
    from jaxpivot.task.poses import pose_from_xyz_rpy, rpy_to_matrix
    from jaxpivot.task.records import (
        GripperEvent,
        PivotEvent,
        Plan,
        ReleaseStop,
        Segment,
        StrategyAttempt,
        WaypointAttempt,
    )
    from jaxpivot.task.repivot import Repivot, extend_plan, plan_repivot
    from jaxpivot.task.roll import rolled_pose
    from jaxpivot.task.rosbag import write_rosbag
    from jaxpivot.task.scene import load_scene
    from jaxpivot.task.scene_records import (
        IntegrationSettings,
        ObjectSpec,
        ObstacleKind,
        ObstacleSpec,
        PathKind,
        PlannerSettings,
        Scene,
        Target,
        WaypointKind,
    )
