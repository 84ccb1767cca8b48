"""Robust pivoting action: the highest probability of success under actuation and perception noise.

Noise (a :class:`jaxpivot.action.noise.NoiseModel`, per trial, independent): the finger
distance is off by a uniform error in ``[-finger_distance, finger_distance]`` m (the paper's
gripper accuracy, 0.5 mm), the initial velocity by a normal relative error (sigma ``speed``
times omega0) and the believed initial angle by a normal error (sigma ``theta0`` rad); see
:func:`jaxpivot.action.noise.noise_scales` for the model's other fields. A trial succeeds when
the true rest angle lies within delta of theta_d; a finger distance pushed to ``d >= d0`` drops
the object (the swing returns NaN) and fails.

The probability is estimated by Monte Carlo with common random numbers: the same ``n_samples``
noise draws (Latin hypercube: each coordinate stratified, then shuffled; seeded) serve every
candidate and every task, so differences between candidates are not sampling noise of their
own. Candidates: for every allowed d with a success interval from ``refine``, ``n_cand`` evenly
spaced velocities across that interval plus refine's own point.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import jaxpivot._checks as _checks
from jaxpivot._checks import MAX_DRAWS
from jaxpivot._x64 import x64
from jaxpivot.action._search import direction, lane_params
from jaxpivot.action.noise import noise_scales, normal_quantile
from jaxpivot.action.types import SWING_OPTS, Choice
from jaxpivot.kernels import store as _kernel_store
from jaxpivot.pivot.dynamics import swing_core


def draws(seed: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Standardised noise draws, each (n,) float64: uniform in [-1, 1], normal, normal (Latin
    hypercube, numpy's generator seeded by ``seed``: no JAX operation, so nothing compiles)."""
    rng = np.random.default_rng(int(seed) % 2**64)
    u = (np.stack([rng.permutation(n) for _ in range(3)]) + rng.uniform(size=(3, n))) / n
    z = normal_quantile(np.clip(u[1:], 1e-12, 1 - 1e-12))
    return 2.0 * u[0] - 1.0, z[0], z[1]


def _hits(params, theta0, theta_d, g_p, alpha, d, omega, u_d, z_w, z_t, scale, delta, swing_opts):
    """Success of each lane: ``d``, ``omega`` (T, L) (magnitudes), standard draws (L,).

    Returns the success (T, L) and the oriented error (T, L), rad.
    """
    s = direction(theta0, theta_d)[:, None]
    col = lambda x: x[:, None]  # noqa: E731
    r = swing_core(
        lane_params(params, (theta0.shape[0], 1)),
        col(theta0) + scale[2] * z_t,
        s * omega * (1.0 + scale[1] * z_w),
        d + scale[0] * u_d,
        col(g_p),
        col(alpha),
        **swing_opts,
    )
    return jnp.abs(jnp.broadcast_to(r.theta_f, d.shape) - col(theta_d)) <= delta, s * (
        r.theta_f - col(theta_d)
    )


@partial(jax.jit, static_argnames=("swing_opts",))
def _hits_jit(
    params, theta0, theta_d, g_p, alpha, d, omega, u_d, z_w, z_t, scale, delta, *, swing_opts
):
    return _hits(
        params, theta0, theta_d, g_p, alpha, d, omega, u_d, z_w, z_t, scale, delta, dict(swing_opts)
    )


def _rates(params, tasks, d, omega, n, seed, scale, delta, nominal=False):
    """Success rates (T, C) of candidates ``d``, ``omega`` (T, C) on ``n`` shared draws each.

    With ``nominal`` the last of the ``n`` lanes per candidate is noise-free and its oriented
    error is returned too (T, C). Lanes are laid out flat (T, C n) so that both stages of
    :func:`robust_choice` reuse one compiled swing.
    """
    T, C = d.shape
    u_d, z_w, z_t = draws(seed, n)
    if nominal:
        for x in (u_d, z_w, z_t):
            x[-1] = 0.0
    rep = lambda x: np.repeat(np.asarray(x, np.float64), n, axis=-1)  # noqa: E731
    tile = lambda x: np.tile(x, C)  # noqa: E731
    args = (params, *tasks, rep(d), rep(omega), tile(u_d), tile(z_w), tile(z_t), scale,
            np.float64(delta))  # fmt: skip
    hit, e = _kernel_store.call(_hits_jit, "action-hits", args, {"swing_opts": SWING_OPTS},
                                probe=_kernel_store.nan_theta0)  # fmt: skip
    hit, e = np.asarray(hit).reshape(T, C, n), np.asarray(e).reshape(T, C, n)
    if nominal:
        return hit[..., :-1].mean(axis=-1), e[..., -1]
    return hit.mean(axis=-1), None


def candidates(per_d, n_cand: int):
    """(T, D, n_cand + 1) velocity magnitudes and validity from refine's per-d results."""
    t = np.linspace(0.0, 1.0, n_cand)
    lo, hi = per_d.lo[..., None], per_d.hi[..., None]
    w = np.concatenate([lo + (hi - lo) * t, per_d.omega[..., None]], axis=-1)
    ok = np.broadcast_to(per_d.ok[..., None], w.shape)
    return w, ok


class _Candidates(NamedTuple):
    """Every task's candidates, flat (T, C): C = D (n_cand + 1), refine's point last per d."""

    d: np.ndarray  # m
    omega: np.ndarray  # rad/s, magnitude
    ok: np.ndarray  # bool: the d has a success interval
    lo: np.ndarray  # rad/s: that interval
    hi: np.ndarray
    margin: np.ndarray  # rad/s
    per_d: int  # K = n_cand + 1 candidates per d


