"""Scenes as data: load a ``robots/<robot>/scenes/*.toml`` file into a frozen :class:`Scene`.

A scene (the paper's S, sec. V-A) holds the robot and arm, the obstacles, the grasped object
(physics and collision shape), the start and the goal of the gripper, the initial and desired
object angles, and the settings of the path planner and of the integrated planner. The file
format is documented in ``robots/baxter/scenes/README.md``; files give angles in degrees in keys
ending in ``_deg``; the loaded :class:`Scene` holds SI units and radians only.

Example::

    from jaxpivot.task.scene import load_scene
    scene = load_scene("exp2")            # robots/baxter/scenes/exp2.toml
    scene.theta0                          # 0.4189 rad (24 deg in the file)
    scene.goal.pose                       # 4x4 gripper pose in the robot base frame, m

Everything here is plain numpy; the robot model and collision library are imported only by
:meth:`Scene.collision_obstacles` and :meth:`Scene.grasped_shape`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.errors import SceneFileError
from jaxpivot.pivot.params import (
    PAPER_FINGER_DISTANCES,
    PAPER_OMEGA_MAX,
    PAPER_TOLERANCE,
    PARAM_FIELDS,
    ObjectParams,
)
from jaxpivot.resources import scene_file

__all__ = [
    "Scene",
    "ObstacleSpec",
    "ObjectSpec",
    "Target",
    "PlannerSettings",
    "IntegrationSettings",
    "load_scene",
    "rpy_to_matrix",
    "pose_from_xyz_rpy",
]

# --------------------------------------------------------------------------------------------
# geometry helpers


def rpy_to_matrix(rpy) -> np.ndarray:
    """Rotation matrix (3, 3) from roll, pitch, yaw in rad (fixed axes x, y, z: R = Rz Ry Rx)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def pose_from_xyz_rpy(position, rpy) -> np.ndarray:
    """Homogeneous pose (4, 4) from a position in m (3,) and roll-pitch-yaw in rad (3,)."""
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(rpy)
    T[:3, 3] = np.asarray(position, dtype=float)
    return T


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


# --------------------------------------------------------------------------------------------
# the loaded scene


