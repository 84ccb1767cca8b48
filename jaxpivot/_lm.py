"""Batched Levenberg-Marquardt through the swing rollout (pure JAX core of ``estimation``).

Everything here works on a batch of ``B`` independent problems (objects, bootstrap resamples or
starting points) of ``n`` trials each, solved together: one ``swing_core`` call over ``B * n``
lanes per iteration serves all of them. Unknowns are the logarithms ``z`` (shape ``(B, k)``) of
the fitted ``ObjectParams`` fields ``fit``, which keeps them positive.

Per problem the objective is

    cost(z) = 1/2 sum_i f^2 rho((r_i / s)^2 / f^2) + 1/2 sum_j prec_j (z_j - m_j)^2

with residuals ``r_i = theta_f_model - theta_f_measured`` (rad, zero where ``mask`` is 0), noise
scale ``s`` (rad), robust loss ``rho`` of scale ``f`` (rad / s) and an optional Gaussian prior
(mean ``m``, precision ``prec``) in log space. Steps solve the IRLS-weighted, damped normal
equations (J^T W J + P + lam D) dz = -g, with forward-mode Jacobians (``jax.jvp``, one
tangent per fitted field: the primal swing is computed once).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from .dynamics import swing_core

LOSSES = ("linear", "huber", "soft_l1", "cauchy")
_LAM0, _LAM_MIN, _LAM_MAX = 1e-3, 1e-12, 1e10
_MAX_STEP = 2.0  # largest change of a log-parameter in one step (a factor e^2)


def rho(loss: str, zz):
    """Robust loss rho(zz) and its derivative for zz = (r/f)^2 (scipy's convention)."""
    if loss == "linear":
        return zz, jnp.ones_like(zz)
    if loss == "huber":
        sq = jnp.sqrt(jnp.maximum(zz, 1.0))
        return jnp.where(zz <= 1.0, zz, 2.0 * sq - 1.0), jnp.where(zz <= 1.0, 1.0, 1.0 / sq)
    if loss == "soft_l1":
        sq = jnp.sqrt(1.0 + zz)
        return 2.0 * (sq - 1.0), 1.0 / sq
    if loss == "cauchy":
        return jnp.log1p(zz), 1.0 / (1.0 + zz)
    raise ValueError(loss)


def model(z, base, conds, *, fit, rtol, max_steps):
    """Predicted rest angles (rad, shape (B, n)) and regimes at log-parameters z (B, k).

    ``base`` is an ``ObjectParams`` whose leaves broadcast against (B, n); ``conds`` is
    (theta0, omega0, d, g_p, alpha), each (B, n).
    """
    changes = {name: jnp.exp(z[:, i : i + 1]) for i, name in enumerate(fit)}
    res = swing_core(base.replace(**changes), *conds, rtol=rtol, max_steps=max_steps)
    return res.theta_f, res.regime


def value_and_jac(z, base, conds, *, fit, rtol, max_steps):
    """(theta_f (B, n), d theta_f / d z (B, n, k), regime (B, n)) in one forward-mode pass."""
    k = z.shape[1]
    f = partial(model, base=base, conds=conds, fit=fit, rtol=rtol, max_steps=max_steps)
    basis = jnp.broadcast_to(jnp.eye(k, dtype=z.dtype)[:, None, :], (k, *z.shape))

    def one(t):
        th, dth, reg = jax.jvp(f, (z,), (t,), has_aux=True)
        return th, dth, reg

    th, dth, reg = jax.vmap(one, out_axes=(None, 0, None))(basis)
    return th, jnp.moveaxis(dth, 0, -1), reg


def _cost(r, z, mask, sigma, f_scale, prior_mean, prior_prec, loss):
    f = f_scale / sigma
    rr = jnp.where(mask > 0, r / sigma, 0.0)
    val, _ = rho(loss, (rr / f) ** 2)
    data = 0.5 * jnp.sum(mask * f**2 * val, axis=-1)
    return data + 0.5 * jnp.sum(prior_prec * (z - prior_mean) ** 2, axis=-1)


def normal_equations(r, J, z, mask, sigma, f_scale, prior_mean, prior_prec, loss):
    """IRLS Gauss-Newton matrix A (B, k, k) and gradient g (B, k) of the cost."""
    f = f_scale / sigma
    rr = jnp.where(mask > 0, r / sigma, 0.0)
    _, w = rho(loss, (rr / f) ** 2)
    w = mask * w / sigma**2
    J = jnp.where(mask[..., None] > 0, J, 0.0)
    A = jnp.einsum("bn,bni,bnj->bij", w, J, J) + jax.vmap(jnp.diag)(prior_prec)
    g = jnp.einsum("bn,bni->bi", w * jnp.where(mask > 0, r, 0.0), J)
    g = g + prior_prec * (z - prior_mean)
    return A, g


@partial(jax.jit, static_argnames=("fit", "loss", "max_iter", "rtol", "max_steps"))
def lm_solve(z0, base, conds, meas, mask, sigma, f_scale, prior_mean, prior_prec, xtol, ftol,
             *, fit, loss, max_iter, rtol, max_steps):  # fmt: skip
    """Levenberg-Marquardt on B problems at once (a jitted ``lax.while_loop``).

    Args (arrays): z0 (B, k) start; conds 5 x (B, n); meas (B, n) rad; mask (B, n) 0/1;
        sigma, f_scale (B, 1) rad; prior_mean, prior_prec (B, k); xtol (step in log space) and
        ftol (relative cost decrease) scalars.

    Returns a dict: z (B, k), r (B, n) rad, J (B, n, k), regime (B, n), cost (B,), n_iter (B,),
    converged (B,) bool.
    """
    vj = partial(value_and_jac, base=base, conds=conds, fit=fit, rtol=rtol, max_steps=max_steps)
    cost_of = partial(_cost, mask=mask, sigma=sigma, f_scale=f_scale, prior_mean=prior_mean,
                      prior_prec=prior_prec, loss=loss)  # fmt: skip
    B = z0.shape[0]
    th, J, reg = vj(z0)
    r = jnp.where(mask > 0, th - meas, 0.0)
    state = dict(
        z=z0, r=r, J=J, regime=reg, cost=cost_of(r, z0), lam=jnp.full((B,), _LAM0),
        n_iter=jnp.zeros((B,), jnp.int32), done=jnp.zeros((B,), bool),
        converged=jnp.zeros((B,), bool),
    )  # fmt: skip

    def cond(st):
        return jnp.any(~st["done"])

    def body(st):
        z, r, J, lam, done = st["z"], st["r"], st["J"], st["lam"], st["done"]
        A, g = normal_equations(r, J, z, mask, sigma, f_scale, prior_mean, prior_prec, loss)
        diag = jnp.diagonal(A, axis1=-2, axis2=-1)
        D = jnp.maximum(diag, 1e-9 * jnp.max(diag, axis=-1, keepdims=True)) + 1e-300
        M = A + (lam[:, None] * D)[..., None] * jnp.eye(z.shape[1])
        step = jnp.linalg.solve(M, -g[..., None])[..., 0]
        step = jnp.clip(jnp.where(jnp.isfinite(step), step, 0.0), -_MAX_STEP, _MAX_STEP)
        step = jnp.where(done[:, None], 0.0, step)
        z_new = z + step
        th_n, J_n, reg_n = vj(z_new)
        r_n = jnp.where(mask > 0, th_n - meas, 0.0)
        cost_n = cost_of(r_n, z_new)
        ok = jnp.isfinite(cost_n) & jnp.all(jnp.isfinite(J_n), axis=(-2, -1))
        accept = ~done & ok & (cost_n <= st["cost"])
        small_step = jnp.max(jnp.abs(step), axis=-1) <= xtol
        small_drop = st["cost"] - cost_n <= ftol * st["cost"]
        # stationary: the gradient is orthogonal to every Jacobian column (MINPACK's gtol test)
        total = 2.0 * st["cost"][:, None] + 1e-300
        gcos = jnp.max(jnp.abs(g) / jnp.sqrt(diag * total + 1e-300), axis=-1)
        conv = ~done & ((accept & (small_step | small_drop)) | (gcos <= 1e-10))
        lam_n = jnp.where(accept, jnp.maximum(lam / 3.0, _LAM_MIN), jnp.minimum(lam * 4.0, _LAM_MAX))
        n_iter = st["n_iter"] + (~done).astype(jnp.int32)
        stuck = lam_n >= _LAM_MAX
        pick = lambda new, old: jnp.where(  # noqa: E731
            accept.reshape(accept.shape + (1,) * (new.ndim - 1)), new, old)
        return dict(
            z=pick(z_new, z), r=pick(r_n, r), J=pick(J_n, J), regime=pick(reg_n, st["regime"]),
            cost=pick(cost_n, st["cost"]), lam=lam_n, n_iter=n_iter,
            done=done | conv | stuck | (n_iter >= max_iter),
            converged=st["converged"] | conv | (stuck & (gcos <= 1e-6)),
        )  # fmt: skip

    st = jax.lax.while_loop(cond, body, state)
    return {k: st[k] for k in ("z", "r", "J", "regime", "cost", "n_iter", "converged")}


@partial(jax.jit, static_argnames=("fit", "loss", "rtol", "max_steps"))
def grid_costs(zs, base, conds, meas, mask, sigma, f_scale, prior_mean, prior_prec,
               *, fit, loss, rtol, max_steps):  # fmt: skip
    """Cost of every candidate zs (B, G, k) for each of the B problems: (B, G), one swing call."""
    B, G, k = zs.shape
    rep = lambda x: jnp.repeat(x, G, axis=0)  # noqa: E731
    base_r = jax.tree_util.tree_map(lambda x: rep(jnp.broadcast_to(x, (B, 1))), base)
    conds_r = tuple(rep(c) for c in conds)
    z = zs.reshape(B * G, k)
    th, _ = model(z, base_r, conds_r, fit=fit, rtol=rtol, max_steps=max_steps)
    r = jnp.where(rep(mask) > 0, th - rep(meas), 0.0)
    c = _cost(r, z, rep(mask), rep(sigma), rep(f_scale), rep(prior_mean), rep(prior_prec), loss)
    return jnp.where(jnp.isfinite(c), c, jnp.inf).reshape(B, G)
