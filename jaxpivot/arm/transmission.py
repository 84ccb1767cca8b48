"""Velocity transmission from the gripper to the grasped object (paper §III-B, §V-A, eqs. 1, 6-10).

Pure numpy functions of the rotation-plane frame's rotation ``R`` (3×3, columns = the plane's x,
y, z axes expressed in the world/base frame; plane z = finger-closing axis). Angles in rad,
velocities in m/s, gravity in m/s².

Conventions (other modules rely on them):

* θ is measured in the plane from plane x, counter-clockwise about plane z.
* Eq. 1, ``J θ̈ = m g_p r sin(θ + α) + τ_f``: with β the direction angle of gravity's in-plane
  component in the plane frame, ``β = atan2(g·ŷ, g·x̂)``, the gravity torque on a centre of mass
  at angle θ is ``m r g_p sin(β − θ) = m r g_p sin(θ + α)`` with **α = π − β** wrapped to (−π, π].
  The frictionless rest angle is θ = π − α = β (the COM hangs along gravity).
  Example: gravity along −ŷ_plane (vertical plane, θ = 0 horizontal) → g_p = 9.81, α = −π/2.
* ``r̂⊥ = R @ (−sin θ, cos θ, 0)``: the direction the COM moves for θ̇ > 0.
* Eq. 6: ``ω0 = (v_p · r̂⊥) / r``, v the pivot point's velocity as the arm stops.
"""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.angles import wrap_angle  # noqa: F401  (also imported from here)
from jaxpivot.errors import InvalidInputError

G_WORLD = (0.0, 0.0, -9.81)
_EPS = 1e-12


def _rotation(R) -> np.ndarray:
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InvalidInputError(f"R must be a finite 3x3 rotation matrix, got shape {R.shape}")
    err = np.abs(R.T @ R - np.eye(3)).max()
    if err > 1e-6 or np.linalg.det(R) < 0:
        raise InvalidInputError(f"R must be a rotation (R^T R = I, det +1); "
                                f"|R^T R - I| = {err:.2e}, det = {np.linalg.det(R):.6f}")
    return R


