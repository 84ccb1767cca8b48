"""What the path planners return: :class:`PathResult`, :class:`WaypointResult` and their status
codes (:class:`PathStatus`, :class:`WaypointStatus`).

The status codes are ``str`` enums: each member equals its value (``PathStatus.OK == "ok"``),
so comparisons with the plain strings and the values written to files stay as they were.
Joint paths in rad, positions in m in the robot base frame, times in s.
"""

from __future__ import annotations

import enum
from typing import NamedTuple

import numpy as np

__all__ = ["PathResult", "PathStatus", "WaypointResult", "WaypointStatus"]


class PathStatus(enum.StrEnum):
    """Outcome of a planned path (``PathResult.status``). Failures to reach the goal raise."""

    OK = "ok"
    """The path reaches the goal through every waypoint."""
    WAYPOINT_SKIPPED = "waypoint_skipped"
    """A waypoint was dropped (``on_waypoint_failure="skip"``); the path is still valid."""
    WAYPOINT_FAILED = "waypoint_failed"
    """A waypoint failed with ``on_waypoint_failure="return"``: planning stopped, no path."""


class WaypointStatus(enum.StrEnum):
    """What became of one soft waypoint (``WaypointResult.status``)."""

    USED = "used"
    """The path passes through it (or, from ``check_waypoint``: it can be used)."""
    UNREACHABLE = "unreachable"
    """Its pose has no IK solution."""
    IN_COLLISION = "in_collision"
    """Every IK solution (or the joint vector) collides or leaves the joint limits."""
    NO_PATH = "no_path"
    """A segment to it could not be planned."""
    NOT_TRIED = "not_tried"
    """Planning stopped before it (``on_waypoint_failure="return"``)."""


class WaypointResult(NamedTuple):
    """What became of one soft waypoint (``status``: a :class:`WaypointStatus`)."""

    index: int  # position in the ``waypoints`` argument
    status: WaypointStatus
    q: np.ndarray | None  # joint vector at the waypoint, rad, shape (n,); None if not found
    message: str = ""


class PathResult(NamedTuple):
    """A planned joint path and its bookkeeping.

    ``status``: a :class:`PathStatus` (``q`` is empty for ``WAYPOINT_FAILED``).
    """

    q: np.ndarray  # (N, n) joint path, rad; consecutive rows differ by <= resolution per joint
    positions: np.ndarray  # (N, 3) gripper positions along the path, m, base frame
    status: PathStatus
    waypoints: tuple[WaypointResult, ...]
    via_indices: tuple[int, ...]  # row of ``q`` at each used waypoint
    planning_time: float  # s, wall clock of the whole call (IK, planning, simplify, re-check)
    collision_time: float  # s of it spent in collision checking
    n_checks: int  # number of collision checks
    ik_time: float = 0.0  # s of it spent in inverse kinematics (pose targets)
    replans: int = 0  # segments re-planned after failing the dense re-check

    @property
    def ok(self) -> bool:
        """True when ``q`` is a valid path from start to goal."""
        return self.status in (PathStatus.OK, PathStatus.WAYPOINT_SKIPPED)

    @property
    def collision_share(self) -> float:
        """Fraction of ``planning_time`` spent in collision checking."""
        return self.collision_time / self.planning_time if self.planning_time > 0 else 0.0
