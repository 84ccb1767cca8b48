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

Why hand-written and not ``optimistix.LevenbergMarquardt`` (measured in
``benchmarks/fitting.py``, issue 12): vmapped over 1000 objects of 8 trials, optimistix took 34x
as long (70 s against 2.1 s warm) and compiled for 136 s, because a vmapped ``while_loop``
steps every problem until the slowest is done (here 50 steps against a median of 13) whereas
this loop swings only the problems still running, in a kernel compiled once for every log
length; it also took 1.5-3x the iterations (this one adds the secant term below) and left 6 of
1000 unconverged. On one small log optimistix is faster warm (5 against 25 ms for 8 trials;
1.3x slower at 100) but recompiles (16-22 s) for every new log length. Where both find the same
minimum the coefficients agree to ~1e-5 (relative).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxpivot.fit import _predict
from jaxpivot.kernels import store as _kernel_store
from jaxpivot.pivot._param_values import FRICTION
from jaxpivot.pivot.batching import pad_lanes, padded_length
from jaxpivot.pivot.params import PARAM_FIELDS, ObjectParams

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


FITTABLE = FRICTION  # the friction coefficients
_FIXED = tuple(f for f in PARAM_FIELDS if f not in FITTABLE)  # the measured body: I, m, r, d0


@partial(jax.jit, static_argnames=("jac", "model"))
def kernel(z4, tied, fixed, conds, tangents, rtol, max_steps, *, jac, model="impulse"):
    """Swing one block of C lanes of one trial kind: theta_f (C,), [d theta_f / d z (C, k)],
    regime (C,).

    z4: (C, 4) logs of (mu, sigma_k, sigma_k_static, transmission); tied: (C,) bool, the static
    level follows sigma_k (``sigma_k_static=None``); fixed: (C,) arrays of inertia, mass, r, d0;
    conds: the conditions ``_predict.MODELS[model]`` reads, each (C,); tangents: (k, 4)
    directions in z4 (rows of the identity for the fitted fields); rtol, max_steps: integrator
    settings (traced); model: "impulse" or "stop" (``jaxpivot.fit._predict``). Compiled once per
    (k, model) (and once without Jacobian), whatever is fitted, for any tolerance.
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
        return _predict.predict(model, p, conds, rtol=rtol, max_steps=max_steps)

    if not jac:
        return f(z4)
    basis = jnp.broadcast_to(tangents[:, None, :], (tangents.shape[0], *z4.shape))
    th, dth, reg = jax.vmap(
        lambda t: jax.jvp(f, (z4,), (t,), has_aux=True), out_axes=(None, 0, None)
    )(basis)
    return th, dth.T, reg


class Problems(NamedTuple):
    """Settings of P least-squares problems of n trials each (numpy; ``loss`` shared)."""

    mask: np.ndarray  # (P, n) 0/1 weights: trials taking part
    sigma: np.ndarray  # (P,) noise scale s, rad
    f_scale: np.ndarray  # (P,) robust loss scale, rad
    prior_mean: np.ndarray  # (P, k) Gaussian prior mean of the log-parameters
    prior_prec: np.ndarray  # (P, k) its precision (0: no prior)
    loss: str  # one of LOSSES

    def take(self, idx) -> Problems:
        """The problems at ``idx`` (an index array or a boolean mask over P)."""
        return Problems(*(v[idx] for v in self[:-1]), self.loss)

    def repeat(self, m: int) -> Problems:
        """Each problem ``m`` times in a row (for several starts per problem)."""
        return Problems(*(np.repeat(v, m, axis=0) for v in self[:-1]), self.loss)


class Data(NamedTuple):
    """The model inputs and measurements of P problems (numpy)."""

    base: dict  # ObjectParams field name -> (P,) array, or None (sigma_k_static tied)
    conds: tuple  # _predict.CONDITIONS (or its first 5: impulsive trials), each (P, n)
    meas: np.ndarray  # (P, n) measured theta_f, rad

    def take(self, idx) -> Data:
        """The problems at ``idx``."""
        return Data({f: None if v is None else v[idx] for f, v in self.base.items()},
                    tuple(c[idx] for c in self.conds), self.meas[idx])

    def repeat(self, m: int) -> Data:
        """Each problem ``m`` times in a row."""
        rep = partial(np.repeat, repeats=m, axis=0)
        return Data({f: None if v is None else rep(v) for f, v in self.base.items()},
                    tuple(rep(c) for c in self.conds), rep(self.meas))


class LMResult(NamedTuple):
    """Outcome of :func:`lm_solve` per problem (leading axis P)."""

    z: np.ndarray  # (P, k) fitted log-parameters
    r: np.ndarray  # (P, n) residuals model - measured, rad (0 where masked)
    J: np.ndarray  # (P, n, k) d theta_f / d z, rad
    regime: np.ndarray  # (P, n) Regime codes at z
    cost: np.ndarray  # (P,) objective (see the module docstring)
    n_iter: np.ndarray  # (P,) iterations
    converged: np.ndarray  # (P,) bool

    def take(self, idx) -> LMResult:
        return LMResult(*(v[idx] for v in self))

    def put(self, idx, other: LMResult) -> LMResult:
        """A copy with the problems at ``idx`` replaced by ``other``'s (same length as idx)."""
        out = [v.copy() for v in self]
        for v, w in zip(out, other, strict=True):
            v[idx] = w
        return LMResult(*out)


