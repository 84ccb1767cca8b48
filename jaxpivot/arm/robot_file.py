"""Robot description files (``robots/<name>/robot.toml``): parse, check units, resolve paths.

Pure Python (``tomllib`` + numpy); nothing here imports Pinocchio. :func:`read_robot_file`
returns a :class:`RobotSpec` for one arm; :mod:`jaxpivot.arm.robot` turns it into a model. The
format is documented in the header of ``robots/baxter/robot.toml`` and in ``robots/README.md``.

Quantities (read by :mod:`jaxpivot.arm._robot_quantities`): a number is read in the key's SI
unit (rad, rad/s, rad/s², m). A quantity may also be written with its unit, as a string
``"90 deg"``, a list of numbers/strings, or a table ``{ value = [...], unit = "deg/s^2" }``. A
unit of the wrong kind (``"4 m/s"`` for an acceleration limit) raises
:class:`~jaxpivot.errors.RobotFileError` naming the key.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from jaxpivot.arm._robot_quantities import (
    _QUANTITY,
    _UNITS,
    _check_keys,
    _positive,
    _quantity,
    _string,
    _strings,
    _vector,
)
from jaxpivot.arm.controller import (
    ComputedTorque,
    Controller,
    FirstOrderLag,
    Servo,
    default_controller,
)
from jaxpivot.errors import RobotFileError
from jaxpivot.resources import robot_file

_TOP_KEYS = {"name", "package", "urdf", "srdf", "default_arm", "gravity", "locked", "arms",
             "controller"}
_ARM_KEYS = {"joints", "gripper_frame", "neutral", "park", "lower", "upper",
             "velocity_limits", "acceleration_limits", "effort_limits", "gravity_compensated",
             "fingers", "gripper", "plane"}
_FINGER_KEYS = {"joints", "positions", "touch_links"}
_GRIPPER_KEYS = {"d_hold", "finger_delay", "d_range"}
_PLANE_KEYS = {"origin", "x_axis", "z_axis"}
# controller kind -> (its keys besides kind and latency, the units of its gains)
_CONTROLLER_KEYS = {"computed_torque": ({"kp", "kd"}, ("rate_squared", "rate")),
                    "servo": ({"kp", "kd", "gravity_compensation", "feed_forward"},
                              ("stiffness", "damping")),
                    "first_order_lag": ({"time_constant"}, ())}


@dataclass(frozen=True)
class ArmSpec:
    """One arm's table ``[arms.<arm>]`` with every quantity in SI units (numpy float64)."""

    name: str
    joints: tuple[str, ...]
    gripper_frame: str
    neutral: np.ndarray                     # rad, (n,)
    park: np.ndarray | None                 # rad, (n,): pose while another arm moves
    lower: np.ndarray | None                # rad, (n,) override of the URDF, or None
    upper: np.ndarray | None
    velocity_limits: np.ndarray | None      # rad/s, (n,)
    acceleration_limits: np.ndarray         # rad/s^2, (n,)
    effort_limits: np.ndarray | None        # N m, (n,) override of the URDF, or None
    gravity_compensated: tuple[str, ...]    # joints whose static gravity load a spring carries
    finger_joints: tuple[str, ...]
    finger_positions: np.ndarray            # m, one per finger joint
    touch_links: tuple[str, ...]            # links the grasped object may touch
    plane_in_gripper: np.ndarray            # (4, 4): rotation-plane frame in the gripper frame
    d_hold: float | None = None             # m, carrying finger distance (None: not given)
    finger_delay: float = 0.0               # s, from a finger command to the fingers at rest
    d_range: tuple[float, float] | None = None  # m, (tightest, loosest) finger distance reachable


@dataclass(frozen=True)
class RobotSpec:
    """A parsed robot file for one chosen arm."""

    name: str
    source: Path                            # the .toml file
    urdf: Path
    srdf: Path | None
    package_dirs: tuple[str, ...]           # where ``package://`` mesh URIs resolve
    gravity: np.ndarray                     # m/s^2, (3,), base frame
    locked: dict[str, float]                # joint -> value (rad or m) for joints of no arm
    arm: ArmSpec
    other_arms: tuple[ArmSpec, ...] = field(default=())
    controller: Controller | None = None    # the [controller] table (read_robot_file fills it)


