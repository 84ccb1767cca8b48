"""Checked values for the planner's option records (:mod:`jaxpivot.task.options`).

Each check returns the value converted (an int, a float, a pair of floats, a dict) or raises
InvalidInputError naming the field (``name``), the value and what is allowed; :func:`plain`
writes a value in JSON's terms.
"""

from __future__ import annotations

import enum
import math
import numbers
from collections.abc import Mapping

import numpy as np

from jaxpivot._checks import flag, integer  # noqa: F401  (the records' checks of these kinds)
from jaxpivot.errors import InvalidInputError


def fail(name: str, value, allowed: str):
    """Raise InvalidInputError: ``name`` must be ``allowed``, got ``value``."""
    raise InvalidInputError(f"{name} must be {allowed}, got {value!r}")




def real(name: str, value, lo: float, hi: float, *, open_lo: bool = False,
         none: bool = False, unit: str = "", span: str | None = None):  # fmt: skip
    """``value`` as a float in [lo, hi] (``(lo, hi]`` with ``open_lo``; NaN, a bool or a
    non-number fail; None passes with ``none``); the message shows ``span`` (default the
    bounds) and ``unit``."""
    if value is None and none:
        return None
    try:
        v = math.nan if isinstance(value, bool) else float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (lo < v <= hi if open_lo else lo <= v <= hi):
        if span is None:
            top = "inf)" if math.isinf(hi) else f"{hi:g}]"
            span = f"{'(' if open_lo else '['}{lo:g}, {top}"
        raise InvalidInputError(f"{name} must lie in {span}{' ' + unit if unit else ''}"
                                f"{' or be None' if none else ''}, got {value!r}")
    return v


def pair(name: str, value, ok, allowed: str):
    """(lo, hi) floats with ``ok(lo, hi)``; None passes."""
    if value is None:
        return None
    try:
        lo, hi = (float(x) for x in value)
    except (TypeError, ValueError):
        fail(name, value, allowed)
    if not ok(lo, hi):
        fail(name, value, allowed)
    return (lo, hi)


def positives(name: str, value, unit: str):
    """``value`` (a number or a sequence of them) as a non-empty tuple of finite floats > 0;
    None passes."""
    if value is None:
        return None
    try:
        vals = tuple(float(x) for x in np.atleast_1d(np.asarray(value, dtype=float)))
    except (TypeError, ValueError):
        vals = (math.nan,)
    if not vals or not all(0.0 < x < math.inf for x in vals):
        fail(name, value, f"numbers > 0 {unit}")
    return vals


def extra_keywords(name: str, value, allowed: tuple[str, ...] | None,
                   typed: tuple[str, ...]) -> dict:
    """A passthrough dict of keywords: str keys, not a typed field's name, in ``allowed``."""
    if not isinstance(value, Mapping):
        fail(name, value, "a mapping of keyword names to values")
    for k in value:
        if not isinstance(k, str) or k in typed:
            fail(name, value, f"keywords other than the typed fields {list(typed)} "
                 f"(key {k!r})")  # fmt: skip
        if allowed is not None and k not in allowed:
            fail(name, value, f"keywords among {list(allowed)} (key {k!r})")
    return dict(value)


def plain(v):
    """A value in JSON's terms: enums by their value, records (anything with ``to_dict``:
    options, a NoiseModel) as dicts, tuples and arrays as lists, numpy scalars as Python's;
    what JSON cannot hold is written as its ``repr``."""
    if isinstance(v, enum.Enum):
        return v.value
    if v is None or isinstance(v, str | bool):
        return v
    if hasattr(v, "to_dict"):
        return plain(v.to_dict())
    if isinstance(v, Mapping):
        return {str(k): plain(x) for k, x in v.items()}
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, numbers.Integral):
        return int(v)
    if isinstance(v, numbers.Real):
        return float(v)
    if isinstance(v, np.ndarray):
        return plain(v.tolist())
    if isinstance(v, tuple | list):
        return [plain(x) for x in v]
    return repr(v)