class _State(NamedTuple):
    """An LM iterate of P problems: residuals, IRLS weights, normal equations A z = -g."""

    z: np.ndarray  # (P, k)
    r: np.ndarray  # (P, n)
    J: np.ndarray  # (P, n, k)
    regime: np.ndarray  # (P, n)
    cost: np.ndarray  # (P,)
    w: np.ndarray  # (P, n) IRLS weights, 1/rad^2
    A: np.ndarray  # (P, k, k) Gauss-Newton matrix J^T W J + prior
    g: np.ndarray  # (P, k) gradient

    def take(self, idx) -> _State:
        return _State(*(v[idx] for v in self))

    def put(self, idx, other: _State) -> None:
        """Replace the problems at ``idx`` by ``other``'s, in place."""
        for v, w in zip(self, other, strict=True):
            v[idx] = w


def evaluate(z, base, conds, mask, *, fit, jac, rtol, max_steps):
    """Model at z (P, k) for P problems, only on lanes with mask > 0 (numpy in and out).

    z: logs of the fields ``fit``; base: dict field -> (P,) array or None (all ObjectParams
    fields); conds: ``_predict.CONDITIONS`` (9) or its first 5 (impulsive trials), each (P, n);
    each lane goes to its kind's kernel (``_predict.lanes``). Returns theta_f (P, n) (0 where
    masked), J = d theta_f / d z (P, n, k) or None, regime (P, n).
    """
    P, n = mask.shape
    k = z.shape[1]
    tied = np.full(P, base["sigma_k_static"] is None)
    z4 = np.stack(
        [
            np.log(base["sigma_k"] if f == "sigma_k_static" and base[f] is None else base[f])
            for f in FITTABLE
        ],
        axis=1,
    )
    cols = [FITTABLE.index(f) for f in fit]
    z4[:, cols] = z
    if "sigma_k_static" in fit:
        tied[:] = False
    settings = (np.eye(4)[cols], np.float64(rtol), np.int32(max_steps))
    conds = _predict.full_conditions(conds)
    th = np.zeros((P, n))
    J = np.zeros((P, n, k)) if jac else None
    reg = np.zeros((P, n), np.int32)
    pi, ti = np.nonzero(mask > 0)
    for model, sel in _predict.lanes(conds[-1][pi, ti]).items():
        if not np.any(sel):
            continue
        p, t = pi[sel], ti[sel]
        lane = (z4[p], tied[p], tuple(np.broadcast_to(base[f], (P,))[p] for f in _FIXED),
                tuple(conds[i][p, t] for i in _predict.MODELS[model]))  # fmt: skip
        outs = _blocks(lane, settings, model=model, jac=jac)
        th[p, t] = outs[0]
        reg[p, t] = outs[-1]
        if jac:
            J[p, t] = outs[1]
    return th, J, reg