def find_robot_file(name_or_path: str | os.PathLike) -> Path:
    """Resolve ``"baxter"`` to ``robots/baxter/robot.toml``; a .toml path (or a folder) as is."""
    text = str(name_or_path)
    path = Path(text).expanduser()
    if text.endswith(".toml") or os.sep in text or path.exists():
        if path.is_dir():
            path = path / "robot.toml"
        if not path.is_file():
            raise RobotFileError(f"robot file {str(path)!r} does not exist")
        return path.resolve()
    return robot_file(text)


def _plane(table: dict, prefix: str) -> np.ndarray:
    _check_keys(table, _PLANE_KEYS, prefix)
    origin = _vector(table, "origin", prefix, "length", 3)
    x = _vector(table, "x_axis", prefix, "dimensionless", 3)
    z = _vector(table, "z_axis", prefix, "dimensionless", 3)
    for key, axis in (("x_axis", x), ("z_axis", z)):
        if abs(np.linalg.norm(axis) - 1.0) > 1e-6:
            raise RobotFileError(f"{prefix}.{key}: must be a unit vector, got {axis.tolist()}")
    if abs(float(x @ z)) > 1e-6:
        raise RobotFileError(f"{prefix}: x_axis and z_axis must be orthogonal, x·z = {x @ z:g}")
    if np.linalg.norm(origin) > 1.0:
        raise RobotFileError(f"{prefix}.origin: {origin.tolist()} m is over 1 m from the "
                             "gripper frame; is the unit right?")
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, origin
    return T


def _arm(name: str, table: dict) -> ArmSpec:
    prefix = f"arms.{name}"
    _check_keys(table, _ARM_KEYS, prefix)
    joints = _strings(table, "joints", prefix)
    if not joints or len(set(joints)) != len(joints):
        raise RobotFileError(f"{prefix}.joints: need distinct joint names, got {list(joints)}")
    n = len(joints)
    acc = _vector(table, "acceleration_limits", prefix, "angular_acceleration", n)
    _positive(acc, f"{prefix}.acceleration_limits", 1000.0)
    vel = _vector(table, "velocity_limits", prefix, "angular_velocity", n, required=False)
    if vel is not None:
        _positive(vel, f"{prefix}.velocity_limits", 100.0)
    lower = _vector(table, "lower", prefix, "angle", n, required=False)
    upper = _vector(table, "upper", prefix, "angle", n, required=False)
    fingers = table.get("fingers", {})
    _check_keys(fingers, _FINGER_KEYS, f"{prefix}.fingers")
    finger_joints = _strings(fingers, "joints", f"{prefix}.fingers", required=False)
    positions = _vector(fingers, "positions", f"{prefix}.fingers", "length",
                        len(finger_joints), required=bool(finger_joints))
    if "plane" not in table:
        raise RobotFileError(f"missing field '{prefix}.plane'")
    effort = _vector(table, "effort_limits", prefix, "torque", n, required=False)
    if effort is not None:
        _positive(effort, f"{prefix}.effort_limits", 10000.0)
    compensated = _strings(table, "gravity_compensated", prefix, required=False)
    unknown = sorted(set(compensated) - set(joints))
    if unknown:
        raise RobotFileError(f"{prefix}.gravity_compensated: {unknown} are not joints of this "
                             f"arm ({list(joints)})")
    d_hold, delay, d_range = _gripper(table.get("gripper", {}), f"{prefix}.gripper")
    return ArmSpec(
        name=name, joints=joints, gripper_frame=_string(table, "gripper_frame", prefix),
        neutral=_vector(table, "neutral", prefix, "angle", n),
        park=_vector(table, "park", prefix, "angle", n, required=False),
        lower=lower, upper=upper, velocity_limits=vel, acceleration_limits=acc,
        finger_joints=finger_joints,
        finger_positions=positions if positions is not None else np.zeros(0),
        touch_links=_strings(fingers, "touch_links", f"{prefix}.fingers", required=False),
        plane_in_gripper=_plane(table["plane"], f"{prefix}.plane"),
        effort_limits=effort, gravity_compensated=compensated, d_hold=d_hold,
        finger_delay=delay, d_range=d_range)


