"""Collision checking of one arm, a static scene and the grasped object (Pinocchio + coal).

Obstacles are :class:`Box` and :class:`Cylinder` (poses in the base frame, m). The grasped
object is an :class:`ObjectShape`, a box fixed to the gripper frame's parent joint, placed in the
rotation-plane frame at the object angle θ. :class:`CollisionChecker` checks, with a broad-phase
manager:

* robot self-collision: ``addAllCollisionPairs`` then the SRDF's ``disable_collisions`` removed
  (pairs on the same rigid body are never added), with **no margin**;
* the arm's moving links vs. every obstacle;
* the object vs. every obstacle and every robot link except the file's ``touch_links`` (the
  fingers and the gripper body it is held by).

Safety margin: ``security_margin`` on every pair that involves an obstacle or the object — such a
pair counts as colliding when its distance is below ``margin`` (shapes are not inflated).
Changing θ only moves the object's placement; nothing is rebuilt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from jaxpivot.errors import InvalidInputError

__all__ = ["Box", "CollisionChecker", "Cylinder", "ObjectShape"]

OBJECT_NAME = "grasped_object"


def _pose(pose, name: str) -> np.ndarray:
    T = np.asarray(pose, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidInputError(f"{name}: pose must be a finite (4, 4) transform")
    if np.abs(T[:3, :3].T @ T[:3, :3] - np.eye(3)).max() > 1e-6 or np.linalg.det(T[:3, :3]) < 0:
        raise InvalidInputError(f"{name}: pose[:3, :3] must be a rotation matrix")
    return T


def _positive(value, what: str) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise InvalidInputError(f"{what} must be a positive length in m, got {value!r}")
    return v


@dataclass(frozen=True)
class Box:
    """A box obstacle: full edge lengths ``size`` (m) along its local axes, centred at ``pose``."""

    name: str
    size: tuple[float, float, float]
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        if len(tuple(self.size)) != 3:
            raise InvalidInputError(f"Box {self.name!r}: size must be (sx, sy, sz) in m, "
                                    f"got {self.size}")
        for s in self.size:
            _positive(s, f"Box {self.name!r} size")
        _pose(self.pose, f"Box {self.name!r}")

    def shape(self) -> coal.CollisionGeometry:
        return coal.Box(*map(float, self.size))


@dataclass(frozen=True)
class Cylinder:
    """A cylinder obstacle (m): axis = local z, centred at ``pose``."""

    name: str
    radius: float
    length: float
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        _positive(self.radius, f"Cylinder {self.name!r} radius")
        _positive(self.length, f"Cylinder {self.name!r} length")
        _pose(self.pose, f"Cylinder {self.name!r}")

    def shape(self) -> coal.CollisionGeometry:
        return coal.Cylinder(float(self.radius), float(self.length))


@dataclass(frozen=True)
class ObjectShape:
    """The grasped object as a box (m), in the plane frame at object angle θ.

    Along the object's own axis (plane x rotated by θ) it spans ``[-back, length - back]`` from
    the pivot point; ``width`` in-plane across that axis; ``thickness`` along plane z (the
    finger-closing axis).
    """

    length: float
    width: float
    thickness: float
    back: float = 0.0

    def __post_init__(self):
        _positive(self.length, "ObjectShape length")
        _positive(self.width, "ObjectShape width")
        _positive(self.thickness, "ObjectShape thickness")
        if not (math.isfinite(float(self.back)) and 0.0 <= self.back < self.length):
            raise InvalidInputError(f"ObjectShape back must lie in [0, length={self.length}) m, "
                                    f"got {self.back!r}")

    def placement_in_plane(self, theta: float) -> np.ndarray:
        """(4, 4) pose of the box centre in the plane frame at angle θ (rad)."""
        c, s = math.cos(theta), math.sin(theta)
        T = np.eye(4)
        T[:2, :2] = [[c, -s], [s, c]]
        T[:2, 3] = (0.5 * self.length - self.back) * np.array([c, s])
        return T


class CollisionChecker:
    """Collision queries for a :class:`jaxpivot.arm.robot.Robot` with obstacles and an object.

    Holds its own copies of the Pinocchio data, geometry model/data and the broad-phase
    manager; every object the manager points to is referenced here (freeing one while the
    manager lives crashes the process).
    """

    def __init__(self, robot, obstacles=(), grasped: ObjectShape | None = None,
                 margin: float = 0.01):
        margin = float(margin)
        if not math.isfinite(margin) or margin < 0:
            raise InvalidInputError(f"margin must be a finite length >= 0 m, got {margin}")
        self.robot, self.margin, self.grasped = robot, margin, grasped
        model = robot.pin_model
        gm = robot.pin_geometry.copy()
        self._link_of = [model.frames[g.parentFrame].name for g in gm.geometryObjects]
        gm.addAllCollisionPairs()
        if robot.srdf is not None:
            pin.removeCollisionPairs(model, gm, str(robot.srdf))
        n_robot = len(gm.geometryObjects)
        self._shapes = []                        # coal shapes: keep them alive
        obstacle_ids = self._add_obstacles(gm, tuple(obstacles))
        moving = [i for i in range(n_robot) if gm.geometryObjects[i].parentJoint != 0]
        margin_pairs = [_add_pair(gm, i, o) for o in obstacle_ids for i in moving]
        self._object_id = None
        self._object_pairs: list[int] = []
        if grasped is not None:
            self._add_object(gm, grasped, n_robot, obstacle_ids)
            margin_pairs += self._object_pairs
        self._geom_model = gm
        self._pair_names = [(self._link_of[cp.first], self._link_of[cp.second])
                            for cp in gm.collisionPairs]
        self._model = model
        self._data = model.createData()
        self._geom_data = pin.GeometryData(gm)
        for k in margin_pairs:
            self._geom_data.collisionRequests[k].security_margin = margin
            self._geom_data.distanceRequests[k].security_margin = 0.0
        self._object_active = True
        self._angle = 0.0
        self._set_object(None)
        self._manager = pin.BroadPhaseManager_NaiveCollisionManager(
            self._model, self._geom_model, self._geom_data)

    def _add_obstacles(self, gm, obstacles) -> list[int]:
        """Add the obstacles to the geometry model (fixed to the world); their geometry ids."""
        self.obstacles = obstacles
        names = set(self._link_of)
        ids = []
        for obs in obstacles:
            if not isinstance(obs, Box | Cylinder):
                raise InvalidInputError(f"obstacles must be Box or Cylinder, got {obs!r}")
            if obs.name in names or obs.name == OBJECT_NAME:
                raise InvalidInputError(f"obstacle name {obs.name!r} is already used")
            names.add(obs.name)
            shape = obs.shape()
            self._shapes.append(shape)
            ids.append(gm.addGeometryObject(
                pin.GeometryObject(obs.name, 0, pin.SE3(_pose(obs.pose, obs.name)), shape)))
            self._link_of.append(obs.name)
        return ids

    def _add_object(self, gm, grasped, n_robot: int, obstacle_ids) -> None:
        """Add the grasped object (on the gripper frame's parent joint) and its pairs with every
        obstacle and every robot link except the touch links (``self._object_pairs``)."""
        if not isinstance(grasped, ObjectShape):
            raise InvalidInputError(f"grasped must be an ObjectShape, got {grasped!r}")
        robot = self.robot
        fid = robot.gripper_frame_id
        frame = robot.pin_model.frames[fid]
        self._joint_to_plane = frame.placement.homogeneous @ robot.plane_in_gripper
        shape = coal.Box(grasped.length, grasped.width, grasped.thickness)
        self._shapes.append(shape)
        self._object_id = gm.addGeometryObject(pin.GeometryObject(
            OBJECT_NAME, frame.parentJoint, fid, self._object_placement(0.0), shape))
        self._link_of.append(OBJECT_NAME)
        touch = set(robot.touch_links)
        others = [i for i in range(n_robot) if self._link_of[i] not in touch]
        for i in others + obstacle_ids:
            self._object_pairs.append(_add_pair(gm, i, self._object_id))

    @property
    def n_pairs(self) -> int:
        """Number of collision pairs (self + scene + object)."""
        return len(self._geom_model.collisionPairs)

    def _object_placement(self, theta: float) -> pin.SE3:
        return pin.SE3(self._joint_to_plane @ self.grasped.placement_in_plane(theta))

    def _set_object(self, object_angle) -> None:
        if object_angle is not None:
            if self._object_id is None:
                raise InvalidInputError("object_angle given but the checker has no grasped "
                                        "object (pass grasped=ObjectShape(...))")
            theta = float(object_angle)
            if not math.isfinite(theta):
                raise InvalidInputError(f"object_angle must be finite (rad), got {object_angle}")
            if theta != self._angle:
                self._geom_model.geometryObjects[self._object_id].placement = \
                    self._object_placement(theta)
                self._angle = theta
        want = object_angle is not None
        if want != self._object_active:
            for k in self._object_pairs:
                if want:
                    self._geom_data.activateCollisionPair(k)
                else:
                    self._geom_data.deactivateCollisionPair(k)
            self._object_active = want

    def is_free(self, q, object_angle=None) -> bool:
        """True when configuration q (rad) is collision-free; ``object_angle`` θ (rad) or None."""
        q = self.robot.check_q(q)
        self._set_object(object_angle)
        return not pin.computeCollisions(self._model, self._data, self._manager, q, True)

    def colliding_pairs(self, q, object_angle=None) -> list[tuple[str, str]]:
        """Names (robot link, obstacle or ``"grasped_object"``) of every colliding pair."""
        q = self.robot.check_q(q)
        self._set_object(object_angle)
        pin.computeCollisions(self._model, self._data, self._geom_model, self._geom_data, q,
                              False)
        out: list[tuple[str, str]] = []
        active = self._geom_data.activeCollisionPairs
        for k, res in enumerate(self._geom_data.collisionResults):
            if active[k] and res.isCollision() and self._pair_names[k] not in out:
                out.append(self._pair_names[k])
        return out

    def is_self_pair(self, pair: tuple[str, str]) -> bool:
        """True when a pair of :meth:`colliding_pairs` is a self-collision: two robot links
        (no margin), or the grasped object and a robot link (the object moves with the arm,
        as an attached body does in MoveIt; within the margin). False when an obstacle is in
        the pair."""
        obstacles = {o.name for o in self.obstacles}
        return not (pair[0] in obstacles or pair[1] in obstacles)

    def min_distance(self, q, object_angle=None) -> float:
        """Smallest distance (m, negative when penetrating) over the active pairs (slow path)."""
        q = self.robot.check_q(q)
        self._set_object(object_angle)
        pin.computeDistances(self._model, self._data, self._geom_model, self._geom_data, q)
        d = [self._geom_data.distanceResults[k].min_distance
             for k in range(self.n_pairs) if self._geom_data.activeCollisionPairs[k]]
        return float(min(d)) if d else math.inf


def _add_pair(gm, i: int, j: int) -> int:
    gm.addCollisionPair(pin.CollisionPair(i, j))
    return len(gm.collisionPairs) - 1
