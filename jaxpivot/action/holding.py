"""The holding limit: the loosest finger distance at which friction still holds the object.

At rest the object stays put while the torque of the field on it does not exceed static
friction (:mod:`jaxpivot.pivot.dynamics`): |G sin(theta + alpha)| <= max(C_s, C), with
G = m r g_p, C = sigma_k (d0 - d), C_s = sigma_k_static (d0 - d). Both frictions fall linearly
to zero at d0, so the condition holds exactly for

    d <= d_lim(theta) = d0 - |G sin(theta + alpha)| / max(sigma_k_static, sigma_k),

the **holding limit** at the angle theta. A pivot meant to rest at theta_d must open the fingers
to at most d_lim(theta_d) (a finger error that loosens the grip past it lets the object slide
on); a finger distance is also bounded by what the gripper reaches (the robot file's
``gripper.d_range``). :func:`finger_range` joins the two into the interval the continuous
release search (:func:`jaxpivot.action.release.solve_release` with ``d_range``) explores.

Units: m, rad, m/s^2. In a :class:`~jaxpivot.pivot.forcing.Forcing` table the field is given in
plane coordinates, e = (e_x, e_y); its torque is m r (e_y cos theta - e_x sin theta), which is
G sin(theta + alpha) for e = g_p (-cos alpha, sin alpha).
"""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.errors import InvalidInputError, NotHeldError

__all__ = ["band_limit", "field_angles", "finger_range", "holding_limit", "holding_limit_in_field"]


def _friction_slope(params) -> float:
    """d(static friction)/d(d0 - d), N m per m: max(sigma_k_static, sigma_k)."""
    sk = float(np.asarray(params.sigma_k, float))
    sks = params.sigma_k_static
    return max(sk, float(np.asarray(sks, float))) if sks is not None else sk


def holding_limit(params, theta, g_p, alpha) -> np.ndarray:
    """The loosest finger distance (m) at which the object rests at ``theta`` (rad) in a field
    of in-plane magnitude ``g_p`` (m/s^2) at angle ``alpha`` (rad); arrays broadcast.

    d0 - |m r g_p sin(theta + alpha)| / max(sigma_k_static, sigma_k); at most d0, and below 0
    where no grip the fingers can close to holds the object there.
    """
    m, r = float(np.asarray(params.mass, float)), float(np.asarray(params.r, float))
    torque = m * r * np.asarray(g_p, float) * np.sin(np.asarray(theta, float) + np.asarray(alpha))
    return float(np.asarray(params.d0, float)) - np.abs(torque) / _friction_slope(params)


def field_angles(field) -> tuple[float, float]:
    """(g_p m/s^2, alpha rad) of a field given in plane coordinates, ``field`` = (e_x, e_y) in
    m/s^2 (e.g. a :class:`~jaxpivot.pivot.forcing.Forcing` table's gravity row at rest)."""
    e = np.asarray(field, float).reshape(2)
    g_p = float(np.hypot(e[0], e[1]))
    return g_p, (math.atan2(e[1], -e[0]) if g_p > 0 else 0.0)


def holding_limit_in_field(params, theta, field) -> float:
    """:func:`holding_limit` (m) at ``theta`` (rad) for a field in plane coordinates (e_x, e_y),
    m/s^2 (see :func:`field_angles`)."""
    return float(holding_limit(params, theta, *field_angles(field)))


def band_limit(params, theta_d, delta, g_p, alpha) -> float:
    """The loosest finger distance (m) at which the object can rest anywhere within ``delta``
    (rad) of ``theta_d`` (rad): the largest :func:`holding_limit` over that band, where
    |sin(theta + alpha)| is smallest (0 where the band contains gravity's balance line)."""
    lo, hi = theta_d + alpha - delta, theta_d + alpha + delta
    if math.floor(hi / math.pi) > math.floor(lo / math.pi) or lo % math.pi == 0.0:
        return float(holding_limit(params, -alpha, g_p, alpha))  # sin = 0: d0
    ends = np.array([theta_d - delta, theta_d + delta])
    return float(np.max(holding_limit(params, ends, g_p, alpha)))


def finger_range(params, gripper, limit: float) -> tuple[float, float]:
    """The finger distances (lo, hi), m, a continuous search may use: within the gripper's
    reach ``gripper`` = (tightest, widest) m and no looser than the holding limit ``limit``
    (m) nor d0.

    Raises InvalidInputError for a range that is not finite with 0 <= tightest < widest, and
    NotHeldError when the tightest grip is already past the holding limit (or d0): then no
    finger distance the gripper reaches holds the object at the wanted angle.
    """
    lo, hi = (float(v) for v in np.asarray(gripper, float).reshape(-1)[:2])
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise InvalidInputError(f"the gripper's finger range must be finite with 0 <= tightest "
                                f"< widest (m), got {tuple(gripper)!r}")  # fmt: skip
    d0 = float(np.asarray(params.d0, float))
    top = min(hi, float(limit), d0)
    if not lo < top:
        raise NotHeldError(f"the gripper's tightest grip {lo * 1e3:.2f} mm is not below the "
                           f"holding limit {min(float(limit), d0) * 1e3:.2f} mm (d0 = "
                           f"{d0 * 1e3:.2f} mm): no finger distance it reaches holds the object "
                           "at the wanted angle")  # fmt: skip
    return lo, top
