"""Object parameters for the pivot model (paper eqs. 1-4), as a frozen JAX pytree.

``ObjectParams`` holds the grasped object's inertia and the friction model. Every field may be a
Python float or an array (for sweeps and batched fitting); the model broadcasts them. Values
given as concrete numbers are checked at construction (positive, finite, ``d0 > 0``); traced
values (inside ``jit``/``vmap``) are not, so the pure core can be transformed freely.

Friction, with the finger distance ``d`` (m) and the normal force ``k (d0 - d)`` of eq. 4
folded into the lumped coefficient ``sigma_k = sigma * k`` (N/m) as the paper does (sec. VI-A):

* sliding (eq. 3): ``tau_f = -mu * omega - sigma_k * (d0 - d) * sign(omega)``
* sticking (eq. 2): ``|tau_s| <= sigma_k_static * (d0 - d)``; ``sigma_k_static=None`` means
  "equal to sigma_k" (the paper's single lumped coefficient).

``transmission`` (dimensionless, default 1) scales the commanded initial angular velocity before
the swing: ``omega_actual = transmission * omega0``. It models the velocity loss at the stop that
the paper folds into its friction estimate (sec. V-C) and can be fitted from trials.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import numpy as np

from jaxpivot.pivot._param_values import (
    PAPER_FINGER_DISTANCES,
    PAPER_OMEGA_MAX,
    PAPER_TOLERANCE,
    PAPER_VALUES,
    UNITS,
    check_value,
)

__all__ = ["PAPER_FINGER_DISTANCES", "PAPER_OMEGA_MAX", "PAPER_TOLERANCE", "PARAM_FIELDS",
           "PARAM_UNITS", "ObjectParams"]


def _field(name: str, *default: float | None) -> Any:
    """A field whose metadata holds its SI unit (``UNITS``); ``default`` if one is given."""
    kw = {"default": default[0]} if default else {}
    return dataclasses.field(metadata={"unit": UNITS[name]}, **kw)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ObjectParams:
    """Grasped object and friction parameters (SI units).

    Attributes:
        inertia: moment of inertia about the centre of mass, kg m^2.
        mass: kg.
        r: distance from the pivot point to the centre of mass, m.
        d0: finger distance at which the fingertips stop deforming (no normal force), m.
        mu: viscous friction coefficient, kg m^2 / s (N m s).
        sigma_k: dynamic Coulomb coefficient times fingertip stiffness, N/m; the sliding
            Coulomb torque is ``sigma_k * (d0 - d)`` in N m.
        sigma_k_static: static level, N/m; ``None`` means equal to ``sigma_k``.
        transmission: factor on the initial angular velocity (1 = lossless), dimensionless.
    """

    inertia: Any = _field("inertia")
    mass: Any = _field("mass")
    r: Any = _field("r")
    d0: Any = _field("d0")
    mu: Any = _field("mu")
    sigma_k: Any = _field("sigma_k")
    sigma_k_static: Any = _field("sigma_k_static", None)
    transmission: Any = _field("transmission", 1.0)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, jax.core.Tracer):
                check_value(f.name, value)  # the checks a scene file gets before JAX loads

    # -- derived quantities (work on floats and arrays alike) -------------------------------
    @property
    def total_inertia(self):
        """J = I + m r^2 about the pivot, kg m^2."""
        return self.inertia + self.mass * self.r**2

    @property
    def static_coefficient(self):
        """The static level sigma_k_static, or sigma_k where it is None, N/m."""
        return self.sigma_k if self.sigma_k_static is None else self.sigma_k_static

    def gravity_torque(self, g_p):
        """G = m g_p r, N m, for the in-plane gravity g_p in m/s^2."""
        return self.mass * g_p * self.r

    def coulomb_torque(self, d):
        """Sliding Coulomb torque C = sigma_k (d0 - d), N m, at finger distance d (m)."""
        return self.sigma_k * (self.d0 - d)

    def replace(self, **changes) -> ObjectParams:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (floats where possible), for JSON."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is not None and np.ndim(v) == 0:
                v = float(v)
            elif v is not None:
                v = np.asarray(v).tolist()
            out[f.name] = v
        return out

    @classmethod
    def paper(cls) -> ObjectParams:
        """The object of the paper's sec. VI-A (Cruciani & Smith)."""
        return cls(**PAPER_VALUES)

    def __repr__(self) -> str:
        def fmt(v):
            if v is None:
                return "None"
            if np.ndim(v) == 0 and not isinstance(v, jax.core.Tracer):
                return f"{float(v):.6g}"
            return f"array{tuple(np.shape(v))}"

        body = ", ".join(f"{f.name}={fmt(getattr(self, f.name))}" for f in dataclasses.fields(self))
        return f"ObjectParams({body})"


PARAM_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(ObjectParams))
"""The names of ``ObjectParams``' fields, in order: the one list of them (files, CLI, sweeps)."""

PARAM_UNITS: dict[str, str] = {f.name: f.metadata["unit"] for f in dataclasses.fields(ObjectParams)}
"""SI unit of each ``ObjectParams`` field (``"-"``: dimensionless), in field order."""
