"""A loaded :class:`jaxpivot.task.scene_records.Scene` as plain JSON data, and back.

A plan carries the scene it was made for (``plan.json``'s ``"scene_record"``, written by
``Plan.summary()``): the obstacles, the object and its shape, the start and goal, the angles
and the settings, exactly as planned (a perturbed scene of a study included), so that a plan
folder is drawn and replayed with its own scene wherever it is opened, never with a file
re-read by its typed path or a bundled scene of the same name.

The record holds SI units and radians (the loaded scene's values, not the file's degrees);
poses are (4, 4) nested lists in the robot base frame, m. :func:`scene_to_dict` and
:func:`scene_from_dict` are inverse: a scene read back equals the one written, value for
value (floats survive JSON unchanged).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.errors import InvalidInputError

__all__ = ["SCENE_RECORD_VERSION", "scene_from_dict", "scene_to_dict"]

SCENE_RECORD_VERSION = 1
"""The record's format; :func:`scene_from_dict` refuses another."""


def _list(a) -> list | None:
    return None if a is None else np.asarray(a, dtype=float).tolist()


def scene_to_dict(scene) -> dict[str, Any]:
    """The scene as JSON-ready data (see the module docstring)."""
    obj, planner, integ = scene.object, scene.planner, scene.integration
    return {
        "version": SCENE_RECORD_VERSION,
        "name": scene.name, "path": str(scene.path), "description": scene.description,
        "robot": scene.robot, "arm": scene.arm,
        "obstacles": [{"name": o.name, "kind": str(o.kind), "pose": _list(o.pose),
                       "size": _list(o.size),
                       "radius": None if o.radius is None else float(o.radius),
                       "length": None if o.length is None else float(o.length)}
                      for o in scene.obstacles],
        "object": {"params": obj.params.to_dict(), "length": float(obj.length),
                   "width": float(obj.width), "thickness": float(obj.thickness),
                   "back": float(obj.back)},
        "start": {"q": _list(scene.start.q), "pose": _list(scene.start.pose)},
        "goal": {"q": _list(scene.goal.q), "pose": _list(scene.goal.pose)},
        "theta0": float(scene.theta0), "theta_d": float(scene.theta_d),
        "planner": {"path": str(planner.path), "time_limit": float(planner.time_limit),
                    "seed": int(planner.seed), "margin": float(planner.margin),
                    "final_approach": _list(planner.final_approach)},
        "integration": {"h": float(integ.h), "cos_phi_range": _list(integ.cos_phi_range),
                        "action_method": integ.action_method, "d_set": _list(integ.d_set),
                        "omega_max": float(integ.omega_max), "delta": float(integ.delta),
                        "waypoints": [str(w) for w in integ.waypoints],
                        "finger_distances": None if integ.finger_distances is None
                        else str(integ.finger_distances),
                        "roll_tolerance": float(integ.roll_tolerance),
                        "pivot_orientation_tolerance":
                            float(integ.pivot_orientation_tolerance)},
    }  # fmt: skip


def scene_from_dict(data) -> Any:
    """The :class:`~jaxpivot.task.scene_records.Scene` of a :func:`scene_to_dict` record.

    Raises:
        InvalidInputError: not such a record (another version, a missing key, a value of the
            wrong type or shape); the message names what was wrong.
    """
    if not isinstance(data, dict):
        raise InvalidInputError(f"the plan's scene record must be a JSON object, got "
                                f"{type(data).__name__}")  # fmt: skip
    if data.get("version") != SCENE_RECORD_VERSION:
        raise InvalidInputError(f"the plan's scene record has version {data.get('version')!r}; "
                                f"this jaxpivot reads version {SCENE_RECORD_VERSION}")
    try:
        return _scene(data)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        what = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
        raise InvalidInputError(f"the plan's scene record is not readable ({what})") from None


def _array(value, shape: tuple[int, ...] | None = None) -> np.ndarray | None:
    from jaxpivot.task.poses import readonly_array

    if value is None:
        return None
    a = readonly_array(value)
    if shape is not None and a.shape != shape:
        raise ValueError(f"expected shape {shape}, got {a.shape}")
    return a


def _scene(d: dict):
    from jaxpivot.pivot.params import ObjectParams
    from jaxpivot.task.choices import FingerDistances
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

    obstacles = tuple(
        ObstacleSpec(str(o["name"]), ObstacleKind(o["kind"]), _array(o["pose"], (4, 4)),
                     size=_array(o["size"], (3,)),
                     radius=None if o["radius"] is None else float(o["radius"]),
                     length=None if o["length"] is None else float(o["length"]))
        for o in d["obstacles"])  # fmt: skip
    o = d["object"]
    obj = ObjectSpec(ObjectParams(**o["params"]), float(o["length"]), float(o["width"]),
                     float(o["thickness"]), float(o["back"]))  # fmt: skip
    p, i = d["planner"], d["integration"]
    approach = p["final_approach"]
    planner = PlannerSettings(
        path=PathKind(p["path"]), time_limit=float(p["time_limit"]), seed=int(p["seed"]),
        margin=float(p["margin"]),
        final_approach=None if approach is None else tuple(float(v) for v in approach))
    fingers = i["finger_distances"]
    integration = IntegrationSettings(
        h=float(i["h"]), cos_phi_range=tuple(float(v) for v in i["cos_phi_range"]),
        action_method=str(i["action_method"]), d_set=tuple(float(v) for v in i["d_set"]),
        omega_max=float(i["omega_max"]), delta=float(i["delta"]),
        waypoints=tuple(WaypointKind(w) for w in i["waypoints"]),
        finger_distances=None if fingers is None else FingerDistances(fingers),
        roll_tolerance=float(i["roll_tolerance"]),
        pivot_orientation_tolerance=float(i.get("pivot_orientation_tolerance", 0.0)))  # fmt: skip
    target = lambda t: Target(q=_array(t["q"]), pose=_array(t["pose"], (4, 4)))  # noqa: E731
    return Scene(name=str(d["name"]), path=Path(d["path"]), description=str(d["description"]),
                 robot=str(d["robot"]), arm=str(d["arm"]), obstacles=obstacles, object=obj,
                 start=target(d["start"]), goal=target(d["goal"]), theta0=float(d["theta0"]),
                 theta_d=float(d["theta_d"]), planner=planner,
                 integration=integration)  # fmt: skip
