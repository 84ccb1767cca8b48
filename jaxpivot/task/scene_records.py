"""What a loaded scene holds: the frozen :class:`Scene` record and its parts.

A scene (the paper's S, sec. V-A) holds the robot and arm, the obstacles, the grasped object
(physics and collision shape), the start and the goal of the gripper, the initial and desired
object angles, and the settings of the path planner and of the integrated planner. SI units and
radians only; poses are (4, 4) in the robot base frame. :func:`jaxpivot.task.scene.load_scene`
reads them from a TOML file.

Everything here is plain numpy; the collision library is imported only by
:meth:`Scene.collision_obstacles` and :meth:`Scene.grasped_shape`.
"""

from __future__ import annotations

import dataclasses
import enum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from jaxpivot.pivot._param_values import PAPER_FINGER_DISTANCES, PAPER_OMEGA_MAX, PAPER_TOLERANCE
from jaxpivot.task.choices import FingerDistances

if TYPE_CHECKING:  # a JAX pytree: imported where a scene is built, not to read its records
    from jaxpivot.pivot.params import ObjectParams

__all__ = [
    "IntegrationSettings",
    "ObjectSpec",
    "ObstacleKind",
    "ObstacleSpec",
    "PathKind",
    "PlannerSettings",
    "Scene",
    "Target",
    "WaypointKind",
]


class ObstacleKind(enum.StrEnum):
    """The shape of an obstacle: ``BOX`` (edge lengths) or ``CYLINDER`` (radius, length)."""

    BOX = "box"
    CYLINDER = "cylinder"


class PathKind(enum.StrEnum):
    """How the path planner joins two poses: ``RRT`` (OMPL RRTConnect in joint space) or
    ``CARTESIAN_LINE`` (the gripper's straight line at constant orientation)."""

    RRT = "rrt"
    CARTESIAN_LINE = "cartesian_line"


class WaypointKind(enum.StrEnum):
    """Where Algorithm 1 puts a waypoint P_w, at distance h from P_f: ``EQ11`` along the
    in-plane optimum of eq. 11, ``UP`` straight up in the world (an approach from above)."""

    EQ11 = "eq11"
    UP = "up"



@dataclasses.dataclass(frozen=True, eq=False)
class ObstacleSpec:
    """One obstacle, in the robot base frame.

    Attributes:
        name: unique name.
        kind: :class:`ObstacleKind` (``"box"`` or ``"cylinder"``).
        pose: (4, 4) pose of the shape's centre in the base frame, m.
        size: box edge lengths (3,), m; ``None`` for a cylinder.
        radius: cylinder radius, m; ``None`` for a box.
        length: cylinder length along its local z axis, m; ``None`` for a box.
    """

    name: str
    kind: ObstacleKind
    pose: np.ndarray
    size: np.ndarray | None = None
    radius: float | None = None
    length: float | None = None

    def to_collision(self):
        """The matching ``jaxpivot.arm.collision.Box`` or ``Cylinder``."""
        from jaxpivot.arm import collision

        if self.kind == ObstacleKind.BOX:
            return collision.Box(self.name, tuple(float(v) for v in self.size), self.pose.copy())
        return collision.Cylinder(self.name, float(self.radius), float(self.length),
                                  self.pose.copy())


@dataclasses.dataclass(frozen=True, eq=False)
class ObjectSpec:
    """The grasped object: physics and collision shape.

    Attributes:
        params: friction and inertia parameters (SI), :class:`jaxpivot.pivot.params.ObjectParams`.
        length: object length along its long axis (pivot towards the centre of mass), m.
        width: extent in the rotation plane across the long axis, m.
        thickness: extent along the rotation axis (between the fingers), m.
        back: length on the far side of the pivot point (the grasp point is ``back`` from the
            object's rear end), m.
    """

    params: ObjectParams
    length: float
    width: float
    thickness: float
    back: float = 0.0


@dataclasses.dataclass(frozen=True, eq=False)
class Target:
    """A start or goal: a joint vector or a gripper pose (exactly one is set).

    Attributes:
        q: joint vector in rad, shape (n,), or ``None``.
        pose: gripper pose (4, 4) in the robot base frame (m), or ``None``.
    """

    q: np.ndarray | None = None
    pose: np.ndarray | None = None

    @property
    def value(self) -> np.ndarray:
        """The joint vector (n,) or the pose (4, 4), whichever is set."""
        return self.q if self.q is not None else self.pose