def _gripper(table: dict, prefix: str) -> tuple[float | None, float, tuple[float, float] | None]:
    """``[arms.<arm>.gripper]``: the carrying finger distance d_hold (m, in (0, 0.5]), the
    finger delay (s, in [0, 5]) and the finger range d_range (m, (lo, hi) with
    0 <= lo < hi <= 0.5, d_hold inside it): (d_hold or None, delay, d_range or None)."""
    _check_keys(table, _GRIPPER_KEYS, prefix)
    d_hold = _vector(table, "d_hold", prefix, "length", 1, required=False)
    if d_hold is not None:
        _positive(d_hold, f"{prefix}.d_hold", 0.5)
    delay = _vector(table, "finger_delay", prefix, "time", 1, required=False)
    if delay is not None and not 0.0 <= float(delay[0]) <= 5.0:
        raise RobotFileError(f"{prefix}.finger_delay: must lie in [0, 5] s, got "
                             f"{float(delay[0])}; is the unit right?")
    d_range = _finger_range(table, prefix)
    if d_range is not None and d_hold is not None and not (
            d_range[0] <= float(d_hold[0]) <= d_range[1]):
        raise RobotFileError(f"{prefix}.d_hold: {float(d_hold[0]) * 1e3:g} mm lies outside "
                             f"d_range [{d_range[0] * 1e3:g}, {d_range[1] * 1e3:g}] mm: the "
                             "fingers cannot reach it")  # fmt: skip
    return (None if d_hold is None else float(d_hold[0]),
            0.0 if delay is None else float(delay[0]), d_range)


def _finger_range(table: dict, prefix: str) -> tuple[float, float] | None:
    """``d_range = [lo, hi]``: the finger distances the gripper can reach, m (lo >= 0 the
    tightest, hi <= 0.5 the widest opening; lo < hi), or None when absent."""
    r = _vector(table, "d_range", prefix, "length", 2, required=False)
    if r is None:
        return None
    lo, hi = float(r[0]), float(r[1])
    if lo < 0 or hi > 0.5:
        raise RobotFileError(f"{prefix}.d_range: values must lie in [0, 0.5] m (SI units), got "
                             f"{r.tolist()}; is the unit right (e.g. \"6.5 mm\")?")  # fmt: skip
    if not lo < hi:
        raise RobotFileError(f"{prefix}.d_range: the tightest distance {lo:g} m must lie below "
                             f"the widest {hi:g} m")
    return lo, hi


def _per_joint(table: dict, key: str, kind: str, n: int, hi: float, required: str = ""):
    """``controller.<key>``: one value for all n joints or n values, in (0, hi] ([0, hi] for
    ``kd``) in units of ``kind``; (n,), or None when absent (an error if ``required``)."""
    full = f"controller.{key}"
    if key not in table:
        if required:
            raise RobotFileError(f"missing field {full!r} (kind {required!r})")
        return None
    arr = np.atleast_1d(_quantity(table[key], full, kind)).astype(np.float64)
    if arr.shape not in ((1,), (n,)):
        raise RobotFileError(f"{full}: give one value or {n} (one per joint), got {arr.size}")
    lo_ok = arr >= 0.0 if key == "kd" else arr > 0.0
    if not (np.all(np.isfinite(arr)) and np.all(lo_ok) and np.all(arr <= hi)):
        raise RobotFileError(f"{full}: values must lie in {'[' if key == 'kd' else '('}0, "
                             f"{hi:g}] (SI units), got {arr.tolist()}; is the unit right?")
    return np.broadcast_to(arr, (n,)).copy()


