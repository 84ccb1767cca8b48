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

This module reads the file table by table; the records live in
:mod:`jaxpivot.task.scene_records`, the value checks in :mod:`jaxpivot.task._scene_schema` and
the pose helpers in :mod:`jaxpivot.task.poses` (all re-exported here).
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.errors import SceneFileError
from jaxpivot.pivot._param_values import (
    FIELDS,
    PAPER_FINGER_DISTANCES,
    PAPER_OMEGA_MAX,
    PAPER_TOLERANCE,
    PAPER_VALUES,
    check_values,
)
from jaxpivot.resources import scene_file
from jaxpivot.task._scene_schema import (
    SceneSource,
    TableSchema,
    angle_from_deg,
    angles_from_deg,
    check_keys,
    number,
    vector,
)
from jaxpivot.task.choices import FingerDistances
from jaxpivot.task.poses import pose_from_xyz_rpy, readonly_array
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

__all__ = ["load_scene"]

# --------------------------------------------------------------------------------------------
# file schema: the keys each table may hold

_TOP = TableSchema(
    required=("theta0_deg", "theta_d_deg", "robot", "start", "goal"),
    optional=("name", "description", "obstacles", "object", "planner", "integration"),
)
_ROBOT = TableSchema(required=("name", "arm"))
_OBSTACLE = TableSchema(
    required=("name", "type", "position"),
    optional=("size", "radius", "length", "rpy_deg"),
)
_PARAM_KEYS = FIELDS
_OBJECT = TableSchema(required=("shape",), optional=("preset", *_PARAM_KEYS))
_SHAPE = TableSchema(required=("length", "width", "thickness"), optional=("back",))
_TARGET = TableSchema(optional=("q_deg", "position", "rpy_deg"))
_PLANNER = TableSchema(optional=("path", "time_limit", "seed", "margin", "final_approach"))
_INTEGRATION = TableSchema(
    optional=("h", "cos_phi_range", "action_method", "d_set", "omega_max", "delta_deg",
              "waypoints", "finger_distances", "roll_tolerance_deg",
              "pivot_orientation_tolerance_deg"),
)  # fmt: skip
_PRESETS = {"paper": PAPER_VALUES}

# --------------------------------------------------------------------------------------------
# the tables

def _target(src: SceneSource, where: str, table: Any) -> Target:
    t = check_keys(src, where, table, _TARGET)
    has_q = "q_deg" in t
    has_pose = "position" in t or "rpy_deg" in t
    if has_q == has_pose:
        raise src.error(
            where, "give either 'q_deg' (joint vector) or 'position' + 'rpy_deg' (gripper pose)"
        )
    if has_q:
        return Target(q=readonly_array(angles_from_deg(src, where, "q_deg", t["q_deg"])))
    if "position" not in t:
        raise src.error(where, "missing required key 'position' (given 'rpy_deg')")
    if "rpy_deg" not in t:
        raise src.error(where, "missing required key 'rpy_deg' (given 'position')")
    pos = vector(src, where, "position", t["position"], 3)
    rpy = angles_from_deg(src, where, "rpy_deg", t["rpy_deg"], 3)
    return Target(pose=readonly_array(pose_from_xyz_rpy(pos, rpy)))


def _obstacle(src: SceneSource, i: int, table: Any) -> ObstacleSpec:
    where = f"obstacles[{i}]"
    if isinstance(table, dict) and isinstance(table.get("name"), str):
        where = f"obstacles[{i}] '{table['name']}'"
    o = check_keys(src, where, table, _OBSTACLE)
    name = o["name"]
    if not isinstance(name, str) or not name:
        raise src.error(where, f"'name' must be a non-empty string, got {name!r}")
    pos = vector(src, where, "position", o["position"], 3)
    rpy = angles_from_deg(src, where, "rpy_deg", o.get("rpy_deg", [0.0, 0.0, 0.0]), 3)
    pose = readonly_array(pose_from_xyz_rpy(pos, rpy))
    kind = o["type"]
    if kind == ObstacleKind.BOX:
        for bad in ("radius", "length"):
            if bad in o:
                raise src.error(where, f"'{bad}' is for cylinders; a box takes 'size'")
        if "size" not in o:
            raise src.error(where, "missing required key 'size' (box edge lengths, m)")
        size = vector(src, where, "size", o["size"], 3)
        if np.any(size <= 0):
            raise src.error(where, f"'size' must be > 0, got {o['size']!r}")
        return ObstacleSpec(name, ObstacleKind.BOX, pose, size=readonly_array(size))
    if kind == ObstacleKind.CYLINDER:
        if "size" in o:
            raise src.error(where, "'size' is for boxes; a cylinder takes 'radius' and 'length'")
        for need in ("radius", "length"):
            if need not in o:
                raise src.error(where, f"missing required key '{need}' (m)")
        return ObstacleSpec(
            name, ObstacleKind.CYLINDER, pose,
            radius=number(src, where, "radius", o["radius"], positive=True),
            length=number(src, where, "length", o["length"], positive=True),
        )
    raise src.error(where, f"'type' must be 'box' or 'cylinder', got {kind!r}")