def _blocks(lane, settings, *, model, jac):
    """``kernel`` over N lanes of one kind in blocks of CHUNK (the last padded): its outputs,
    each (N, ...). lane: (z4, tied, fixed, conds) over N lanes; settings: (tangents, rtol,
    max_steps)."""
    N = lane[1].shape[0]
    idx = pad_lanes(np.arange(N), padded_length(N, multiple=CHUNK)).reshape(-1, CHUNK)
    pick = lambda b: (*jax.tree_util.tree_map(lambda x: x[b], lane), *settings)  # noqa: E731
    # a stored executable when the kernel store is on: a cached process does not trace the
    # stop model's Jacobian again (exp1's on-line learning run, n = 1: 15.1 -> 7.6-8.2 s)
    exe = _kernel_store.executable(kernel, f"fit-{model}", pick(idx[0]),
                                   {"jac": jac, "model": model})  # fmt: skip
    outs = [exe(*pick(b)) for b in idx]
    return [np.concatenate([np.asarray(o[j]) for o in outs])[:N] for j in range(len(outs[0]))]


def _terms(r, z, prob: Problems):
    """Cost (P,), IRLS weights (P, n) in 1/rad^2 for the problem set ``prob``."""
    s, f = prob.sigma[:, None], prob.f_scale[:, None] / prob.sigma[:, None]
    rr = r / s
    val, w = rho(prob.loss, (rr / f) ** 2)
    cost = 0.5 * np.sum(prob.mask * f**2 * val, -1)
    cost = cost + 0.5 * np.sum(prob.prior_prec * (z - prob.prior_mean) ** 2, -1)
    return cost, prob.mask * w / s**2


def _normal(r, J, z, w, prob: Problems):
    """Gauss-Newton matrix (P, k, k) and gradient (P, k) of the cost."""
    A = np.einsum("pn,pni,pnj->pij", w, J, J)
    A = A + prob.prior_prec[:, :, None] * np.eye(z.shape[1])
    g = np.einsum("pn,pni->pi", w * r, J) + prob.prior_prec * (z - prob.prior_mean)
    return A, g


def _state(z, data: Data, prob: Problems, ev) -> _State:
    """Model, residuals, weights and normal equations at z (P, k)."""
    th, J, reg = ev(z, data.base, data.conds, prob.mask)
    r = np.where(prob.mask > 0, th - data.meas, 0.0)
    cost, w = _terms(r, z, prob)
    A, g = _normal(r, J, z, w, prob)
    return _State(z, r, J, reg, cost, w, A, g)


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


def _damped_step(cur: _State, S, use_S, lam):
    """The Levenberg-Marquardt step (P, k) in z: (H + lam D) step = -g, H = A (+ S where the
    secant term is in use and H stays positive definite), D = diag(A) floored."""
    k = cur.z.shape[1]
    diag = np.diagonal(cur.A, axis1=1, axis2=2)
    D = np.maximum(diag, 1e-9 * diag.max(-1, keepdims=True)) + 1e-300
    H = cur.A + S
    pd = np.all(np.linalg.eigvalsh(H) > 1e-12 * diag.max(-1, keepdims=True), -1)
    H = np.where((pd & use_S)[:, None, None], H, cur.A)
    step = np.linalg.solve(H + (lam[:, None] * D)[:, :, None] * np.eye(k), -cur.g[..., None])
    step = step[..., 0]
    return np.clip(np.where(np.isfinite(step), step, 0.0), -_MAX_STEP, _MAX_STEP)


def _secant_prefers(cur: _State, S, step, drop):
    """True where the model with S predicted the cost decrease ``drop`` better than
    Gauss-Newton alone (P,)."""
    lin = -np.sum(cur.g * step, -1)
    pred_gn = lin - 0.5 * np.einsum("pi,pij,pj->p", step, cur.A, step)
    pred_s = lin - 0.5 * np.einsum("pi,pij,pj->p", step, cur.A + S, step)
    return np.abs(pred_s - drop) < np.abs(pred_gn - drop)