@dataclasses.dataclass(frozen=True)
class PlannerSettings:
    """Path-planner settings: ``time_limit`` (s, per planned segment), ``seed`` (int >= 1),
    ``margin`` (collision safety distance, m), ``path`` (:class:`PathKind`),
    ``final_approach`` (m, (3,), base frame, or None: the path to the goal ends with this
    straight Cartesian move at constant orientation, e.g. a place motion)."""

    path: PathKind = PathKind.RRT
    time_limit: float = 1.0
    seed: int = 1
    margin: float = 0.01
    final_approach: tuple[float, float, float] | None = None


@dataclasses.dataclass(frozen=True)
class IntegrationSettings:
    """Integrated-planner settings (paper sec. V-B and VI-A).

    Attributes:
        h: waypoint distance from the goal, m (paper: 0.3).
        cos_phi_range: accepted range of |cos phi| for the velocity transmission (paper: 0.5-1).
        action_method: how the pivoting action is chosen (``"robust"``, ``"refine"``,
            ``"grid"``, ``"qlearning"``).
        d_set: candidate finger distances, m.
        omega_max: largest initial angular velocity, rad/s.
        delta: success tolerance on the final angle, rad.
        finger_distances: which finger distances the release may use
            (:class:`jaxpivot.task.choices.FingerDistances`: ``"continuous"`` within the
            gripper's range up to the holding limit, or ``"paper"``, ``d_set``); None (not
            given): continuous where the robot file gives the gripper's ``d_range``, else
            ``d_set``.
        roll_tolerance: how far the task lets the gripper roll about its approach axis at
            the pivot, rad (0 = never; the planner then also tries the rolled pivot poses and
            keeps the likeliest success, :mod:`jaxpivot.task.roll`).
        pivot_orientation_tolerance: how far, rad in [0, pi] (the angle of the rotation), the
            gripper's orientation at a split's pivot pose P_i may differ from the planned
            path's there (0 = the path's, the paper's; the planner then also tries P_i turned
            so that gravity helps, :mod:`jaxpivot.task.pivot_pose`).
        waypoints: kinds of waypoint direction Algorithm 1 tries, in order
            (:class:`WaypointKind`): ``"eq11"`` (the in-plane optimum of eq. 11) and ``"up"``
            (straight up from P_f, an approach from above, kept only where its direction is
            acceptable).
    """

    h: float = 0.3
    cos_phi_range: tuple[float, float] = (0.5, 1.0)
    action_method: str = "robust"
    d_set: tuple[float, ...] = PAPER_FINGER_DISTANCES
    omega_max: float = PAPER_OMEGA_MAX
    delta: float = PAPER_TOLERANCE
    waypoints: tuple[WaypointKind, ...] = (WaypointKind.EQ11, WaypointKind.UP)
    finger_distances: FingerDistances | None = None
    roll_tolerance: float = 0.0
    pivot_orientation_tolerance: float = 0.0


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """A loaded scene, SI units and radians; see the module docstring and
    ``robots/baxter/scenes/README.md``.

    Attributes:
        name: scene name (the file stem unless the file sets ``name``).
        path: the file it was loaded from.
        description: free text.
        robot: robot name (e.g. ``"baxter"``); arm: which arm (e.g. ``"right"``).
        obstacles: tuple of :class:`ObstacleSpec`, base frame.
        object: the grasped object, :class:`ObjectSpec`.
        start, goal: :class:`Target` (joint vector or gripper pose P_0 / P_f).
        theta0, theta_d: initial and desired object angles in the gripper, rad.
        planner: :class:`PlannerSettings`; integration: :class:`IntegrationSettings`.
    """

    name: str
    path: Path
    description: str
    robot: str
    arm: str
    obstacles: tuple[ObstacleSpec, ...]
    object: ObjectSpec
    start: Target
    goal: Target
    theta0: float
    theta_d: float
    planner: PlannerSettings
    integration: IntegrationSettings

    def collision_obstacles(self) -> tuple:
        """The obstacles as ``jaxpivot.arm.collision`` shapes, for ``robot.collision_checker``."""
        return tuple(o.to_collision() for o in self.obstacles)

    def grasped_shape(self):
        """The object's collision shape as ``jaxpivot.arm.collision.ObjectShape``."""
        from jaxpivot.arm.collision import ObjectShape

        o = self.object
        return ObjectShape(o.length, o.width, o.thickness, back=o.back)

    def collision_checker(self, robot, *, with_object: bool = True, margin: float | None = None):
        """``robot.collision_checker`` for this scene (obstacles, grasped object, margin)."""
        return robot.collision_checker(
            obstacles=self.collision_obstacles(),
            grasped=self.grasped_shape() if with_object else None,
            margin=self.planner.margin if margin is None else margin,
        )