def _vec3(v, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InvalidInputError(f"{name} must be a finite 3-vector, got {v!r}")
    return v


def _finite(x, name: str) -> float:
    x = float(x)
    if not math.isfinite(x):
        raise InvalidInputError(f"{name} must be finite, got {x}")
    return x


def _radius(r) -> float:
    r = _finite(r, "r")
    if r <= 0:
        raise InvalidInputError(f"r (pivot to centre of mass, m) must be > 0, got {r}")
    return r


def gravity_in_plane(R, g_world=G_WORLD) -> tuple[float, float]:
    """In-plane gravity magnitude g_p (m/s², ≥ 0) and the eq.-1 angle α (rad, in (−π, π]).

    ``R``: plane rotation in the world frame (3, 3); ``g_world``: gravity in the world (3,).
    α = π − atan2(g·ŷ, g·x̂). Where the plane is horizontal (g_p < 1e-12) α is returned as 0.

    >>> gravity_in_plane(np.array([[1., 0, 0], [0, 0, -1], [0, 1, 0]]))  # plane y = world z
    (9.81, -1.5707963267948966)
    """
    R = _rotation(R)
    g = R.T @ _vec3(g_world, "g_world")
    g_p = math.hypot(g[0], g[1])
    if g_p < _EPS:
        return 0.0, 0.0
    return g_p, wrap_angle(math.pi - math.atan2(g[1], g[0]))


def r_perp_world(R, theta) -> np.ndarray:
    """Unit vector r̂⊥ (world frame, (3,)) along which the COM at angle θ moves for θ̇ > 0."""
    R = _rotation(R)
    t = _finite(theta, "theta")
    return R @ np.array([-math.sin(t), math.cos(t), 0.0])


def planar_projection(v, R) -> tuple[np.ndarray, float]:
    """Eq. 9: ṽ_e = (x, y) components of ``v`` (world (3,)) in the plane frame, and ‖ṽ_e‖.

    The planar direction is v̂_p = ṽ_e / ‖ṽ_e‖ (undefined when the norm is 0). For a unit
    direction ``v`` the norm is the factor that eq. 10 divides by.
    """
    R = _rotation(R)
    v_e = R.T @ _vec3(v, "v")
    tilde = v_e[:2].copy()
    return tilde, float(np.hypot(tilde[0], tilde[1]))


def cos_phi(v, R, theta) -> float:
    """cos φ, φ the angle between the planar velocity v_p and r̂⊥ (eq. 7).

    Raises InvalidInputError when ``v`` has no in-plane component.
    """
    tilde, norm = planar_projection(v, R)
    if norm < _EPS:
        raise InvalidInputError(f"v = {np.asarray(v).tolist()} has no component in the rotation "
                                "plane (it is along the finger-closing axis)")
    t = _finite(theta, "theta")
    return float((tilde[0] * -math.sin(t) + tilde[1] * math.cos(t)) / norm)


def omega_from_velocity(v, R, theta, r) -> float:
    """Eq. 6: initial object angular velocity ω0 = (v_p · r̂⊥)/r in rad/s.

    ``v``: pivot-point velocity (m/s, world (3,)) when the arm stops; ``r``: pivot→COM (m).
    """
    return float(_vec3(v, "v") @ r_perp_world(R, theta)) / _radius(r)


def planar_speed_for_omega(omega0, cos_phi, r) -> float:
    """Eq. 8: in-plane speed v_p* = r ω0 / cos φ (m/s, ≥ 0) that gives ω0 (rad/s).

    Raises InvalidInputError when cos φ is 0 (or not in [−1, 1]) or its sign disagrees with ω0's.
    """
    w, c, r = _finite(omega0, "omega0"), _finite(cos_phi, "cos_phi"), _radius(r)
    if abs(c) > 1.0 + 1e-9:
        raise InvalidInputError(f"cos_phi must lie in [-1, 1], got {c}")
    if w == 0.0:
        return 0.0
    if abs(c) < _EPS or np.sign(c) != np.sign(w):
        raise InvalidInputError(f"cos_phi = {c:.4g} cannot produce omega0 = {w:.4g} rad/s: the "
                                "motion direction must have cos_phi of the same sign as omega0")
    return r * w / c


def end_velocity(direction, R, theta, r, omega0) -> np.ndarray:
    """Eq. 10: the end velocity v* (m/s, world (3,)) along ``direction`` that gives ω0.

    ``direction``: the path's final motion direction (world (3,), any non-zero length);
    ``theta``: object angle (rad); ``r``: pivot→COM (m); ``omega0``: wanted ω0 (rad/s).
    v* = (v_p*/‖ṽ_e‖) v̂ with v_p* from eq. 8. Raises InvalidInputError when the direction has no
    in-plane component or cos φ has the wrong sign for the requested rotation.

    >>> R = np.array([[1., 0, 0], [0, 0, -1], [0, 1, 0]])
    >>> end_velocity([0, 0, 1], R, 0.0, 0.084, 2.0)   # up = +y_plane = r_perp at theta 0
    array([0.   , 0.   , 0.168])
    """
    d = _vec3(direction, "direction")
    n = float(np.linalg.norm(d))
    if n < _EPS:
        raise InvalidInputError(f"direction must be non-zero, got {d.tolist()}")
    d_hat = d / n
    _, norm = planar_projection(d_hat, R)
    c = cos_phi(d_hat, R, theta)
    return planar_speed_for_omega(omega0, c, r) / norm * d_hat


def direction_acceptable(cos_phi, omega_sign, cos_range=(0.5, 1.0)) -> bool:
    """True when lo ≤ |cos φ| ≤ hi and sign(cos φ) = sign(omega_sign) (the paper's §VI-A test).

    ``omega_sign``: the desired rotation direction (any non-zero number; its sign is used).
    """
    c, s = _finite(cos_phi, "cos_phi"), _finite(omega_sign, "omega_sign")
    lo, hi = (_finite(x, "cos_range") for x in cos_range)
    if not 0.0 <= lo <= hi <= 1.0:
        raise InvalidInputError(f"cos_range must satisfy 0 <= lo <= hi <= 1, got {cos_range}")
    if s == 0.0:
        raise InvalidInputError("omega_sign must be non-zero (the desired rotation direction)")
    return bool(lo <= abs(c) <= hi and c != 0.0 and np.sign(c) == np.sign(s))
