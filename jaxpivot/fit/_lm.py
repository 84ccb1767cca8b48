"""Batched Levenberg-Marquardt through the swing rollout (the numerical core of ``estimation``).

P independent problems (objects, bootstrap resamples, starting points) of n trials each are
solved together. Unknowns are the logarithms ``z`` (P, k) of the fitted ``ObjectParams``
fields ``fit`` (positivity). Per problem the objective is

    cost(z) = 1/2 sum_i f^2 rho((r_i / s)^2 / f^2) + 1/2 sum_j prec_j (z_j - m_j)^2

with residuals ``r_i = theta_f_model - theta_f_measured`` (rad; trials with mask 0 left out),
noise scale ``s`` (rad), robust loss ``rho`` of scale ``f`` and an optional Gaussian prior
(mean ``m``, precision ``prec``) in log space.

Design: the expensive part, the swings and their forward-mode Jacobian (``jax.jvp`` through
``swing_core``, one tangent per fitted field, the primal computed once), is one jitted kernel
on a fixed block of ``CHUNK`` lanes, compiled once per process for every log length and batch
size. Each iteration packs the trials of the problems that are still running into blocks, so
converged problems cost nothing. The k x k algebra (k <= 4) of the damped, IRLS-weighted normal
equations is batched numpy.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from jaxpivot.pivot.batching import pad_lanes, padded_length
from jaxpivot.pivot.dynamics import swing_core
from jaxpivot.pivot.params import ObjectParams

LOSSES = ("linear", "huber", "soft_l1", "cauchy")
CHUNK = 256  # lanes per kernel call
_LAM0, _LAM_MIN, _LAM_MAX = 1e-3, 1e-12, 1e10
_MAX_STEP = 0.7  # largest change of a log-parameter in one step (a factor 2)
_BOX = np.log(1e3)  # log-parameters stay within a factor 1000 of the prior mean / start


def rho(loss: str, zz):
    """Robust loss rho(zz) and its derivative for zz = (r/f)^2 (scipy's convention), numpy."""
    if loss == "linear":
        return zz, np.ones_like(zz)
    if loss == "huber":
        sq = np.sqrt(np.maximum(zz, 1.0))
        return np.where(zz <= 1.0, zz, 2.0 * sq - 1.0), np.where(zz <= 1.0, 1.0, 1.0 / sq)
    if loss == "soft_l1":
        sq = np.sqrt(1.0 + zz)
        return 2.0 * (sq - 1.0), 1.0 / sq
    if loss == "cauchy":
        return np.log1p(zz), 1.0 / (1.0 + zz)
    raise ValueError(f"unknown loss {loss!r}")


_ORDER = ("mu", "sigma_k", "sigma_k_static", "transmission")  # the fittable fields
_FIXED = ("inertia", "mass", "r", "d0")


@partial(jax.jit, static_argnames=("jac",))
def kernel(z4, tied, fixed, conds, tangents, rtol, max_steps, *, jac):
    """Swing one block of C lanes: theta_f (C,), [d theta_f / d z (C, k)], regime (C,).

    z4: (C, 4) logs of (mu, sigma_k, sigma_k_static, transmission); tied: (C,) bool, the static
    level follows sigma_k (``sigma_k_static=None``); fixed: (C,) arrays of inertia, mass, r, d0;
    conds: (theta0, omega0, d, g_p, alpha), each (C,); tangents: (k, 4) directions in z4 (rows
    of the identity for the fitted fields); rtol, max_steps: integrator settings (traced).
    Compiled once per k (and once without Jacobian), whatever is fitted, for any tolerance.
    """

    def f(z4):
        e = jnp.exp(z4)
        p = ObjectParams(
            *fixed,
            mu=e[:, 0],
            sigma_k=e[:, 1],
            sigma_k_static=jnp.where(tied, e[:, 1], e[:, 2]),
            transmission=e[:, 3],
        )
        res = swing_core(p, *conds, rtol=rtol, max_steps=max_steps)
        return res.theta_f, res.regime

    if not jac:
        return f(z4)
    basis = jnp.broadcast_to(tangents[:, None, :], (tangents.shape[0], *z4.shape))
    th, dth, reg = jax.vmap(
        lambda t: jax.jvp(f, (z4,), (t,), has_aux=True), out_axes=(None, 0, None)
    )(basis)
    return th, dth.T, reg


def evaluate(z, base, conds, mask, *, fit, jac, rtol, max_steps):
    """Model at z (P, k) for P problems, only on lanes with mask > 0 (numpy in and out).

    z: logs of the fields ``fit``; base: dict field -> (P,) array or None (all ObjectParams
    fields); conds: 5 x (P, n). Returns theta_f (P, n) (0 where masked), J = d theta_f / d z
    (P, n, k) or None, regime (P, n).
    """
    P, n = mask.shape
    k = z.shape[1]
    tied = np.full(P, base["sigma_k_static"] is None)
    z4 = np.stack(
        [
            np.log(base["sigma_k"] if f == "sigma_k_static" and base[f] is None else base[f])
            for f in _ORDER
        ],
        axis=1,
    )
    cols = [_ORDER.index(f) for f in fit]
    z4[:, cols] = z
    if "sigma_k_static" in fit:
        tied[:] = False
    tangents = np.eye(4)[cols]
    rtol, max_steps = np.float64(rtol), np.int32(max_steps)
    pi, ti = np.nonzero(mask > 0)
    N = pi.size
    th = np.zeros((P, n))
    J = np.zeros((P, n, k)) if jac else None
    reg = np.zeros((P, n), np.int32)
    if N == 0:
        return th, J, reg
    idx = pad_lanes(np.arange(N), padded_length(N, multiple=CHUNK)).reshape(-1, CHUNK)
    outs = []
    for block in idx:
        p, t = pi[block], ti[block]
        fixed = tuple(np.broadcast_to(base[f], (P,))[p] for f in _FIXED)
        outs.append(
            kernel(
                z4[p],
                tied[p],
                fixed,
                tuple(c[p, t] for c in conds),
                tangents,
                rtol,
                max_steps,
                jac=jac,
            )
        )
    outs = [np.concatenate([np.asarray(o[j]) for o in outs])[:N] for j in range(len(outs[0]))]
    th[pi, ti] = outs[0]
    reg[pi, ti] = outs[-1]
    if jac:
        J[pi, ti] = outs[1]
    return th, J, reg


def _terms(r, z, prob):
    """Cost (P,), IRLS weights (P, n) in 1/rad^2 for the problem set ``prob``."""
    s, f = prob["sigma"][:, None], prob["f_scale"][:, None] / prob["sigma"][:, None]
    rr = r / s
    val, w = rho(prob["loss"], (rr / f) ** 2)
    mask = prob["mask"]
    cost = 0.5 * np.sum(mask * f**2 * val, -1)
    cost = cost + 0.5 * np.sum(prob["prior_prec"] * (z - prob["prior_mean"]) ** 2, -1)
    return cost, mask * w / s**2


def _normal(r, J, z, w, prob):
    A = np.einsum("pn,pni,pnj->pij", w, J, J)
    A = A + prob["prior_prec"][:, :, None] * np.eye(z.shape[1])
    g = np.einsum("pn,pni->pi", w * r, J) + prob["prior_prec"] * (z - prob["prior_mean"])
    return A, g


def _secant(S, step, y, ysharp):
    """Dennis-Gay-Welsch update of the second-order term S (as in NL2SOL), sized first."""
    Ss = np.einsum("pij,pj->pi", S, step)
    sSs = np.sum(step * Ss, -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(sSs > 0, np.minimum(1.0, np.abs(np.sum(step * ysharp, -1)) / sSs), 1.0)
    S = S * tau[:, None, None]
    u = ysharp - np.einsum("pij,pj->pi", S, step)
    ys = np.sum(y * step, -1)
    ok = ys > 1e-12 * np.linalg.norm(y, axis=-1) * np.linalg.norm(step, axis=-1)
    ys = np.where(ok, ys, 1.0)[:, None, None]
    uy = u[:, :, None] * y[:, None, :]
    new = S + (uy + np.swapaxes(uy, 1, 2)) / ys
    new = new - np.sum(u * step, -1)[:, None, None] * (y[:, :, None] * y[:, None, :]) / ys**2
    keep = ok & np.all(np.isfinite(new), axis=(1, 2))
    return np.where(keep[:, None, None], new, S)


def lm_solve(z0, base, conds, meas, prob, *, fit, max_iter, xtol, ftol, rtol, max_steps):
    """Levenberg-Marquardt on P problems at once.

    The Gauss-Newton matrix J^T W J is completed by a secant estimate S of the second-order
    term sum_i w_i r_i Hess(r_i) (NL2SOL's structured update: no extra swings), used while it
    predicts the cost better than Gauss-Newton alone. With few noisy trials the residuals are
    as large as the model's curvature allows and plain Gauss-Newton zig-zags along the
    mu-sigma_k valley for dozens of iterations; with S it converges in a handful.

    Args: z0 (P, k); base dict of (P,) fields; conds 5 x (P, n); meas (P, n) rad; prob: dict of
        mask (P, n), sigma, f_scale (P,) rad, prior_mean, prior_prec (P, k), loss (str).
    Returns a dict of numpy arrays: z, r (model - measured), J, regime, cost, n_iter, converged.
    """
    ev = partial(
        evaluate, base=base, conds=conds, fit=fit, jac=True, rtol=rtol, max_steps=max_steps
    )
    P, k = z0.shape
    eye = np.eye(k)
    lo, hi = prob["prior_mean"] - _BOX, prob["prior_mean"] + _BOX
    z = np.clip(z0, lo, hi)
    th, J, reg = ev(z, mask=prob["mask"])
    r = np.where(prob["mask"] > 0, th - meas, 0.0)
    cost, w = _terms(r, z, prob)
    A, g = _normal(r, J, z, w, prob)
    S = np.zeros((P, k, k))
    use_S = np.zeros(P, bool)
    lam = np.full(P, _LAM0)
    n_iter = np.zeros(P, int)
    done = ~np.isfinite(cost)
    converged = np.zeros(P, bool)
    while not np.all(done):
        a = np.nonzero(~done)[0]
        sub = {key: (v[a] if isinstance(v, np.ndarray) else v) for key, v in prob.items()}
        diag = np.diagonal(A[a], axis1=1, axis2=2)
        D = np.maximum(diag, 1e-9 * diag.max(-1, keepdims=True)) + 1e-300
        H = A[a] + S[a]
        pd = np.all(np.linalg.eigvalsh(H) > 1e-12 * diag.max(-1, keepdims=True), -1)
        H = np.where((pd & use_S[a])[:, None, None], H, A[a])
        step = np.linalg.solve(H + (lam[a][:, None] * D)[:, :, None] * eye, -g[a][..., None])[
            ..., 0
        ]
        step = np.clip(np.where(np.isfinite(step), step, 0.0), -_MAX_STEP, _MAX_STEP)
        z_new = np.clip(z[a] + step, lo[a], hi[a])
        step = z_new - z[a]
        th_n, J_n, reg_n = ev(
            z_new,
            base={f: (None if v is None else v[a]) for f, v in base.items()},
            conds=tuple(c[a] for c in conds),
            mask=sub["mask"],
        )
        r_n = np.where(sub["mask"] > 0, th_n - meas[a], 0.0)
        cost_n, w_n = _terms(r_n, z_new, sub)
        A_n, g_n = _normal(r_n, J_n, z_new, w_n, sub)
        ok = np.isfinite(cost_n) & np.all(np.isfinite(J_n), axis=(1, 2))
        accept = ok & (cost_n <= cost[a])
        # secant data: y = change of the gradient, y# = its part due to the change of J
        ysharp = np.einsum("pni,pn->pi", J_n - J[a], w_n * r_n)
        S_n = _secant(S[a], step, g_n - g[a], ysharp)
        drop = cost[a] - cost_n
        lin = -np.sum(g[a] * step, -1)
        pred_gn = lin - 0.5 * np.einsum("pi,pij,pj->p", step, A[a], step)
        pred_s = lin - 0.5 * np.einsum("pi,pij,pj->p", step, A[a] + S[a], step)
        use_S[a] = np.where(ok, np.abs(pred_s - drop) < np.abs(pred_gn - drop), use_S[a])
        # converged: tiny step or decrease, or the Gauss-Newton step still to go is a tiny
        # fraction of a standard error (Newton decrement against the residual variance)
        dn = np.diagonal(A_n, axis1=1, axis2=2)
        ridge = (1e-12 * dn.max(-1) + 1e-300)[:, None, None] * eye
        with np.errstate(invalid="ignore", over="ignore"):
            dec = np.sum(g_n * np.linalg.solve(A_n + ridge, g_n[..., None])[..., 0], -1)
            s2 = 2.0 * cost_n / np.maximum(sub["mask"].sum(-1) - k, 1.0)
            conv = accept & (
                (np.max(np.abs(step), -1) <= xtol) | (drop <= ftol * cost[a]) | (dec <= 1e-6 * s2)
            )
        lam[a] = np.where(
            accept, np.maximum(lam[a] / 3.0, _LAM_MIN), np.minimum(lam[a] * 4.0, _LAM_MAX)
        )
        n_iter[a] += 1
        acc = a[accept]
        z[acc], r[acc], J[acc], reg[acc] = z_new[accept], r_n[accept], J_n[accept], reg_n[accept]
        cost[acc], A[acc], g[acc], S[acc] = cost_n[accept], A_n[accept], g_n[accept], S_n[accept]
        # at a bound or stationary while every step fails: stop
        stuck = lam[a] >= _LAM_MAX
        converged[a] |= conv
        done[a] |= conv | stuck | (n_iter[a] >= max_iter)
    return dict(z=z, r=r, J=J, regime=reg, cost=cost, n_iter=n_iter, converged=converged)


def grid_costs(zs, base, conds, meas, prob, *, fit, rtol, max_steps):
    """Cost of every candidate zs (P, G, k) of each problem, (P, G): forward swings only."""
    P, G, k = zs.shape
    rep = lambda x: np.repeat(x, G, axis=0)  # noqa: E731
    sub = {key: (rep(v) if isinstance(v, np.ndarray) else v) for key, v in prob.items()}
    z = zs.reshape(P * G, k)
    th, _, _ = evaluate(
        z,
        {f: (None if v is None else rep(v)) for f, v in base.items()},
        tuple(rep(c) for c in conds),
        sub["mask"],
        fit=fit,
        jac=False,
        rtol=rtol,
        max_steps=max_steps,
    )
    r = np.where(sub["mask"] > 0, th - rep(meas), 0.0)
    cost, _ = _terms(r, z, sub)
    return np.where(np.isfinite(cost), cost, np.inf).reshape(P, G)
