"""The moving gripper's forcing of the pivoting object: a sampled table and the plane torque.

Frame and angle. The *plane frame* has its origin at the pivot point P, z along the
finger-closing (hinge) axis and x at theta = 0; it translates and turns with the gripper, whose
angular velocity is Omega (world derivative Omega'). theta is the object's angle relative to the
gripper, counter-clockwise about z; its centre of mass sits at rho = r (cos theta, sin theta, 0)
in plane coordinates. All vectors below are in plane coordinates.

Derivation (torque balance about the moving point P, along z). With the object's central
inertia isotropic (I about every axis, as in the paper and the MuJoCo replay) and its angular
velocity w = Omega + theta' z, the angular momentum about P in P's translating frame is
L = I w + m (r^2 w - rho (rho . w)). For a moving reference point,
dL/dt = tau_P - m rho x a_P, a_P the classical acceleration of P. Since rho . z = 0,
z . L = (I + m r^2)(Omega_z + theta') = J (Omega_z + theta'). The axis z turns with the gripper,
z' = Omega x z, so z . dL/dt = d(z . L)/dt - (Omega x z) . L, and d(Omega_z)/dt = z . Omega'
(the term Omega . (Omega x z) vanishes). With (Omega x z) . w = 0,
(Omega x z) . L = -m ((Omega x z) . rho)(rho . Omega) = -m r^2 (Omega_y c - Omega_x s)
(Omega_x c + Omega_y s), where c = cos theta, s = sin theta. Gravity acts at the centre of
mass, z . (rho x m g); the friction of the hinge adds tau_f. Together, with the effective field
e = g - a_P (plane coordinates, the table's ``gravity - accel``):

    J (theta'' + Omega'_z) = m r (e_y c - e_x s)
                             - m r^2 (Omega_x c + Omega_y s)(Omega_y c - Omega_x s) + tau_f

    tau_f = -mu theta' - C sgn(theta')   while sliding (C = sigma_k (d0 - d));
    sticking while theta' = 0 and |T| <= Cthr (Cthr = max(sigma_k_static, sigma_k) (d0 - d)),

T (:func:`plane_torque`) being the right-hand side without tau_f, minus J Omega'_z: the torque
the fingers must hold. At rest (a_P = 0, Omega = 0) and with e = g_p (cos b, sin b),
m r (e_y c - e_x s) = m r g_p sin(b - theta) = m r g_p sin(theta + alpha) with alpha = pi - b,
which is eq. 1 with ``jaxpivot.arm.transmission``'s alpha.

Impulsive limit. A stop of duration -> 0 from pivot velocity v and gripper rate omega_g about z,
the object at rest relative to the gripper: integrating over the stop, int e dt = v (a_P carries
v to 0; g, friction and the centrifugal terms stay bounded, so they contribute nothing), and
int Omega'_z dt = -omega_g, so J theta' = J omega_g + m r (v . r_perp), r_perp = (-s, c):
theta' = omega_g + (m r^2 / J) (v . r_perp) / r (:func:`impulse_omega`; angular momentum about
the hinge is conserved). The paper's eq. 6, theta' = (v . r_perp) / r (:func:`paper_omega`), is
the point-mass case without omega_g.

The table (:class:`Forcing`). K >= 2 uniform samples at t0 + j dt (s, the caller's clock) of
gravity and a_P in plane coordinates (m/s^2), (Omega_x, Omega_y) (rad/s) and Omega'_z
(rad/s^2). Between samples the forcing is interpolated linearly in time. The table describes
the motion on [t0, t_end], t_end = t0 + (K - 1) dt: its last row holds the left limits at t_end
(a braking acceleration may end there); from t_end on the arm is at rest, a_P = 0 and Omega = 0,
and the model is the constant-coefficient swing with the last row's gravity (g_p, alpha from
:meth:`Forcing.final_field`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import jaxpivot._checks as _checks
from jaxpivot.errors import InvalidInputError

MAX_SAMPLES = 1_000_000  # samples of a line_brake table, at most (1000 s at 1 ms)

_SHAPES = {"gravity": 2, "accel": 2, "omega": 2, "omega_dot": None}  # trailing width per field


def _concrete(value) -> np.ndarray | None:
    """``value`` as a float64 numpy array, or None where it is traced / abstract."""
    if value is None or isinstance(value, jax.core.Tracer):
        return None
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return None


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Forcing:
    """The gripper's motion as seen from the plane frame, sampled uniformly in time.

    Attributes (K >= 2 samples at t0 + j dt; plane coordinates, see the module docstring):
        t0: time of the first sample, s (the caller's clock). dt: sample spacing, s (> 0).
        gravity: (K, 2) gravity g in plane coordinates (x, y), m/s^2 (turns as the plane turns).
        accel: (K, 2) classical acceleration a_P of the pivot point, m/s^2.
        omega: (K, 2) gripper angular velocity, plane x and y components, rad/s.
        omega_dot: (K,) z . Omega', angular acceleration about the plane normal, rad/s^2.

    Concrete values are checked at construction (finite, dt > 0, shapes): InvalidInputError.
    A pytree: jitted functions taking a Forcing retrace only for a new K.
    """

    t0: Any = dataclasses.field(metadata={"unit": "s"})
    dt: Any = dataclasses.field(metadata={"unit": "s"})
    gravity: Any = dataclasses.field(metadata={"unit": "m/s^2"})
    accel: Any = dataclasses.field(metadata={"unit": "m/s^2"})
    omega: Any = dataclasses.field(metadata={"unit": "rad/s"})
    omega_dot: Any = dataclasses.field(metadata={"unit": "rad/s^2"})

    def __post_init__(self) -> None:
        arrays = {f.name: _concrete(getattr(self, f.name)) for f in dataclasses.fields(self)}
        sizes = set()
        for name, width in _SHAPES.items():
            arr = arrays[name]
            if arr is None:
                continue
            want = "(K,)" if width is None else f"(K, {width})"
            ndim = 1 if width is None else 2
            ok = arr.ndim == ndim and (width is None or arr.shape[1] == width)
            if not ok:
                raise InvalidInputError(f"Forcing.{name} must have shape {want}, got {arr.shape}")
            sizes.add(arr.shape[0])
        if len(sizes) > 1:
            raise InvalidInputError(
                f"Forcing tables must share one length K, got lengths {sorted(sizes)}"
            )
        if sizes and min(sizes) < 2:
            raise InvalidInputError(f"Forcing needs K >= 2 samples, got K = {min(sizes)}")
        for name, arr in arrays.items():
            if arr is None:
                continue
            if name in ("t0", "dt") and arr.ndim != 0:
                raise InvalidInputError(
                    f"Forcing.{name} must be a scalar (s), got shape {arr.shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"Forcing.{name} must be finite, got NaN or inf in {arr!r}")
        if arrays["dt"] is not None and not arrays["dt"] > 0:
            raise InvalidInputError(f"Forcing.dt must be > 0 s, got {float(arrays['dt'])!r}")

    @property
    def size(self) -> int:
        """K, the number of samples."""
        return int(np.shape(self.omega_dot)[0])

    @property
    def t_end(self):
        """t0 + (K - 1) dt, s: the arm is at rest from then on."""
        return self.t0 + (self.size - 1) * self.dt

    def table(self):
        """(K, 7) array [g_x, g_y, a_x, a_y, Omega_x, Omega_y, Omega'_z] (see the attributes)."""
        xp = np if all(_concrete(getattr(self, k)) is not None for k in _SHAPES) else jnp
        return xp.concatenate(
            [xp.asarray(self.gravity), xp.asarray(self.accel), xp.asarray(self.omega),
             xp.asarray(self.omega_dot)[:, None]], axis=1,
        )  # fmt: skip

    def final_field(self):
        """(g_p, alpha) of the last gravity sample: m/s^2 (>= 0) and rad (eq. 1's angle,
        alpha = pi - atan2(g_y, g_x), in (-pi, pi]; 0 where g_p = 0)."""
        gx, gy = self.gravity[-1, 0], self.gravity[-1, 1]
        xp = np if _concrete(self.gravity) is not None else jnp
        g_p = xp.hypot(gx, gy)
        alpha = xp.where(g_p > 0, np.pi - xp.arctan2(gy, gx), 0.0)
        alpha = xp.where(alpha > np.pi, alpha - 2 * np.pi, alpha)
        return g_p, alpha

    # -- constructors -----------------------------------------------------------------------
    @classmethod
    def at_rest(cls, g_p, alpha, *, t0=0.0, K: int = 2) -> Forcing:
        """Constant field (g_p m/s^2, alpha rad: eq. 1), no motion: the constant swing."""
        g = _field(g_p, alpha)
        zeros2 = np.zeros((K, 2))
        return cls(t0=float(t0), dt=1.0, gravity=np.tile(g, (K, 1)), accel=zeros2,
                   omega=zeros2.copy(), omega_dot=np.zeros(K))  # fmt: skip

    @classmethod
    def line_brake(cls, g_p, alpha, v, omega_g, t_brake, *, K: int = 64, t0=0.0) -> Forcing:
        """Braking along a straight line while turning about the plane normal.

        The pivot point moves at ``v`` = (v_x, v_y) (m/s, plane coordinates at t0, the start of
        braking) along a straight world line and decelerates uniformly to rest in ``t_brake``
        (s), while the gripper turns about the (fixed) plane normal at ``omega_g`` (rad/s), its
        rate falling linearly to 0 over ``t_brake``. ``g_p``, ``alpha``: the field at t0.

        The plane has turned by phi(t) = omega_g (t - t^2 / (2 t_brake)) at t after t0, so a
        world-fixed vector w (plane coordinates at t0) reads Rot(-phi) w: gravity is Rot(-phi) g0,
        a_P = Rot(-phi) (-v / t_brake); Omega_x = Omega_y = 0, Omega'_z = -omega_g / t_brake.
        """
        t_brake = float(t_brake)
        if not (math.isfinite(t_brake) and t_brake > 0):
            raise InvalidInputError(f"t_brake must be a finite time > 0 s, got {t_brake!r}")
        _checks.integer("line_brake's K (samples)", K, 2, MAX_SAMPLES)
        v = np.asarray(v, dtype=np.float64)
        if v.shape != (2,) or not np.all(np.isfinite(v)):
            raise InvalidInputError(f"v must be a finite (v_x, v_y) in m/s, got {v!r}")
        omega_g = float(omega_g)
        tau = np.linspace(0.0, t_brake, int(K))
        phi = omega_g * (tau - tau**2 / (2.0 * t_brake))
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]

        def to_plane(w):  # Rot(-phi) w for each sample, (K, 2)
            return np.concatenate([c * w[0] + s * w[1], -s * w[0] + c * w[1]], axis=1)

        return cls(
            t0=float(t0), dt=t_brake / (int(K) - 1), gravity=to_plane(_field(g_p, alpha)),
            accel=to_plane(-v / t_brake), omega=np.zeros((int(K), 2)),
            omega_dot=np.full(int(K), -omega_g / t_brake),
        )  # fmt: skip


def _field(g_p, alpha) -> np.ndarray:
    """Gravity (x, y) in plane coordinates, m/s^2, from eq. 1's g_p and alpha: g_p (cos b, sin b),
    b = pi - alpha."""
    g_p, alpha = float(g_p), float(alpha)
    if not (math.isfinite(g_p) and g_p >= 0 and math.isfinite(alpha)):
        raise InvalidInputError(
            f"need finite g_p >= 0 m/s^2 and alpha (rad), got {g_p!r}, {alpha!r}"
        )
    b = math.pi - alpha
    return np.array([g_p * math.cos(b), g_p * math.sin(b)])


def plane_torque(params, theta, row, *, speed_scale=1.0, turn=0.0):
    """T, N m: the torque the fingers must hold at theta (rad) under the forcing ``row``.

    ``row``: (..., 7) forcing values [g_x, g_y, a_x, a_y, Omega_x, Omega_y, Omega'_z] (a row of
    :meth:`Forcing.table`, broadcast against theta). T = m r (e_y c - e_x s) - m r^2 (Omega_x c +
    Omega_y s)(Omega_y c - Omega_x s) - J Omega'_z with e = g - Rot(turn) k^2 a_P, Omega scaled by
    k and Omega' by k^2 (k = speed_scale); see the module docstring.
    """
    row = jnp.asarray(row)
    k = jnp.asarray(speed_scale)
    ct, st = jnp.cos(turn), jnp.sin(turn)
    ax, ay = row[..., 2], row[..., 3]
    ex = row[..., 0] - k * k * (ct * ax - st * ay)
    ey = row[..., 1] - k * k * (st * ax + ct * ay)
    wx, wy = k * row[..., 4], k * row[..., 5]
    c, s = jnp.cos(theta), jnp.sin(theta)
    mr, mr2 = params.mass * params.r, params.mass * params.r**2
    return mr * (c * ey - s * ex) - mr2 * (wx * c + wy * s) * (wy * c - wx * s) - (
        params.total_inertia * k * k * row[..., 6]
    )


def impulse_omega(params, v_perp, omega_g=0.0):
    """theta' just after an impulsive stop, rad/s: omega_g + (m r^2 / J) v_perp / r.

    ``v_perp``: the pivot point's velocity along r_perp = (-sin theta, cos theta) as the stop
    begins, m/s; ``omega_g``: the gripper's rate about the plane normal, rad/s. Broadcasts.
    Angular momentum about the hinge is conserved (module docstring).
    """
    return omega_g + params.mass * params.r * v_perp / params.total_inertia


def paper_omega(params, v_perp):
    """The paper's eq. 6, theta' = v_perp / r in rad/s (v_perp in m/s); broadcasts."""
    return v_perp / params.r
