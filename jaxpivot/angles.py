"""Angle helpers shared by both sides of the package (ground floor: the standard library only)."""

from __future__ import annotations

import math

__all__ = ["wrap_angle"]


def wrap_angle(a: float) -> float:
    """The angle ``a`` (rad) wrapped to (-pi, pi]: ``-pi`` maps to ``+pi``.

    Example:
        >>> wrap_angle(-math.pi) == math.pi, wrap_angle(2 * math.pi + 0.25)
        (True, 0.25)
    """
    w = math.remainder(float(a), 2.0 * math.pi)
    return math.pi if w == -math.pi else w