def _converged(new: _State, step, drop, cost_before, prob: Problems, xtol, ftol):
    """Tiny step or decrease, or the Gauss-Newton step still to go is a tiny fraction of a
    standard error (Newton decrement against the residual variance), (P,) bool."""
    k = new.z.shape[1]
    dn = np.diagonal(new.A, axis1=1, axis2=2)
    ridge = (1e-12 * dn.max(-1) + 1e-300)[:, None, None] * np.eye(k)
    with np.errstate(invalid="ignore", over="ignore"):
        dec = np.sum(new.g * np.linalg.solve(new.A + ridge, new.g[..., None])[..., 0], -1)
        s2 = 2.0 * new.cost / np.maximum(prob.mask.sum(-1) - k, 1.0)
        return (np.max(np.abs(step), -1) <= xtol) | (drop <= ftol * cost_before) | (
            dec <= 1e-6 * s2)


def lm_solve(z0, data: Data, prob: Problems, *, fit, max_iter, xtol, ftol, rtol,
             max_steps) -> LMResult:
    """Levenberg-Marquardt on P problems at once, from z0 (P, k).

    The Gauss-Newton matrix J^T W J is completed by a secant estimate S of the second-order
    term sum_i w_i r_i Hess(r_i) (NL2SOL's structured update: no extra swings), used while it
    predicts the cost better than Gauss-Newton alone. With few noisy trials the residuals are
    as large as the model's curvature allows and plain Gauss-Newton zig-zags along the
    mu-sigma_k valley for dozens of iterations; with S it converges in a handful. Each
    iteration swings only the problems still running.
    """
    ev = partial(evaluate, fit=fit, jac=True, rtol=rtol, max_steps=max_steps)
    P, k = z0.shape
    lo, hi = prob.prior_mean - _BOX, prob.prior_mean + _BOX
    st = _state(np.clip(z0, lo, hi), data, prob, ev)
    S = np.zeros((P, k, k))
    use_S = np.zeros(P, bool)
    lam = np.full(P, _LAM0)
    n_iter = np.zeros(P, int)
    done = ~np.isfinite(st.cost)
    converged = np.zeros(P, bool)
    while not np.all(done):
        a = np.nonzero(~done)[0]
        cur, sub = st.take(a), prob.take(a)
        z_new = np.clip(cur.z + _damped_step(cur, S[a], use_S[a], lam[a]), lo[a], hi[a])
        step = z_new - cur.z
        new = _state(z_new, data.take(a), sub, ev)
        ok = np.isfinite(new.cost) & np.all(np.isfinite(new.J), axis=(1, 2))
        accept = ok & (new.cost <= cur.cost)
        # secant data: y = change of the gradient, y# = its part due to the change of J
        ysharp = np.einsum("pni,pn->pi", new.J - cur.J, new.w * new.r)
        S_n = _secant(S[a], step, new.g - cur.g, ysharp)
        drop = cur.cost - new.cost
        use_S[a] = np.where(ok, _secant_prefers(cur, S[a], step, drop), use_S[a])
        conv = accept & _converged(new, step, drop, cur.cost, sub, xtol, ftol)
        lam[a] = np.where(
            accept, np.maximum(lam[a] / 3.0, _LAM_MIN), np.minimum(lam[a] * 4.0, _LAM_MAX)
        )
        n_iter[a] += 1
        st.put(a[accept], new.take(accept))
        S[a[accept]] = S_n[accept]
        # at a bound or stationary while every step fails: stop
        stuck = lam[a] >= _LAM_MAX
        converged[a] |= conv
        done[a] |= conv | stuck | (n_iter[a] >= max_iter)
    return LMResult(st.z, st.r, st.J, st.regime, st.cost, n_iter, converged)


def grid_costs(zs, data: Data, prob: Problems, *, fit, rtol, max_steps):
    """Cost of every candidate zs (P, G, k) of each problem, (P, G): forward swings only."""
    P, G, k = zs.shape
    sub, dsub = prob.repeat(G), data.repeat(G)
    z = zs.reshape(P * G, k)
    th, _, _ = evaluate(
        z, dsub.base, dsub.conds, sub.mask, fit=fit, jac=False, rtol=rtol, max_steps=max_steps
    )
    r = np.where(sub.mask > 0, th - dsub.meas, 0.0)
    cost, _ = _terms(r, z, sub)
    return np.where(np.isfinite(cost), cost, np.inf).reshape(P, G)
