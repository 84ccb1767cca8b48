"""The scene file's field readers: each checks one TOML value and names the file, the table and
the key when it is wrong.

:class:`TableSchema` lists a table's required and optional keys; :func:`check_keys` rejects an
unknown key (suggesting the intended one, and the ``_deg`` spelling for an angle) and a missing
one. :func:`number`, :func:`vector`, :func:`angle_from_deg` and :func:`angles_from_deg` read values,
the last two from degrees into radians, refusing values that look like radians and warning
about nonzero values below :data:`SMALL_DEG` (a :class:`~jaxpivot.errors.SceneWarning`).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.errors import SceneFileError, SceneWarning

SMALL_DEG = 1.0
"""deg: a ``_deg`` value whose nonzero entries are all smaller than this in magnitude draws a
:class:`~jaxpivot.errors.SceneWarning`. Angles a person types for a pivot are degrees to tens
of degrees (the paper's tolerance is 2.86 deg, its angles 6 to 90 deg, its poses whole or
tenths of degrees), so a nonzero value under 1 deg is most likely radians (1 rad = 57.3 deg):
``theta0_deg = 0.1047`` for 6 deg. A warning, not an error: such a value can be meant."""


@dataclasses.dataclass(frozen=True)
class TableSchema:
    """The keys a TOML table may hold: ``required`` ones and ``optional`` ones."""

    required: tuple[str, ...] = ()
    optional: tuple[str, ...] = ()

    @property
    def keys(self) -> tuple[str, ...]:
        return self.required + self.optional


@dataclasses.dataclass(frozen=True)
class SceneSource:
    """The file being read, for error messages: ``error(where, msg)`` makes the exception."""

    path: Path

    def error(self, where: str, msg: str) -> SceneFileError:
        return SceneFileError(f"{self.path}: [{where}] {msg}")


def check_keys(src: SceneSource, where: str, table: Any, schema: TableSchema) -> dict:
    """``table`` as a dict, after checking it holds only the schema's keys and all required."""
    if not isinstance(table, dict):
        raise src.error(where, f"must be a table, got {type(table).__name__} {table!r}")
    allowed = schema.keys
    for key in table:
        if key in allowed:
            continue
        hint = ""
        if key + "_deg" in allowed:
            hint = f" angles are given in degrees in the file: write '{key}_deg'"
        elif key.endswith("_rad") and key[:-4] + "_deg" in allowed:
            hint = f" angles are given in degrees in the file: write '{key[:-4]}_deg'"
        else:
            close = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.6)
            if close:
                hint = f" did you mean '{close[0]}'?"
        listed = ", ".join(sorted(allowed))
        raise src.error(where, f"unknown key '{key}'.{hint} (allowed: {listed})")
    for key in schema.required:
        if key not in table:
            raise src.error(where, f"missing required key '{key}'")
    return table


def number(src: SceneSource, where: str, key: str, value: Any, *, positive=False,
           nonneg=False) -> float:  # fmt: skip
    """A finite float (``positive``: > 0; ``nonneg``: >= 0)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise src.error(where, f"'{key}' must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise src.error(where, f"'{key}' must be finite, got {value!r}")
    if positive and v <= 0:
        raise src.error(where, f"'{key}' must be > 0, got {value!r}")
    if nonneg and v < 0:
        raise src.error(where, f"'{key}' must be >= 0, got {value!r}")
    return v


def vector(src: SceneSource, where: str, key: str, value: Any, n: int | None = None) -> np.ndarray:
    """A list of finite numbers (exactly ``n`` of them unless None), shape (n,)."""
    if not isinstance(value, list):
        raise src.error(where, f"'{key}' must be a list of numbers, got {value!r}")
    if n is not None and len(value) != n:
        raise src.error(where, f"'{key}' must have {n} entries, got {len(value)}: {value!r}")
    return np.array([number(src, where, key, v) for v in value], dtype=float)


_RADIAN_LIKE = [k * math.pi / 12 for k in range(1, 25)]


def looks_like_radians(values: np.ndarray) -> bool:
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


def _check_degrees(src: SceneSource, where: str, key: str, value: Any, arr: np.ndarray,
                   limit: float) -> None:  # fmt: skip
    if np.any(np.abs(arr) > limit):
        raise src.error(where, f"'{key}' = {value!r} is outside +-{limit:g} deg")
    if looks_like_radians(arr):
        raise src.error(
            where,
            f"'{key}' = {value!r} looks like radians; '_deg' keys take degrees "
            f"(write {np.degrees(arr).round(2).tolist()} if radians were meant)",
        )
    small = np.abs(arr[arr != 0])
    if small.size and np.all(small < SMALL_DEG):
        vector = np.ndim(value) > 0
        meant = np.degrees(arr).round(2).tolist() if vector else round(math.degrees(arr[0]), 2)
        what = f"has no entry of {SMALL_DEG:g} deg or more" if vector else \
            f"is a nonzero angle below {SMALL_DEG:g} deg"
        warnings.warn(f"{src.path}: [{where}] '{key}' = {value!r} {what}; '_deg' keys take "
                      f"degrees (write {meant} if radians were meant)", SceneWarning,
                      stacklevel=_outside_the_scene_reader())  # fmt: skip


def _outside_the_scene_reader() -> int:
    """The ``stacklevel`` for a warning issued by the caller that names the first frame
    outside the scene reader's modules (the user's ``load_scene`` call)."""
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_globals.get("__name__", "").startswith(
            ("jaxpivot.task.scene", "jaxpivot.task._scene")):  # fmt: skip
        frame, level = frame.f_back, level + 1
    return level


def angle_from_deg(src: SceneSource, where: str, key: str, value: Any,
                   limit: float = 360.0) -> float:  # fmt: skip
    """Read a scalar in degrees and return radians."""
    v = number(src, where, key, value)
    _check_degrees(src, where, key, value, np.array([v]), limit)
    return math.radians(v)


def angles_from_deg(src: SceneSource, where: str, key: str, value: Any, n: int | None = None,
                    limit: float = 360.0) -> np.ndarray:  # fmt: skip
    """Read a list of n degree values and return radians, shape (n,)."""
    arr = vector(src, where, key, value, n)
    _check_degrees(src, where, key, value, arr, limit)
    return np.radians(arr)