_PAPER_SHAPE = (0.17, 0.025, 0.018, 0.0)
"""The paper's object, m: length, width, thickness, back (a scene without an [object])."""


def _object(src: SceneSource, table: Any) -> tuple[dict, tuple[float, float, float, float]]:
    """The object table: its ``ObjectParams`` values (checked, not built: that needs JAX) and
    its shape (length, width, thickness, back; m)."""
    o = check_keys(src, "object", table, _OBJECT)
    preset = o.get("preset", "paper")
    if preset not in _PRESETS:
        raise src.error("object", f"unknown preset {preset!r} (known: {', '.join(_PRESETS)})")
    values = dict(_PRESETS[preset])
    for k in _PARAM_KEYS:
        if k in o:
            values[k] = number(src, "object", k, o[k], positive=(k != "mu"), nonneg=True)
    try:
        check_values(values)
    except ValueError as e:
        raise src.error("object", str(e)) from None
    w = "object.shape"
    s = check_keys(src, w, o["shape"], _SHAPE)
    length, width, thickness = (number(src, w, k, s[k], positive=True)
                                for k in ("length", "width", "thickness"))  # fmt: skip
    back = number(src, w, "back", s.get("back", 0.0), nonneg=True)
    if back >= length:
        raise src.error(w, f"'back' ({back}) must be < 'length' ({length})")
    return values, (length, width, thickness, back)


def _planner(src: SceneSource, table: Any) -> PlannerSettings:
    p = check_keys(src, "planner", table, _PLANNER)
    path = p.get("path", PathKind.RRT.value)
    kinds = tuple(k.value for k in PathKind)
    if path not in kinds:
        raise src.error("planner", f"'path' must be one of {kinds}, got {path!r}")
    seed = p.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 1:
        raise src.error("planner", f"'seed' must be an integer >= 1 (OMPL ignores 0), got {seed!r}")
    return PlannerSettings(
        path=PathKind(path),
        time_limit=number(src, "planner", "time_limit", p.get("time_limit", 1.0), positive=True),
        seed=seed,
        margin=number(src, "planner", "margin", p.get("margin", 0.01), nonneg=True),
        final_approach=_approach(src, p.get("final_approach")),
    )


def _approach(src: SceneSource, value: Any) -> tuple[float, float, float] | None:
    if value is None:
        return None
    v = vector(src, "planner", "final_approach", value, 3)
    if not 1e-3 <= float(np.linalg.norm(v)) <= 1.0:
        raise src.error("planner", f"'final_approach' must be a displacement of 1 mm to 1 m, "
                        f"got {v.tolist()}")
    return tuple(float(x) for x in v)


def _integration(src: SceneSource, table: Any) -> IntegrationSettings:
    t = check_keys(src, "integration", table, _INTEGRATION)
    w = "integration"
    cos_range = tuple(vector(src, w, "cos_phi_range", t.get("cos_phi_range", [0.5, 1.0]), 2))
    if not 0.0 <= cos_range[0] < cos_range[1] <= 1.0:
        raise src.error(w, f"'cos_phi_range' must satisfy 0 <= lo < hi <= 1, got {cos_range}")
    d_set = tuple(vector(src, w, "d_set", t.get("d_set", list(PAPER_FINGER_DISTANCES))))
    if not d_set or any(d <= 0 or d > 0.2 for d in d_set):
        raise src.error(w, f"'d_set' must be finger distances in m (0 < d <= 0.2), got {d_set}")
    method = t.get("action_method", "robust")
    if not isinstance(method, str):
        raise src.error(w, f"'action_method' must be a string, got {method!r}")
    return IntegrationSettings(
        h=number(src, w, "h", t.get("h", 0.3), positive=True),
        cos_phi_range=(float(cos_range[0]), float(cos_range[1])),
        action_method=method,
        d_set=tuple(float(d) for d in d_set),
        omega_max=number(src, w, "omega_max", t.get("omega_max", PAPER_OMEGA_MAX), positive=True),
        delta=angle_from_deg(src, w, "delta_deg",
                             t.get("delta_deg", math.degrees(PAPER_TOLERANCE)), limit=90.0),
        waypoints=_waypoint_kinds(src, w, t.get("waypoints", [k.value for k in WaypointKind])),
        finger_distances=_finger_distances(src, w, t.get("finger_distances")),
        roll_tolerance=_roll_tolerance(src, w, t.get("roll_tolerance_deg", 0.0)),
        pivot_orientation_tolerance=_pivot_orientation_tolerance(
            src, w, t.get("pivot_orientation_tolerance_deg", 0.0)),
    )


