"""The statics of the pivot: the friction coefficients of a grip, where the object can rest,
and whether the fingers hold it at all (paper eqs. 1-4, no motion).

With J = I + m r^2, G = m g_p r, C = sigma_k (d0 - d) and C_s = sigma_k_static (d0 - d), an
object at rest stays put while |G sin(theta + alpha)| <= max(C_s, C). Angles in rad, torques
in N m, the finger distance d in m. Used by :mod:`jaxpivot.pivot.dynamics` (the swing) and
:mod:`jaxpivot.pivot.stop` (the stop in the moving gripper); numpy and JAX inputs alike.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxpivot.errors import InvalidInputError, NotHeldError
from jaxpivot.pivot.params import ObjectParams

__all__ = ["check_held", "coefficients", "rest_band", "static_equilibrium"]


def coefficients(params: ObjectParams, d, g_p):
    """(J kg m^2, G N m, C N m, max(C_s, C) N m, mu N m s) of the grip at finger distance d
    (m) in the in-plane gravity g_p (m/s^2), broadcast like their inputs."""
    J = params.total_inertia
    G = params.gravity_torque(g_p)
    C = params.coulomb_torque(d)
    Cs = params.static_coefficient * (params.d0 - d)
    return J, G, C, jnp.maximum(Cs, C), params.mu


def check_held(params, d) -> None:
    """NotHeldError where a concrete finger distance ``d`` (m) is not below ``params.d0`` (the
    object is not held), InvalidInputError where it is negative."""
    d0 = np.asarray(params.d0)
    if np.any(d >= d0):
        raise NotHeldError(
            f"finger distance d={d!r} m is not below d0={d0!r} m: the fingers exert no "
            "normal force and the object is not held; allowed 0 <= d < d0"
        )
    if np.any(d < 0):
        raise InvalidInputError(f"finger distance d must be >= 0 m, got {d!r}")


def static_equilibrium(alpha, theta_ref=0.0):
    """Frictionless stable rest angle pi - alpha (rad), shifted by 2 pi k nearest theta_ref."""
    alpha = np.asarray(alpha, dtype=float)
    base = np.pi - alpha
    return base + 2 * np.pi * np.round((np.asarray(theta_ref) - base) / (2 * np.pi))


def rest_band(params: ObjectParams, d, g_p, alpha, theta_ref=0.0):
    """Angles (lo, hi) in rad where the object can rest: |G sin(theta + alpha)| <= max(C_s, C).

    The band is centred on the frictionless equilibrium nearest ``theta_ref``; where friction
    alone can hold the object at every angle, returns (-inf, inf).
    """
    J, G, C, Cthr, _ = coefficients(params, np.asarray(d, float), np.asarray(g_p, float))
    G = np.abs(np.asarray(G, float))
    Cthr = np.asarray(Cthr, float)
    centre = static_equilibrium(alpha, theta_ref)
    with np.errstate(divide="ignore", invalid="ignore"):
        half = np.where(Cthr >= G, np.inf, np.arcsin(np.clip(Cthr / np.where(G > 0, G, 1), 0, 1)))
    return centre - half, centre + half
