"""Perturbed scenes: the perturbation file, its :class:`Perturbation` records, and applying one
to a :class:`jaxpivot.task.scene_records.Scene`.

A perturbation file is TOML (like the scene files); lengths in m, angles in degrees in keys
ending in ``_deg``, object fields in SI::

    seed = 7          # of the random draws (numpy default_rng)
    n = 20            # random scenes, drawn after the explicit cases

    [random]          # each value drawn uniformly in [-s, s] (a relative +-s for object_scale)
    goal_offset = [0.02, 0.02, 0.01]           # m, added to the goal position (base frame)
    theta0_offset_deg = 2.0                    # added to the scene's theta0
    theta_d_offset_deg = 0.0                   # added to the scene's theta_d
    obstacle_offset = { table = [0.0, 0.0, 0.01] }   # m, per named obstacle
    object_scale = { mu = 0.1, mass = 0.05 }   # field * (1 + U(-s, s)), 0 <= s < 1

    [[case]]          # explicit scenes (any number), planned first, in order
    name = "low goal"
    goal_offset = [0.0, 0.0, -0.10]            # m
    theta0_deg = 8.0                           # absolute, replaces the scene's
    theta_d_deg = 0.0
    obstacle_offset = { table = [0.0, 0.0, -0.05] }
    object = { mu = 0.004 }                    # absolute object fields, SI

Every key is optional; an unknown key, a wrong type or an out-of-range value is an error
naming the file, the key and what is allowed. The random draws happen once, in the calling
process, in a fixed order, so a study's scenes do not depend on how it is run.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot._param_values import FIELDS as PARAM_FIELDS  # (without JAX)
from jaxpivot.task.scene_records import Scene, Target

__all__ = ["Perturbation", "PerturbationFileError", "apply_perturbation", "load_perturbations"]

MAX_SCENES = 100_000
_TOP = {"seed", "n", "random", "case"}
_RANDOM = {"goal_offset", "theta0_offset_deg", "theta_d_offset_deg", "obstacle_offset",
           "object_scale"}  # fmt: skip
_CASE = {"name", "goal_offset", "theta0_deg", "theta_d_deg", "obstacle_offset", "object"}


class PerturbationFileError(InvalidInputError):
    """A perturbation file that cannot be read: missing, not TOML, a bad key or value."""


@dataclasses.dataclass(frozen=True)
class Perturbation:
    """One perturbed scene, as absolute values where it changes the scene.

    Attributes:
        name: the case's name (``case NNN`` or ``random NNN`` unless the file names it).
        goal_offset: added to the goal position, m, (3,), robot base frame.
        theta0, theta_d: the object's initial and desired angles, rad (None: the scene's).
        obstacle_offsets: (obstacle name, offset (3,) m) pairs added to their positions.
        object: (field, value) pairs replacing the object's parameters, SI.
    """

    name: str
    goal_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    theta0: float | None = None
    theta_d: float | None = None
    obstacle_offsets: tuple[tuple[str, tuple[float, float, float]], ...] = ()
    object: tuple[tuple[str, float], ...] = ()


def _fail(where: str, message: str):
    raise PerturbationFileError(f"{where}: {message}")


def _real(where: str, value: Any, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        _fail(where, f"expected a finite number, got {value!r}")
    if not lo <= value <= hi:
        _fail(where, f"{value!r} is outside [{lo:g}, {hi:g}]")
    return float(value)


def _vec3(where: str, value: Any, hi: float = 10.0) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        _fail(where, f"expected [x, y, z] in m, got {value!r}")
    x, y, z = (_real(where, v, -hi, hi) for v in value)
    return (x, y, z)


def _table(where: str, value: Any, allowed: set[str] | None = None) -> dict[str, Any]:
    if not isinstance(value, dict):
        _fail(where, f"expected a table, got {value!r}")
    if allowed is not None:
        bad = sorted(set(value) - allowed)
        if bad:
            _fail(where, f"unknown key {bad[0]!r}; allowed: {', '.join(sorted(allowed))}")
    return value


def _obstacle_table(where: str, value: Any, scene: Scene) -> dict[str, tuple]:
    names = {o.name for o in scene.obstacles}
    out = {}
    for name, v in _table(where, value).items():
        if name not in names:
            _fail(where, f"scene {scene.name!r} has no obstacle {name!r}; it has: "
                         f"{', '.join(sorted(names)) or 'none'}")  # fmt: skip
        out[name] = _vec3(f"{where}.{name}", v)
    return out


def _object_table(where: str, value: Any, hi: float) -> dict[str, float]:
    table = _table(where, value, set(PARAM_FIELDS))
    return {k: _real(f"{where}.{k}", v, 0.0, hi) for k, v in table.items()}


def _check_goal(where: str, scene: Scene, offset) -> None:
    if any(offset) and scene.goal.pose is None:
        _fail(where, f"scene {scene.name!r} gives its goal as a joint vector: a goal offset "
                     "needs a goal position")  # fmt: skip


def _case(where: str, table: Any, scene: Scene, index: int) -> Perturbation:
    t = _table(where, table, _CASE)
    name = t.get("name", f"case {index:03d}")
    if not isinstance(name, str) or not name.strip():
        _fail(f"{where}.name", f"expected a non-empty string, got {name!r}")
    goal = _vec3(f"{where}.goal_offset", t.get("goal_offset", [0.0, 0.0, 0.0]))
    _check_goal(f"{where}.goal_offset", scene, goal)
    angle = {k: None if f"{k}_deg" not in t else
             math.radians(_real(f"{where}.{k}_deg", t[f"{k}_deg"], -180.0, 180.0))
             for k in ("theta0", "theta_d")}  # fmt: skip
    obstacles = _obstacle_table(f"{where}.obstacle_offset", t.get("obstacle_offset", {}), scene)
    obj = _object_table(f"{where}.object", t.get("object", {}), math.inf)
    _checked_params(where, scene, obj)
    return Perturbation(name.strip(), goal, angle["theta0"], angle["theta_d"],
                        tuple(sorted(obstacles.items())), tuple(sorted(obj.items())))  # fmt: skip


def _checked_params(where: str, scene: Scene, obj: dict[str, float]) -> None:
    try:
        scene.object.params.replace(**obj)
    except InvalidInputError as exc:
        _fail(f"{where}.object", str(exc))


def _draws(where: str, table: Any, scene: Scene, n: int, seed: int) -> list[Perturbation]:
    """n random perturbations around the scene, drawn in a fixed order from ``seed``."""
    t = _table(where, table, _RANDOM)
    goal_s = np.array(_vec3(f"{where}.goal_offset", t.get("goal_offset", [0.0, 0.0, 0.0])))
    _check_goal(f"{where}.goal_offset", scene, goal_s)
    th0_s = math.radians(_real(f"{where}.theta0_offset_deg", t.get("theta0_offset_deg", 0.0),
                               0.0, 90.0))  # fmt: skip
    thd_s = math.radians(_real(f"{where}.theta_d_offset_deg",
                               t.get("theta_d_offset_deg", 0.0), 0.0, 90.0))  # fmt: skip
    obstacles = sorted(_obstacle_table(f"{where}.obstacle_offset",
                                       t.get("obstacle_offset", {}), scene).items())  # fmt: skip
    scales = sorted(_object_table(f"{where}.object_scale", t.get("object_scale", {}),
                                  0.999).items())  # fmt: skip
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        goal = tuple(float(v) for v in goal_s * rng.uniform(-1, 1, 3))
        th0 = scene.theta0 + th0_s * float(rng.uniform(-1, 1))
        thd = scene.theta_d + thd_s * float(rng.uniform(-1, 1))
        obs = tuple((k, tuple(float(v) for v in np.array(s) * rng.uniform(-1, 1, 3)))
                    for k, s in obstacles)  # fmt: skip
        obj = tuple((k, float(getattr(scene.object.params, k)) * (1 + s * rng.uniform(-1, 1)))
                    for k, s in scales)  # fmt: skip
        out.append(Perturbation(f"random {i:03d}", goal, th0, thd, obs, obj))
    return out


def read_perturbation_file(path) -> dict[str, Any]:
    """The TOML document of the perturbation file ``path``, unchecked (no scene needed: the
    CLI reads it before the scene, and JAX, are loaded).

    Raises:
        PerturbationFileError: a missing or unreadable file, bad TOML.
    """
    path = Path(path)
    if path.is_dir():
        _fail(str(path), "is a folder; give a perturbation file (TOML)")
    if not path.exists():
        _fail(str(path), "no such file")
    try:
        return tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        _fail(str(path), f"not valid TOML: {exc}")


def load_perturbations(source, scene: Scene) -> tuple[Perturbation, ...]:
    """The perturbations of a file (path) or an already parsed dict, checked against ``scene``
    (its goal must be a position for goal offsets; obstacle names must be the scene's).

    Raises:
        PerturbationFileError: a missing file, bad TOML, an unknown key, a bad value.
    """
    where = "perturbations"
    if not isinstance(source, dict):
        where, source = str(Path(source)), read_perturbation_file(source)
    t = _table(where, source, _TOP)
    seed = t.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        _fail(f"{where}: seed", f"expected an integer >= 0, got {seed!r}")
    n = t.get("n", 0)
    if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= MAX_SCENES:
        _fail(f"{where}: n", f"expected an integer in 0..{MAX_SCENES}, got {n!r}")
    cases = t.get("case", [])
    if not isinstance(cases, list):
        _fail(f"{where}: case", "expected [[case]] tables")
    out = [_case(f"{where}: case {i}", c, scene, i) for i, c in enumerate(cases)]
    out += _draws(f"{where}: random", t.get("random", {}), scene, n, seed) if n else []
    if not out:
        _fail(where, "no scenes: give n >= 1 random draws or at least one [[case]]")
    if len(out) > MAX_SCENES:
        _fail(where, f"{len(out)} scenes; at most {MAX_SCENES}")
    return tuple(out)


def _moved(pose: np.ndarray, offset) -> np.ndarray:
    out = np.array(pose, dtype=float, copy=True)
    out[:3, 3] += np.asarray(offset, float)
    return out


def apply_perturbation(scene: Scene, p: Perturbation, index: int) -> Scene:
    """The scene with ``p`` applied, named ``<scene>#<index>`` (4 digits)."""
    goal = scene.goal
    if any(p.goal_offset):
        goal = Target(pose=_moved(scene.goal.pose, p.goal_offset))
    offsets = dict(p.obstacle_offsets)
    obstacles = tuple(dataclasses.replace(o, pose=_moved(o.pose, offsets[o.name]))
                      if o.name in offsets else o for o in scene.obstacles)  # fmt: skip
    obj = scene.object
    if p.object:
        obj = dataclasses.replace(obj, params=obj.params.replace(**dict(p.object)))
    return dataclasses.replace(
        scene, name=f"{scene.name}#{index:04d}", goal=goal, obstacles=obstacles, object=obj,
        theta0=scene.theta0 if p.theta0 is None else p.theta0,
        theta_d=scene.theta_d if p.theta_d is None else p.theta_d,
    )
