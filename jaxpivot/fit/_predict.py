"""The model's rest angle of one logged trial: the one place that tells impulsive from stop-model.

A trial log row is one of two kinds (``jaxpivot.fit.trials``), told apart by ``t_brake``:

* impulsive (``t_brake`` NaN, today's logs): the object starts at theta0 (rad) with
  ``transmission * omega0`` (rad/s) in a gripper at rest, ``dynamics.swing_core`` in the field
  (g_p, alpha) to rest.
* stop-model (``t_brake`` finite, > 0): the object is at rest relative to the gripper at theta0
  when the fingers open (t = 0, d applies from then on); the gripper then brakes along a
  straight world line from the pivot velocity v to rest in ``t_brake`` s, decelerating
  uniformly, while its rate about the plane normal falls linearly from ``omega_g`` (rad/s) to
  0. In plane coordinates at the release (x at theta = 0, see ``jaxpivot.pivot.forcing``),
  v = v_radial r_hat + v_perp r_perp with r_hat = (cos theta0, sin theta0) and
  r_perp = (-sin theta0, cos theta0) (m/s). This is :meth:`Forcing.line_brake` from (g_p, alpha,
  v, omega_g, t_brake), built here traceably (:func:`brake_forcing`, tested equal to it) so that
  every lane gets its own table inside one jitted, vmapped kernel; ``stop.stop_core`` runs the
  swing in the braking gripper and, from t_brake on, the constant-coefficient swing to rest.
  ``transmission`` plays no part (the stop's velocity transfer is modelled).

Conditions travel as the 9-tuple :data:`CONDITIONS`, each array of one shape; fields a trial's
kind does not use are NaN. Every prediction is traceable and forward-mode differentiable in the
object's parameters; :func:`predict` takes lanes of one kind (``lanes`` splits a batch).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxpivot.pivot.dynamics import swing_core
from jaxpivot.pivot.forcing import Forcing
from jaxpivot.pivot.stop import stop_core

CONDITIONS = ("theta0", "omega0", "d", "g_p", "alpha", "v_perp", "v_radial", "omega_g", "t_brake")
"""The model inputs of a trial, in order: rad, rad/s, m, m/s^2, rad, m/s, m/s, rad/s, s."""

MODELS = {  # kind -> the CONDITIONS it reads (by index), in the order its predictor takes them
    "impulse": (0, 1, 2, 3, 4),
    "stop": (0, 2, 3, 4, 5, 6, 7, 8),
}
K_BRAKE = 64  # samples of each braking table (RK4, one step per sample interval: 63 steps)


def full_conditions(conds) -> tuple:
    """The 9 CONDITIONS from 5 (theta0, omega0, d, g_p, alpha: impulsive trials, the stop fields
    NaN) or 9 arrays; numpy, broadcast to one shape."""
    conds = tuple(np.asarray(c, float) for c in conds)
    if len(conds) == 5:
        conds = conds + (np.full(np.shape(conds[0]), np.nan),) * 4
    if len(conds) != len(CONDITIONS):
        raise ValueError(f"expected 5 or {len(CONDITIONS)} condition arrays, got {len(conds)}")
    return tuple(np.broadcast_arrays(*conds))


def lanes(t_brake) -> dict:
    """Which lanes are of which kind: {"impulse": bool array, "stop": bool array} (numpy)."""
    stop = np.isfinite(np.asarray(t_brake, float))
    return {"impulse": ~stop, "stop": stop}


def brake_forcing(g_p, alpha, theta0, v_perp, v_radial, omega_g, t_brake, K: int = K_BRAKE):
    """The braking table of one stop-model trial (scalars, traceable): Forcing.line_brake with
    v = v_radial r_hat + v_perp r_perp at theta0, t0 = 0 (the release).

    Units: g_p m/s^2, alpha rad (eq. 1's field at the release), theta0 rad, v_* m/s, omega_g
    rad/s, t_brake s (> 0). Returns a ``Forcing`` of K samples over [0, t_brake].
    """
    tau = jnp.linspace(0.0, t_brake, K)
    phi = omega_g * (tau - tau**2 / (2.0 * t_brake))  # the plane's turn since the release, rad
    c, s = jnp.cos(phi), jnp.sin(phi)
    b = jnp.pi - alpha
    g = (g_p * jnp.cos(b), g_p * jnp.sin(b))
    c0, s0 = jnp.cos(theta0), jnp.sin(theta0)
    a = ((s0 * v_perp - c0 * v_radial) / t_brake, (-s0 * v_radial - c0 * v_perp) / t_brake)

    def to_plane(w):  # a world-fixed vector (plane coordinates at t = 0) as the plane turns
        return jnp.stack([c * w[0] + s * w[1], -s * w[0] + c * w[1]], axis=1)

    return Forcing(t0=0.0, dt=t_brake / (K - 1), gravity=to_plane(g), accel=to_plane(a),
                   omega=jnp.zeros((K, 2)), omega_dot=jnp.full(K, -omega_g / t_brake))  # fmt: skip


def _stop_lanes(params, theta0, d, g_p, alpha, v_perp, v_radial, omega_g, t_brake, *, rtol,
                max_steps):  # fmt: skip
    """Stop-model rest angles (C,) and regimes (C,): one table per lane, vmapped stop_core."""

    def one(p, th0, d, g_p, alpha, vp, vr, wg, tb):
        forcing = brake_forcing(g_p, alpha, th0, vp, vr, wg, tb)
        res = stop_core(p, th0, d, forcing, 0.0, rtol=rtol, max_steps=max_steps)
        return res.theta_f, res.regime

    return jax.vmap(one)(params, theta0, d, g_p, alpha, v_perp, v_radial, omega_g, t_brake)


def predict(model: str, params, conds, *, rtol, max_steps):
    """theta_f (rad) and Regime codes of lanes of one kind (traceable; ``model`` static).

    ``params``: ObjectParams with fields of the lanes' shape (C,); ``conds``: the arrays of
    ``MODELS[model]`` (C,) each; rtol, max_steps: the final swing's tolerance and step cap.
    """
    if model == "impulse":
        res = swing_core(params, *conds, rtol=rtol, max_steps=max_steps)
        return res.theta_f, res.regime
    if model == "stop":
        return _stop_lanes(params, *conds, rtol=rtol, max_steps=max_steps)
    raise ValueError(f"unknown trial model {model!r}; allowed {tuple(MODELS)}")