def _flat_candidates(d_set, per_d, n_cand) -> _Candidates:
    w, ok = candidates(per_d, n_cand)
    T, _, K = w.shape
    flat = lambda x: np.broadcast_to(x, w.shape).reshape(T, -1)  # noqa: E731
    wf = w.reshape(T, -1)
    lo, hi = flat(per_d.lo[..., None]), flat(per_d.hi[..., None])
    margin = np.minimum(wf - lo, hi - wf)
    return _Candidates(flat(np.asarray(d_set)[None, :, None]), wf, flat(ok), lo, hi, margin, K)


def robust_choice(
    params, theta0, theta_d, g_p, alpha, d_set, per_d, chosen: Choice, *, method, seed, delta
) -> tuple[Choice, np.ndarray]:
    """Replace refine's ``chosen`` (T,) by the candidate with the highest success estimate.

    ``method``: a :class:`jaxpivot.action.methods.Robust` (noise, n_samples, n_cand, n_final).
    Two stages, both with common random numbers: every candidate on ``n_samples`` draws; then
    the ``n_final`` best and refine's own choice on fresh draws (as many swings in all), whose
    estimate decides (this guards against picking a candidate for its lucky draws). Returns
    (choice, success probability (T,) from the second stage). Tasks without any success keep
    refine's nearest action with probability 0.
    """
    scale = np.asarray(noise_scales(method.noise), np.float64)
    c = _flat_candidates(d_set, per_d, method.n_cand)
    tasks, n = (theta0, theta_d, g_p, alpha), int(method.n_samples)
    r1, _ = _rates(params, tasks, c.d, c.omega, n, seed * 7919, scale, delta)
    r1 = np.where(c.ok, r1, -1.0)
    top = np.argsort(-(r1 + 1e-9 * np.tanh(c.margin)), axis=-1, kind="stable")
    ref = (np.asarray(chosen.index) * c.per_d + c.per_d - 1)[:, None]  # refine's own point
    cols = np.concatenate([top[:, : method.n_final], ref], axis=-1)
    take2 = lambda x: np.take_along_axis(x, cols, axis=-1)  # noqa: E731
    n2 = (c.d.shape[1] * n) // cols.shape[1]  # same lane count: same compiled swing
    r2, e2 = _rates(params, tasks, take2(c.d), take2(c.omega), n2, seed * 7919 + 1, scale, delta,
                    nominal=True)  # fmt: skip
    r2 = np.where(take2(c.ok), r2, -1.0)
    pick = _argbest(r2, take2(c.margin))[:, None]
    best = np.take_along_axis(cols, pick, axis=-1)[:, 0]
    p = np.take_along_axis(r2, pick, axis=-1)[:, 0]
    e_nom = np.take_along_axis(e2, pick, axis=-1)[:, 0]
    return _replace_choice(chosen, c, best, e_nom, delta), np.where(
        np.asarray(chosen.ok).astype(bool), np.maximum(p, 0.0), 0.0
    )


def _replace_choice(chosen: Choice, c: _Candidates, best, e_nom, delta) -> Choice:
    """``chosen`` with the feasible tasks' action set to candidate ``best`` (T,)."""
    take = lambda x: np.take_along_axis(x, best[:, None], axis=-1)[:, 0]  # noqa: E731
    feasible = np.asarray(chosen.ok).astype(bool)
    keep = lambda new, old: np.where(feasible, new, old)  # noqa: E731
    e = keep(e_nom, chosen.e)
    return chosen._replace(
        index=keep(best // c.per_d, chosen.index),
        omega=keep(take(c.omega), chosen.omega),
        e=e,
        margin=keep(take(c.margin), 0.0),
        lo=keep(take(c.lo), chosen.lo),
        hi=keep(take(c.hi), chosen.hi),
        ok=feasible & (np.abs(e) <= delta),
    )


def _argbest(rate, margin):
    key = rate + 1e-9 * np.tanh(margin)  # rate first, margin breaks ties
    return np.argmax(key, axis=-1)


@x64
def success_probability(
    params,
    theta0,
    theta_d,
    g_p,
    alpha,
    d,
    omega0,
    *,
    noise=None,
    n_samples: int = 2000,
    seed: int = 1,
    delta: float = 0.05,
) -> float:
    """Monte Carlo probability (in [0, 1]) that the action (d m, omega0 rad/s signed) succeeds.

    For checking a choice on fresh samples (use a seed other than the one that chose it).
    ``noise``: a :class:`jaxpivot.action.noise.NoiseModel` (default ``NoiseModel.paper()``);
    ``n_samples`` in [1, ``MAX_DRAWS``], ``seed`` an integer.
    """
    _checks.integer("n_samples", n_samples, 1, MAX_DRAWS)
    _checks.seed("seed", seed, None)
    scale = np.asarray(noise_scales(noise), np.float64)
    arr = lambda x: np.asarray([float(x)])  # noqa: E731
    s = 1.0 if theta_d >= theta0 else -1.0
    rate, _ = _rates(
        params,
        tuple(arr(v) for v in (theta0, theta_d, g_p, alpha)),
        np.array([[float(d)]]),
        np.array([[s * float(omega0)]]),
        int(n_samples),
        seed,
        scale,
        delta,
    )
    return float(rate[0, 0])
