"""The object parameters' names, the paper's values and the checks of a value, without JAX.

:class:`jaxpivot.pivot.params.ObjectParams` is a JAX pytree, so its module imports JAX (a second
or more). A scene file is read and checked with what is here, so that a bad file is reported
before JAX is imported (``jaxpivot.task.scene``); ``ObjectParams`` runs the same checks on the
values it is given, so the two cannot disagree.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from jaxpivot.errors import InvalidInputError

FIELDS: tuple[str, ...] = ("inertia", "mass", "r", "d0", "mu", "sigma_k", "sigma_k_static",
                           "transmission")  # fmt: skip
"""The fields of ``ObjectParams``, in its order (a test checks the two agree)."""

FRICTION: tuple[str, ...] = ("mu", "sigma_k", "sigma_k_static", "transmission")
"""The fields a friction fit may estimate (the others are the measured body: I, m, r, d0)."""

UNITS: dict[str, str] = {"inertia": "kg m^2", "mass": "kg", "r": "m", "d0": "m",
                         "mu": "N m s", "sigma_k": "N/m", "sigma_k_static": "N/m",
                         "transmission": "-"}  # fmt: skip
"""SI unit of each field (``"-"``: dimensionless): ``ObjectParams``' field metadata."""

PAPER_VALUES: dict[str, float] = {"inertia": 0.000057248, "mass": 0.024, "r": 0.084,
                                  "d0": 0.0189, "mu": 0.00568, "sigma_k": 11.976}  # fmt: skip
"""The object of the paper's sec. VI-A (Cruciani & Smith), SI units; the other fields take
their defaults (``sigma_k_static`` None: equal to ``sigma_k``; ``transmission`` 1)."""

PAPER_FINGER_DISTANCES = (0.0171, 0.0175, 0.0179, 0.0183, 0.0187)
"""The paper's finger distance set, m (sec. VI-A: 0.0171 to 0.0187 in steps of 0.0004)."""

PAPER_OMEGA_MAX = 21.0
"""The paper's largest initial angular velocity, rad/s (sec. VI-A)."""

PAPER_TOLERANCE = 0.05
"""The paper's success tolerance delta, rad (+-2.86 deg)."""


def check_value(name: str, value: Any) -> None:
    """Raise :class:`InvalidInputError` unless ``value`` (a number or array) is a valid
    ``ObjectParams.<name>``: finite, and > 0 (``mu``: >= 0). None and abstract JAX values
    (a shape and a dtype, no numbers) pass unchecked; anything else that is not numbers (a
    string, say) is refused."""
    if value is None:
        return
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        if hasattr(value, "shape") and hasattr(value, "dtype"):
            return  # an abstract value (e.g. jax.ShapeDtypeStruct)
        raise InvalidInputError(f"ObjectParams.{name} must be a number or an array of numbers "
                                f"(SI units), got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"ObjectParams.{name} must be finite, got {value!r}")
    allowed = ">= 0" if name == "mu" else "> 0"
    if not np.all(arr >= 0 if name == "mu" else arr > 0):
        raise InvalidInputError(f"ObjectParams.{name} must be {allowed} (SI units), got {value!r}")


def check_values(values: dict[str, Any]) -> dict[str, Any]:
    """Check a whole set of field values (names from :data:`FIELDS`; unknown names and the
    missing required ones are an :class:`InvalidInputError`, as ``ObjectParams(**values)``
    would raise); returns ``values``."""
    unknown = sorted(set(values) - set(FIELDS))
    if unknown:
        raise InvalidInputError(f"unknown object parameter(s) {unknown}; known: {list(FIELDS)}")
    missing = [k for k in FIELDS[:6] if k not in values]
    if missing:
        raise InvalidInputError(f"missing object parameter(s) {missing}")
    for name, value in values.items():
        check_value(name, value)
    return values