def _controller(table, n: int) -> Controller:
    """``[controller]`` (see :mod:`jaxpivot.arm.controller`); absent: the default."""
    if table is None:
        return default_controller(n)
    if not isinstance(table, dict):
        raise RobotFileError(f"controller: expected a table [controller], got {table!r}")
    kind = table.get("kind", "computed_torque")
    if kind not in _CONTROLLER_KEYS:
        raise RobotFileError(f"controller.kind: unknown kind {kind!r}; allowed: "
                             f"{sorted(_CONTROLLER_KEYS)}")
    keys, units = _CONTROLLER_KEYS[kind]
    _check_keys(table, {"kind", "latency"} | keys, f"controller (kind {kind!r})")
    lat = _vector(table, "latency", "controller", "time", 1, required=False)
    latency = 0.0 if lat is None else float(lat[0])
    if not 0.0 <= latency <= 1.0:
        raise RobotFileError(f"controller.latency: must lie in [0, 1] s, got {latency}; "
                             "is the unit right?")
    if kind == "first_order_lag":
        return FirstOrderLag(_per_joint(table, "time_constant", "time", n, 10.0, kind), latency)
    need = "" if kind == "computed_torque" else kind
    kp = _per_joint(table, "kp", units[0], n, 1e8, need)
    kd = _per_joint(table, "kd", units[1], n, 1e6, need)
    if kind == "computed_torque":
        base = default_controller(n)
        return ComputedTorque(base.kp if kp is None else kp, base.kd if kd is None else kd,
                              latency)  # fmt: skip
    flags = {k: table.get(k, k == "gravity_compensation")
             for k in ("gravity_compensation", "feed_forward")}
    for k, v in flags.items():
        if not isinstance(v, bool):
            raise RobotFileError(f"controller.{k}: expected true or false, got {v!r}")
    return Servo(kp, kd, latency=latency, **flags)


def _data_path(text: str, key: str, share: Path | None, base: Path) -> Path:
    path = Path(text).expanduser()
    if not path.is_absolute():
        path = (share / path) if share is not None and not text.startswith(".") else base / path
    if not path.is_file():
        raise RobotFileError(f"{key}: file {str(path)!r} does not exist")
    return path


def read_robot_file(name_or_path: str | os.PathLike = "baxter", arm: str | None = None
                    ) -> RobotSpec:
    """Parse and check a robot file; ``arm=None`` picks the file's ``default_arm``."""
    path = find_robot_file(name_or_path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(f"{path}: not valid TOML: {exc}") from None
    _check_keys(doc, _TOP_KEYS, "")
    arms = doc.get("arms")
    if not isinstance(arms, dict) or not arms:
        raise RobotFileError("missing field 'arms' (one table [arms.<name>] per arm)")
    default_arm = doc.get("default_arm", next(iter(arms)))
    chosen = default_arm if arm is None else arm
    if chosen not in arms:
        raise RobotFileError(f"arm {chosen!r} is not in {path.name}; arms: {sorted(arms)}")
    share = None
    package = doc.get("package")
    if package is not None:
        try:
            share = Path(str(metadata.distribution(package).locate_file("cmeel.prefix/share")))
        except metadata.PackageNotFoundError:
            raise RobotFileError(f"package: distribution {package!r} is not installed") from None
    urdf = _data_path(_string(doc, "urdf", ""), "urdf", share, path.parent)
    srdf = (_data_path(_string(doc, "srdf", ""), "srdf", share, path.parent)
            if "srdf" in doc else None)
    gravity = (_vector(doc, "gravity", "", "acceleration", 3) if "gravity" in doc
               else np.array([0.0, 0.0, -9.81]))
    locked_table = doc.get("locked", {})
    _check_keys(locked_table, set(locked_table), "locked")
    locked = {}
    for joint, value in locked_table.items():
        m = _QUANTITY.match(value) if isinstance(value, str) else None
        kind = _UNITS.get(m.group(2), ("angle", 1.0))[0] if m else "angle"
        kind = kind if kind in ("angle", "length") else "angle"   # rad or m (prismatic)
        locked[joint] = float(_quantity(value, f"locked.{joint}", kind))
    specs = {a: _arm(a, t) for a, t in arms.items()}
    return RobotSpec(
        name=str(doc.get("name", path.parent.name)), source=path, urdf=urdf, srdf=srdf,
        package_dirs=(str(share),) if share is not None else (str(path.parent),),
        gravity=gravity, locked=locked, arm=specs[chosen],
        other_arms=tuple(s for a, s in specs.items() if a != chosen),
        controller=_controller(doc.get("controller"), len(specs[chosen].joints)))
