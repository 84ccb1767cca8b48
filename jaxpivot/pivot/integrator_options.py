"""The adaptive integrator's settings (``rtol``, ``atol``, ``max_steps``, ``h_max``), checked
where a caller gives them: :func:`jaxpivot.pivot.dynamics.swing` and ``rest_angle``, the stop
model's final swing (:func:`jaxpivot.pivot.stop.stop_swing`) and sweeps. A NaN tolerance or a
step budget of 10^12 would otherwise run (a silent wrong answer, a hang or an out-of-memory
trace buffer)."""

from __future__ import annotations

import math
import numbers

import jaxpivot._checks as _checks
from jaxpivot.errors import InvalidInputError

__all__ = ["MAX_STEPS", "integrator_options"]

MAX_STEPS = 1_000_000
"""Integrator steps of one swing, at most (a swing to rest takes tens to a few thousand)."""


def _tolerance(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 < value < 1.0:
        raise InvalidInputError(f"{name} must be a tolerance in (0, 1), got {value!r}")
    return float(value)


def integrator_options(rtol, atol, max_steps, h_max=math.inf) -> dict:
    """The checked settings as a dict (floats, an int): ``rtol`` and ``atol`` in (0, 1) (rad,
    rad/s), ``max_steps`` an integer in [1, MAX_STEPS], ``h_max`` (s) > 0, inf for none.
    Raises InvalidInputError naming the setting."""
    h = math.nan if isinstance(h_max, bool) or not isinstance(h_max, numbers.Real) else h_max
    if not h > 0.0:
        raise InvalidInputError(f"h_max must be a step bound > 0 s (inf: none), got {h_max!r}")
    return {"rtol": _tolerance("rtol", rtol), "atol": _tolerance("atol", atol),
            "max_steps": _checks.integer("max_steps", max_steps, 1, MAX_STEPS),
            "h_max": float(h)}  # fmt: skip
