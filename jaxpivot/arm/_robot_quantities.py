"""The typed values of a robot file (:mod:`jaxpivot.arm.robot_file`): quantities with units,
vectors, strings, and the checks of a table's keys.

A number is read in the key's SI unit (rad, rad/s, rad/s², m, N m, s). A quantity may also be
written with its unit, as a string ``"90 deg"``, a list of numbers/strings, or a table
``{ value = [...], unit = "deg/s^2" }``; ``_UNITS`` names the units of each kind. Every reader
raises :class:`~jaxpivot.errors.RobotFileError` naming the key (``prefix.key``) and what is
allowed.
"""

from __future__ import annotations

import math
import re

import numpy as np

from jaxpivot.errors import RobotFileError

# unit name -> (kind, factor to SI)
_UNITS: dict[str, tuple[str, float]] = {
    "rad": ("angle", 1.0),
    "deg": ("angle", math.pi / 180.0),
    "rad/s": ("angular_velocity", 1.0),
    "deg/s": ("angular_velocity", math.pi / 180.0),
    "rad/s^2": ("angular_acceleration", 1.0),
    "deg/s^2": ("angular_acceleration", math.pi / 180.0),
    "m": ("length", 1.0),
    "cm": ("length", 0.01),
    "mm": ("length", 0.001),
    "m/s^2": ("acceleration", 1.0),
    "Nm": ("torque", 1.0),
    "N*m": ("torque", 1.0),
    "s": ("time", 1.0),
    "ms": ("time", 0.001),
    "1": ("dimensionless", 1.0),
    "Nm/rad": ("stiffness", 1.0),
    "Nm*s/rad": ("damping", 1.0),
    "1/s": ("rate", 1.0),
    "1/s^2": ("rate_squared", 1.0),
}
_QUANTITY = re.compile(r"^\s*([-+0-9.eE]+)\s*([A-Za-z/^*0-9]+)\s*$")


def _quantity(value, key: str, kind: str) -> np.ndarray:
    """Read a number, a ``"<number> <unit>"`` string, a list of either, or {value, unit}."""
    if isinstance(value, dict):
        extra = set(value) - {"value", "unit"}
        if extra or "value" not in value or "unit" not in value:
            raise RobotFileError(f"{key}: a quantity table needs exactly 'value' and 'unit', "
                                 f"got keys {sorted(value)}")
        factor = _unit_factor(value["unit"], key, kind)
        return _quantity(value["value"], key, kind) * factor
    if isinstance(value, list):
        return np.array([float(_quantity(v, f"{key}[{i}]", kind)) for i, v in enumerate(value)],
                        dtype=np.float64)
    if isinstance(value, bool):
        raise RobotFileError(f"{key}: expected a number, got {value!r}")
    if isinstance(value, int | float):
        return np.float64(value)
    if isinstance(value, str):
        m = _QUANTITY.match(value)
        if m is None:
            raise RobotFileError(f"{key}: cannot read quantity {value!r} (write e.g. '90 deg')")
        try:
            number = float(m.group(1))
        except ValueError:
            raise RobotFileError(f"{key}: cannot read number in {value!r}") from None
        return np.float64(number * _unit_factor(m.group(2), key, kind))
    raise RobotFileError(f"{key}: expected a quantity, got {type(value).__name__} {value!r}")


def _unit_factor(unit, key: str, kind: str) -> float:
    if unit not in _UNITS:
        raise RobotFileError(f"{key}: unknown unit {unit!r}; known units: {sorted(_UNITS)}")
    unit_kind, factor = _UNITS[unit]
    if unit_kind != kind:
        allowed = sorted(u for u, (k, _) in _UNITS.items() if k == kind)
        raise RobotFileError(f"{key}: unit {unit!r} is a {unit_kind}, expected a {kind} "
                             f"(one of {allowed})")
    return factor


def _vector(table: dict, key: str, prefix: str, kind: str, n: int | None,
            required: bool = True) -> np.ndarray | None:
    full = f"{prefix}.{key}"
    if key not in table:
        if required:
            raise RobotFileError(f"missing field {full!r}")
        return None
    arr = np.atleast_1d(_quantity(table[key], full, kind)).astype(np.float64)
    if n is not None and arr.shape != (n,):
        raise RobotFileError(f"{full}: expected {n} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise RobotFileError(f"{full}: values must be finite, got {arr.tolist()}")
    return arr


def _strings(table: dict, key: str, prefix: str, required: bool = True) -> tuple[str, ...]:
    full = f"{prefix}.{key}"
    if key not in table:
        if required:
            raise RobotFileError(f"missing field {full!r}")
        return ()
    value = table[key]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise RobotFileError(f"{full}: expected a list of strings, got {value!r}")
    return tuple(value)


def _string(table: dict, key: str, prefix: str) -> str:
    full = f"{prefix}.{key}" if prefix else key
    if key not in table:
        raise RobotFileError(f"missing field {full!r}")
    if not isinstance(table[key], str):
        raise RobotFileError(f"{full}: expected a string, got {table[key]!r}")
    return table[key]


def _check_keys(table, allowed: set[str], prefix: str) -> None:
    if not isinstance(table, dict):
        raise RobotFileError(f"{prefix}: expected a table, got {table!r}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        where = f"{prefix}." if prefix else ""
        raise RobotFileError(f"unknown key {where}{unknown[0]!r} (allowed: {sorted(allowed)})")


def _positive(arr: np.ndarray, key: str, upper_bound: float) -> None:
    if np.any(arr <= 0) or np.any(arr > upper_bound):
        raise RobotFileError(f"{key}: values must lie in (0, {upper_bound}] (SI units), got "
                             f"{arr.tolist()}; is the unit right?")
