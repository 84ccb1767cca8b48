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
release search (:func:`jaxpivot.action.release.solve_release` with ``d_range``) explores,
:func:`range_grid` spreads its first distances over it, :func:`nearby` refines around the best
and :func:`loose_share` is the share of finger errors that loosen a grip past the limit.

Units: m, rad, m/s^2. In a :class:`~jaxpivot.pivot.forcing.Forcing` table the field is given in
plane coordinates, e = (e_x, e_y); its torque is m r (e_y cos theta - e_x sin theta), which is
G sin(theta + alpha) for e = g_p (-cos alpha, sin alpha).
"""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.errors import InvalidInputError, NotHeldError

__all__ = ["band_limit", "closed_top", "field_angles", "finger_range", "holding_limit",
           "holding_limit_in_field", "loose_share", "nearby", "range_grid"]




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


def range_grid(params, theta_d, delta, field, d_range, n_d: int, d_set=(), *,
               half_width: float = 0.0) -> tuple[np.ndarray, float]:
    """The continuous search's first finger distances, m: ``n_d`` from the gripper's tightest
    grip up to where the object can still rest within delta of theta_d in the field at rest
    ``field`` = (e_x, e_y), m/s^2 (:func:`band_limit`), spaced as
    1 - u^2 so that they crowd near that limit (where the landing depends most on d), joined
    by the values of ``d_set`` inside that range (so the search never misses what the set
    finds); and the holding limit at theta_d itself, m.

    With a uniform finger error of ``half_width`` m the range ends below d0 - half_width too
    (:func:`closed_top`) where that is above the tightest grip: no draw of the error then opens
    the fingers to d0, which drops the object, a miss no re-pivot can undo. That bound bites
    where theta_d lies near gravity's balance line, where friction need hold almost nothing and
    the band's limit is d0 itself."""
    if int(n_d) < 2:
        raise InvalidInputError(f"n_d must be >= 2 finger distances, got {n_d!r}")
    g_p, alpha = field_angles(field)
    limit = float(holding_limit(params, theta_d, g_p, alpha))
    lo, hi = finger_range(params, d_range, band_limit(params, theta_d, delta, g_p, alpha))
    hi = min(hi, float(np.asarray(params.d0, float)) - 1e-6)  # strictly held
    top = closed_top(params, half_width)
    if lo < top < hi:
        hi = top
    grid = hi - (hi - lo) * np.linspace(0.0, 1.0, int(n_d)) ** 2
    d_set = np.asarray(d_set, float).reshape(-1)
    inside = d_set[(d_set >= lo) & (d_set <= hi)]
    return np.unique(np.concatenate([grid, inside])), limit


def nearby(d_best: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Finer finger distances around the best coarse ones (m): +-h/4 and +-h/2, h the local
    spacing of the (sorted) coarse ``grid`` there, kept inside the grid's range."""
    gaps = np.diff(grid)
    i = np.clip(np.searchsorted(grid, d_best), 1, len(grid) - 1)
    h = np.maximum(gaps[i - 1], gaps[np.minimum(i, len(gaps) - 1)])
    near = (d_best[:, None] + h[:, None] * np.array([-0.5, -0.25, 0.25, 0.5])[None, :]).ravel()
    return np.unique(np.clip(near, grid[0], grid[-1]))


CLOSED_MARGIN = 1e-6  # m kept between the widest draw of the finger error and d0


def closed_top(params, half_width: float) -> float:
    """The widest finger distance (m) at which every draw of a uniform finger error in [-a, a]
    (a = ``half_width``, m) keeps the fingers closed on the object: d0 - a - CLOSED_MARGIN."""
    return float(np.asarray(params.d0, float)) - max(float(half_width), 0.0) - CLOSED_MARGIN


def loose_share(d, limit: float, half_width: float) -> np.ndarray:
    """Share of uniform finger errors in [-a, a] (a = ``half_width``, m) that put ``d`` (m)
    past ``limit`` (m): clip((d + a - limit) / 2a, 0, 1) (a step at a = 0)."""
    d = np.asarray(d, float)
    if half_width <= 0:
        return (d > limit).astype(float)
    return np.clip((d + half_width - limit) / (2 * half_width), 0.0, 1.0)
