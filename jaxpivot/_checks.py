"""Checks of counts, seeds and budgets at the library's public boundary (every layer may import
this module; it imports only numpy and ``jaxpivot.errors``).

Each check returns the value converted (an int, a bool) or raises InvalidInputError naming the
argument, the value and what is allowed. The bounds keep a typo (``n_samples=10**12``) from
becoming a hang or an out-of-memory crash: what lies beyond them gains nothing.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from jaxpivot.errors import InvalidInputError

__all__ = ["MAX_DRAWS", "flag", "integer", "positive", "seed"]

MAX_DRAWS = 1_000_000
"""Monte Carlo draws of one estimate, at most: a success rate's standard error is at most
0.05 % there (sqrt(0.25 / 1e6)); ``simulate``'s runs, a robust choice's draws."""


def integer(name: str, value, lo: int, hi: int | None = None, *, none: bool = False):
    """``value`` as an int in [lo, hi] (numpy integers too; no bool, no float; None passes
    with ``none``)."""
    if value is None and none:
        return None
    if (isinstance(value, bool) or not isinstance(value, numbers.Integral)
            or value < lo or (hi is not None and value > hi)):  # fmt: skip
        allowed = f"an integer in [{lo}, {hi}]" if hi is not None else f"an integer >= {lo}"
        raise InvalidInputError(f"{name} must be {allowed}, got {value!r}")
    return int(value)


def positive(name: str, value, allowed: str = "finite and > 0", *, zero: bool = False) -> float:
    """``value`` as a float, finite and > 0 (>= 0 with ``zero``); no bool, no string. The
    message reads "{name} must be {allowed}, got {value!r}"."""
    ok = not isinstance(value, bool) and isinstance(value, numbers.Real) and (
        0.0 <= value < math.inf if zero else 0.0 < value < math.inf)  # fmt: skip
    if not ok:
        raise InvalidInputError(f"{name} must be {allowed}, got {value!r}")
    return float(value)


def seed(name: str, value, lo: int | None = 0) -> int:
    """A random seed: an integer >= ``lo`` (numpy's generators take none below 0, OMPL ignores
    0, so the planner asks for >= 1; None: any integer, for a seed taken modulo 2**64)."""
    if lo is None:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise InvalidInputError(f"{name} must be an integer, got {value!r}")
        return int(value)
    return integer(name, value, lo)


def flag(name: str, value) -> bool:
    """``value`` as a bool (a numpy bool too; no 0/1, no string)."""
    if not isinstance(value, bool | np.bool_):
        raise InvalidInputError(f"{name} must be True or False, got {value!r}")
    return bool(value)