@dataclasses.dataclass(frozen=True, eq=False)
class ObstacleSpec:
    """One obstacle, in the robot base frame.

    Attributes:
        name: unique name.
        kind: ``"box"`` or ``"cylinder"``.
        pose: (4, 4) pose of the shape's centre in the base frame, m.
        size: box edge lengths (3,), m; ``None`` for a cylinder.
        radius: cylinder radius, m; ``None`` for a box.
        length: cylinder length along its local z axis, m; ``None`` for a box.
    """

    name: str
    kind: str
    pose: np.ndarray
    size: np.ndarray | None = None
    radius: float | None = None
    length: float | None = None

    def to_collision(self):
        """The matching ``jaxpivot.arm.collision.Box`` or ``Cylinder``."""
        from jaxpivot.arm import collision

        if self.kind == "box":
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
    ``margin`` (collision safety distance, m), ``path`` (``"rrt"`` or ``"cartesian_line"``),
    ``final_approach`` (m, (3,), base frame, or None: the path to the goal ends with this
    straight Cartesian move at constant orientation, e.g. a place motion)."""

    path: str = "rrt"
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
        waypoints: kinds of waypoint direction Algorithm 1 tries, in order: ``"eq11"`` (the
            in-plane optimum of eq. 11) and ``"up"`` (straight up from P_f, an approach from
            above, kept only where its direction is acceptable).
    """

    h: float = 0.3
    cos_phi_range: tuple[float, float] = (0.5, 1.0)
    action_method: str = "robust"
    d_set: tuple[float, ...] = PAPER_FINGER_DISTANCES
    omega_max: float = PAPER_OMEGA_MAX
    delta: float = PAPER_TOLERANCE
    waypoints: tuple[str, ...] = ("eq11", "up")


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """A loaded scene, SI units and radians; see the module docstring and the scenes README.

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


# --------------------------------------------------------------------------------------------
# file schema: allowed keys per table; values are "required" / "optional"

_TOP = {
    "name": "optional",
    "description": "optional",
    "theta0_deg": "required",
    "theta_d_deg": "required",
    "robot": "required",
    "obstacles": "optional",
    "object": "optional",
    "start": "required",
    "goal": "required",
    "planner": "optional",
    "integration": "optional",
}
_ROBOT = {"name": "required", "arm": "required"}
_OBSTACLE = {
    "name": "required",
    "type": "required",
    "size": "optional",
    "radius": "optional",
    "length": "optional",
    "position": "required",
    "rpy_deg": "optional",
}
_PARAM_KEYS = PARAM_FIELDS
_OBJECT = {"preset": "optional", "shape": "required", **{k: "optional" for k in _PARAM_KEYS}}
_SHAPE = {"length": "required", "width": "required", "thickness": "required", "back": "optional"}
_TARGET = {"q_deg": "optional", "position": "optional", "rpy_deg": "optional"}
_PLANNER = {"path": "optional", "time_limit": "optional", "seed": "optional", "margin": "optional",
            "final_approach": "optional"}
_INTEGRATION = {
    "h": "optional",
    "cos_phi_range": "optional",
    "action_method": "optional",
    "d_set": "optional",
    "omega_max": "optional",
    "delta_deg": "optional",
    "waypoints": "optional",
}
_PATH_KINDS = ("rrt", "cartesian_line")
_PRESETS = {"paper": ObjectParams.paper}


class _Ctx:
    """Carries the file name for error messages."""

    def __init__(self, path: Path):
        self.path = path

    def error(self, where: str, msg: str) -> SceneFileError:
        return SceneFileError(f"{self.path}: [{where}] {msg}")


def _check_keys(ctx: _Ctx, where: str, table: Any, schema: dict[str, str]) -> dict:
    if not isinstance(table, dict):
        raise ctx.error(where, f"must be a table, got {type(table).__name__} {table!r}")
    for key in table:
        if key in schema:
            continue
        hint = ""
        if key + "_deg" in schema:
            hint = f" angles are given in degrees in the file: write '{key}_deg'"
        elif key.endswith("_rad") and key[:-4] + "_deg" in schema:
            hint = f" angles are given in degrees in the file: write '{key[:-4]}_deg'"
        else:
            close = difflib.get_close_matches(key, list(schema), n=1, cutoff=0.6)
            if close:
                hint = f" did you mean '{close[0]}'?"
        allowed = ", ".join(sorted(schema))
        raise ctx.error(where, f"unknown key '{key}'.{hint} (allowed: {allowed})")
    for key, need in schema.items():
        if need == "required" and key not in table:
            raise ctx.error(where, f"missing required key '{key}'")
    return table


def _num(ctx: _Ctx, where: str, key: str, value: Any, *, positive=False, nonneg=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ctx.error(where, f"'{key}' must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ctx.error(where, f"'{key}' must be finite, got {value!r}")
    if positive and v <= 0:
        raise ctx.error(where, f"'{key}' must be > 0, got {value!r}")
    if nonneg and v < 0:
        raise ctx.error(where, f"'{key}' must be >= 0, got {value!r}")
    return v


def _vec(ctx: _Ctx, where: str, key: str, value: Any, n: int | None = None) -> np.ndarray:
    if not isinstance(value, list):
        raise ctx.error(where, f"'{key}' must be a list of numbers, got {value!r}")
    if n is not None and len(value) != n:
        raise ctx.error(where, f"'{key}' must have {n} entries, got {len(value)}: {value!r}")
    return np.array([_num(ctx, where, key, v) for v in value], dtype=float)


_RADIAN_LIKE = [k * math.pi / 12 for k in range(1, 25)]


def _looks_like_radians(values: np.ndarray) -> bool:
    """Heuristic: a degree value is suspicious if it is a typical radian number.

    Flags a scalar (or vector component) within 2e-3 of a multiple of pi/12 (0.2618, ...,
    3.1416, ..., 6.2832) that is not itself a round number, and a joint vector of 4 or more
    entries whose entries all lie within +-2 pi with at least one non-integer.
    """
    a = np.abs(np.asarray(values, dtype=float)).ravel()
    for v in a:
        if abs(v - round(v, 1)) > 1e-9 and any(abs(v - r) < 2e-3 for r in _RADIAN_LIKE):
            return True
    if a.size >= 4 and np.all(a <= 2 * math.pi + 1e-9) and np.any(np.abs(a - np.round(a)) > 1e-9):
        return True
    return False


def _check_deg(ctx: _Ctx, where: str, key: str, value: Any, arr: np.ndarray, limit: float):
    if np.any(np.abs(arr) > limit):
        raise ctx.error(where, f"'{key}' = {value!r} is outside +-{limit:g} deg")
    if _looks_like_radians(arr):
        raise ctx.error(
            where,
            f"'{key}' = {value!r} looks like radians; '_deg' keys take degrees "
            f"(write {np.degrees(arr).round(2).tolist()} if radians were meant)",
        )


def _deg(ctx: _Ctx, where: str, key: str, value: Any, limit: float = 360.0) -> float:
    """Read a scalar in degrees and return radians."""
    v = _num(ctx, where, key, value)
    _check_deg(ctx, where, key, value, np.array([v]), limit)
    return math.radians(v)


def _deg_vec(ctx: _Ctx, where: str, key: str, value: Any, n: int | None = None,
             limit: float = 360.0) -> np.ndarray:
    """Read a list of n degree values and return radians, shape (n,)."""
    arr = _vec(ctx, where, key, value, n)
    _check_deg(ctx, where, key, value, arr, limit)
    return np.radians(arr)


def _target(ctx: _Ctx, where: str, table: Any) -> Target:
    t = _check_keys(ctx, where, table, _TARGET)
    has_q = "q_deg" in t
    has_pose = "position" in t or "rpy_deg" in t
    if has_q == has_pose:
        raise ctx.error(
            where, "give either 'q_deg' (joint vector) or 'position' + 'rpy_deg' (gripper pose)"
        )
    if has_q:
        return Target(q=_readonly(_deg_vec(ctx, where, "q_deg", t["q_deg"])))
    if "position" not in t:
        raise ctx.error(where, "missing required key 'position' (given 'rpy_deg')")
    if "rpy_deg" not in t:
        raise ctx.error(where, "missing required key 'rpy_deg' (given 'position')")
    pos = _vec(ctx, where, "position", t["position"], 3)
    rpy = _deg_vec(ctx, where, "rpy_deg", t["rpy_deg"], 3)
    return Target(pose=_readonly(pose_from_xyz_rpy(pos, rpy)))


def _obstacle(ctx: _Ctx, i: int, table: Any) -> ObstacleSpec:
    where = f"obstacles[{i}]"
    if isinstance(table, dict) and isinstance(table.get("name"), str):
        where = f"obstacles[{i}] '{table['name']}'"
    o = _check_keys(ctx, where, table, _OBSTACLE)
    name = o["name"]
    if not isinstance(name, str) or not name:
        raise ctx.error(where, f"'name' must be a non-empty string, got {name!r}")
    pos = _vec(ctx, where, "position", o["position"], 3)
    rpy = _deg_vec(ctx, where, "rpy_deg", o.get("rpy_deg", [0.0, 0.0, 0.0]), 3)
    pose = _readonly(pose_from_xyz_rpy(pos, rpy))
    kind = o["type"]
    if kind == "box":
        for bad in ("radius", "length"):
            if bad in o:
                raise ctx.error(where, f"'{bad}' is for cylinders; a box takes 'size'")
        if "size" not in o:
            raise ctx.error(where, "missing required key 'size' (box edge lengths, m)")
        size = _vec(ctx, where, "size", o["size"], 3)
        if np.any(size <= 0):
            raise ctx.error(where, f"'size' must be > 0, got {o['size']!r}")
        return ObstacleSpec(name, "box", pose, size=_readonly(size))
    if kind == "cylinder":
        if "size" in o:
            raise ctx.error(where, "'size' is for boxes; a cylinder takes 'radius' and 'length'")
        for need in ("radius", "length"):
            if need not in o:
                raise ctx.error(where, f"missing required key '{need}' (m)")
        return ObstacleSpec(
            name, "cylinder", pose,
            radius=_num(ctx, where, "radius", o["radius"], positive=True),
            length=_num(ctx, where, "length", o["length"], positive=True),
        )
    raise ctx.error(where, f"'type' must be 'box' or 'cylinder', got {kind!r}")


def _object(ctx: _Ctx, table: Any) -> ObjectSpec:
    o = _check_keys(ctx, "object", table, _OBJECT)
    preset = o.get("preset", "paper")
    if preset not in _PRESETS:
        raise ctx.error("object", f"unknown preset {preset!r} (known: {', '.join(_PRESETS)})")
    params = _PRESETS[preset]()
    overrides = {}
    for k in _PARAM_KEYS:
        if k in o:
            overrides[k] = _num(ctx, "object", k, o[k], positive=(k != "mu"), nonneg=True)
    if overrides:
        try:
            params = params.replace(**overrides)
        except ValueError as e:
            raise ctx.error("object", str(e)) from None
    s = _check_keys(ctx, "object.shape", o["shape"], _SHAPE)
    vals = {k: _num(ctx, "object.shape", k, s[k], positive=True) for k in ("length", "width",
                                                                            "thickness")}
    back = _num(ctx, "object.shape", "back", s.get("back", 0.0), nonneg=True)
    if back >= vals["length"]:
        raise ctx.error("object.shape", f"'back' ({back}) must be < 'length' ({vals['length']})")
    return ObjectSpec(params, vals["length"], vals["width"], vals["thickness"], back)


def _planner(ctx: _Ctx, table: Any) -> PlannerSettings:
    p = _check_keys(ctx, "planner", table, _PLANNER)
    path = p.get("path", "rrt")
    if path not in _PATH_KINDS:
        raise ctx.error("planner", f"'path' must be one of {_PATH_KINDS}, got {path!r}")
    seed = p.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 1:
        raise ctx.error("planner", f"'seed' must be an integer >= 1 (OMPL ignores 0), got {seed!r}")
    return PlannerSettings(
        path=path,
        time_limit=_num(ctx, "planner", "time_limit", p.get("time_limit", 1.0), positive=True),
        seed=seed,
        margin=_num(ctx, "planner", "margin", p.get("margin", 0.01), nonneg=True),
        final_approach=_approach(ctx, p.get("final_approach")),
    )


def _approach(ctx: _Ctx, value: Any):
    if value is None:
        return None
    v = _vec(ctx, "planner", "final_approach", value, 3)
    if not 1e-3 <= float(np.linalg.norm(v)) <= 1.0:
        raise ctx.error("planner", f"'final_approach' must be a displacement of 1 mm to 1 m, "
                        f"got {v.tolist()}")
    return tuple(float(x) for x in v)


def _integration(ctx: _Ctx, table: Any) -> IntegrationSettings:
    t = _check_keys(ctx, "integration", table, _INTEGRATION)
    w = "integration"
    cos_range = tuple(_vec(ctx, w, "cos_phi_range", t.get("cos_phi_range", [0.5, 1.0]), 2))
    if not 0.0 <= cos_range[0] < cos_range[1] <= 1.0:
        raise ctx.error(w, f"'cos_phi_range' must satisfy 0 <= lo < hi <= 1, got {cos_range}")
    d_set = tuple(_vec(ctx, w, "d_set", t.get("d_set", list(PAPER_FINGER_DISTANCES))))
    if not d_set or any(d <= 0 or d > 0.2 for d in d_set):
        raise ctx.error(w, f"'d_set' must be finger distances in m (0 < d <= 0.2), got {d_set}")
    method = t.get("action_method", "robust")
    if not isinstance(method, str):
        raise ctx.error(w, f"'action_method' must be a string, got {method!r}")
    return IntegrationSettings(
        h=_num(ctx, w, "h", t.get("h", 0.3), positive=True),
        cos_phi_range=(float(cos_range[0]), float(cos_range[1])),
        action_method=method,
        d_set=tuple(float(d) for d in d_set),
        omega_max=_num(ctx, w, "omega_max", t.get("omega_max", PAPER_OMEGA_MAX), positive=True),
        delta=_deg(ctx, w, "delta_deg", t.get("delta_deg", math.degrees(PAPER_TOLERANCE)),
                   limit=90.0),
        waypoints=_waypoint_kinds(ctx, w, t.get("waypoints", ["eq11", "up"])),
    )


def _waypoint_kinds(ctx: _Ctx, where: str, value: Any) -> tuple[str, ...]:
    kinds = ("eq11", "up")
    if not isinstance(value, list) or not value or any(v not in kinds for v in value):
        raise ctx.error(where, f"'waypoints' must be a non-empty list of {kinds}, got {value!r}")
    return tuple(value)


# --------------------------------------------------------------------------------------------
# public loader


def _resolve(path_or_name: str | Path) -> Path:
    p = Path(path_or_name)
    if p.suffix == ".toml" or p.parent != Path(".") or p.exists():
        if not p.is_file():
            raise SceneFileError(f"scene file {p} does not exist")
        return p
    return scene_file(p.name)


def load_scene(path_or_name: str | Path) -> Scene:
    """Load a scene file (TOML) into a :class:`Scene` (SI units, radians).

    Args:
        path_or_name: a path to a ``.toml`` file, or a bare name such as ``"exp1"`` that
            resolves to ``robots/baxter/scenes/exp1.toml``.

    Raises:
        SceneFileError: the file is missing or not valid TOML; a key is unknown (with a
            suggestion), a required key is missing, a value has the wrong type, range or unit
            (e.g. ``theta0`` instead of ``theta0_deg``, or a ``_deg`` value that looks like
            radians). The message names the file, the table and the key.
    """
    path = _resolve(path_or_name)
    ctx = _Ctx(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SceneFileError(f"{path}: not valid TOML: {e}") from None
    _check_keys(ctx, "top level", data, _TOP)
    r = _check_keys(ctx, "robot", data["robot"], _ROBOT)
    for k in ("name", "arm"):
        if not isinstance(r[k], str):
            raise ctx.error("robot", f"'{k}' must be a string, got {r[k]!r}")
    obstacles = data.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise ctx.error("obstacles", "must be an array of tables ([[obstacles]])")
    obs = tuple(_obstacle(ctx, i, o) for i, o in enumerate(obstacles))
    names = [o.name for o in obs]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ctx.error("obstacles", f"duplicate obstacle names: {sorted(dup)}")
    if "object" in data:
        obj = _object(ctx, data["object"])
    else:
        obj = ObjectSpec(ObjectParams.paper(), length=0.17, width=0.025, thickness=0.018)
    name = data.get("name", path.stem)
    description = data.get("description", "")
    for k, v in (("name", name), ("description", description)):
        if not isinstance(v, str):
            raise ctx.error("top level", f"'{k}' must be a string, got {v!r}")
    return Scene(
        name=name,
        path=path,
        description=description,
        robot=r["name"],
        arm=r["arm"],
        obstacles=obs,
        object=obj,
        start=_target(ctx, "start", data["start"]),
        goal=_target(ctx, "goal", data["goal"]),
        theta0=_deg(ctx, "top level", "theta0_deg", data["theta0_deg"], limit=180.0),
        theta_d=_deg(ctx, "top level", "theta_d_deg", data["theta_d_deg"], limit=180.0),
        planner=_planner(ctx, data.get("planner", {})),
        integration=_integration(ctx, data.get("integration", {})),
    )