def _pivot_orientation_tolerance(src: SceneSource, where: str, value: Any) -> float:
    key = "pivot_orientation_tolerance_deg"
    tol = angle_from_deg(src, where, key, value, limit=180.0)
    if tol < 0:
        raise src.error(where, f"'{key}' must lie in [0, 180] deg, got {value!r}")
    return tol


def _roll_tolerance(src: SceneSource, where: str, value: Any) -> float:
    roll = angle_from_deg(src, where, "roll_tolerance_deg", value, limit=90.0)
    if roll < 0:
        raise src.error(where, f"'roll_tolerance_deg' must lie in [0, 90] deg, got {value!r}")
    return roll


def _finger_distances(src: SceneSource, where: str, value: Any) -> FingerDistances | None:
    if value is None:
        return None  # continuous where the robot gives its finger range
    kinds = [k.value for k in FingerDistances]
    if value not in kinds:
        raise src.error(where, f"'finger_distances' must be one of {kinds}, got {value!r}")
    return FingerDistances(value)


def _waypoint_kinds(src: SceneSource, where: str, value: Any) -> tuple[WaypointKind, ...]:
    kinds = tuple(k.value for k in WaypointKind)
    if not isinstance(value, list) or not value or any(v not in kinds for v in value):
        raise src.error(where, f"'waypoints' must be a non-empty list of {kinds}, got {value!r}")
    return tuple(WaypointKind(v) for v in value)




def _robot_table(src: SceneSource, table: Any) -> tuple[str, str]:
    r = check_keys(src, "robot", table, _ROBOT)
    for k in ("name", "arm"):
        if not isinstance(r[k], str):
            raise src.error("robot", f"'{k}' must be a string, got {r[k]!r}")
    return r["name"], r["arm"]


def _obstacles(src: SceneSource, value: Any) -> tuple[ObstacleSpec, ...]:
    if not isinstance(value, list):
        raise src.error("obstacles", "must be an array of tables ([[obstacles]])")
    obs = tuple(_obstacle(src, i, o) for i, o in enumerate(value))
    names = [o.name for o in obs]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise src.error("obstacles", f"duplicate obstacle names: {sorted(dup)}")
    return obs


def _text(src: SceneSource, key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise src.error("top level", f"'{key}' must be a string, got {value!r}")
    return value


def _check_fingers_hold(src: SceneSource, values: dict, integ: IntegrationSettings) -> None:
    """Every finger distance of ``d_set`` must be below the object's d0 (else no grip)."""
    d0 = float(np.min(np.asarray(values["d0"], float)))
    loose = [d for d in integ.d_set if d >= d0]
    if loose:
        raise src.error("integration", f"'d_set' has finger distances {loose} m that do not hold "
                        f"the object: each must be < d0 = {d0:g} m (object.d0)")


# --------------------------------------------------------------------------------------------
# public loader


def _resolve(path_or_name: str | Path) -> Path:
    if not isinstance(path_or_name, str | os.PathLike):
        raise SceneFileError(f"a scene is a file path or a built-in scene's name (str), got "
                             f"{type(path_or_name).__name__} {path_or_name!r}")  # fmt: skip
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
            (e.g. ``theta0`` instead of ``theta0_deg``, a ``_deg`` value that looks like
            radians, a NaN, a finger distance of ``d_set`` not below the object's d0). The
            message names the file, the table and the key.
    """
    path = _resolve(path_or_name)
    fields = _read(path)  # every check, before JAX (ObjectParams) is imported
    from jaxpivot.pivot.params import ObjectParams

    values, shape = fields.pop("object")
    return Scene(object=ObjectSpec(ObjectParams(**values), *shape), **fields)


def _read(path: Path) -> dict[str, Any]:
    """The fields of the :class:`Scene` in file ``path``, checked; ``"object"`` as the pair
    (parameter values, shape) of :func:`_object`. Needs neither JAX nor the robot."""
    src = SceneSource(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SceneFileError(f"{path}: not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SceneFileError(f"scene file {path} cannot be read: {e}") from None
    check_keys(src, "top level", data, _TOP)
    robot, arm = _robot_table(src, data["robot"])
    obstacles = _obstacles(src, data.get("obstacles", []))
    obj = _object(src, data["object"]) if "object" in data else (dict(PAPER_VALUES), _PAPER_SHAPE)
    name = _text(src, "name", data.get("name", path.stem))
    description = _text(src, "description", data.get("description", ""))
    integration = _integration(src, data.get("integration", {}))
    _check_fingers_hold(src, obj[0], integration)
    return dict(
        name=name,
        path=path,
        description=description,
        robot=robot,
        arm=arm,
        obstacles=obstacles,
        object=obj,
        start=_target(src, "start", data["start"]),
        goal=_target(src, "goal", data["goal"]),
        theta0=angle_from_deg(src, "top level", "theta0_deg", data["theta0_deg"], limit=180.0),
        theta_d=angle_from_deg(src, "top level", "theta_d_deg", data["theta_d_deg"], limit=180.0),
        planner=_planner(src, data.get("planner", {})),
        integration=integration,
    )
