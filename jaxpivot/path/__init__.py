"""Collision-free joint paths: OMPL RRTConnect with soft waypoints, straight Cartesian lines,
dense re-checks, and the results with their status codes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "plan_cartesian_line": "jaxpivot.path.cartesian",
    "rotation_log": "jaxpivot.path.cartesian",
    "TimedChecker": "jaxpivot.path.check",
    "densify": "jaxpivot.path.check",
    "resolve_target": "jaxpivot.path.check",
    "verify_path": "jaxpivot.path.check",
    "PathResult": "jaxpivot.path.records",
    "PathStatus": "jaxpivot.path.records",
    "WaypointResult": "jaxpivot.path.records",
    "WaypointStatus": "jaxpivot.path.records",
    "check_waypoint": "jaxpivot.path.rrt",
    "plan_path": "jaxpivot.path.rrt",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.path.cartesian import plan_cartesian_line, rotation_log
    from jaxpivot.path.check import TimedChecker, densify, resolve_target, verify_path
    from jaxpivot.path.records import PathResult, PathStatus, WaypointResult, WaypointStatus
    from jaxpivot.path.rrt import check_waypoint, plan_path
