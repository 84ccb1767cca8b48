"""Robust pivoting action: the highest probability of success under actuation and perception noise.

Noise (:class:`ActionNoise`, per trial, independent): the finger distance is off by a uniform
error in ``[-d_halfwidth, d_halfwidth]`` m (the paper's gripper accuracy, 0.5 mm), the initial
velocity by a normal relative error (sigma ``omega_rel_std`` times omega0) and the believed
initial angle by a normal error (sigma ``theta0_std`` rad). A trial succeeds when the true rest
angle lies within delta of theta_d; a finger distance pushed to ``d >= d0`` drops the object
(the swing returns NaN) and fails.

The probability is estimated by Monte Carlo with common random numbers: the same ``n_samples``
noise draws (Latin hypercube: each coordinate stratified, then shuffled; seeded) serve every
candidate and every task, so differences between candidates are not sampling noise of their
own. Candidates: for every allowed d with a success interval from ``refine``, ``n_cand`` evenly
spaced velocities across that interval plus refine's own point.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtri

from ._search import direction, lane_params
from ._x64 import x64
from .dynamics import swing_core
from .errors import InvalidInputError


@dataclasses.dataclass(frozen=True)
class ActionNoise:
    """Per-trial execution noise (SI units). Any object with these attributes is accepted.

    Attributes:
        d_halfwidth: finger distance error, uniform in +-d_halfwidth, m (default 0.5 mm).
        omega_rel_std: sigma of the relative omega0 error (default 0.05, i.e. 5 %).
        theta0_std: sigma of the initial-angle error, rad (default 1 deg).
    """

    d_halfwidth: float = 5e-4
    omega_rel_std: float = 0.05
    theta0_std: float = float(np.deg2rad(1.0))

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (np.isfinite(v) and v >= 0):
                raise InvalidInputError(f"ActionNoise.{f.name} must be finite and >= 0, got {v!r}")


def _noise_values(noise) -> tuple[float, float, float]:
    noise = ActionNoise() if noise is None else noise
    try:
        vals = tuple(float(getattr(noise, k)) for k in ("d_halfwidth", "omega_rel_std", "theta0_std"))
    except AttributeError as exc:
        raise InvalidInputError(
            f"noise must have d_halfwidth, omega_rel_std, theta0_std, got {noise!r}"
        ) from exc
    ActionNoise(*vals)  # validates
    return vals


def draws(seed: int, n: int):
    """Standardised noise draws, each (n,): uniform in [-1, 1], normal, normal (Latin hypercube)."""
    key = jax.random.PRNGKey(int(seed))
    k = jax.random.split(key, 6)
    out = []
    for i in range(3):
        strata = jax.random.permutation(k[i], n)
        u = (strata + jax.random.uniform(k[3 + i], (n,))) / n
        out.append(2.0 * u - 1.0 if i == 0 else ndtri(jnp.clip(u, 1e-12, 1 - 1e-12)))
    return tuple(out)


def _success_rate(params, theta0, theta_d, g_p, alpha, d, omega, u_d, z_w, z_t, scale, delta,
                  swing_opts):  # fmt: skip
    """Fraction of noisy trials within delta; ``d``, ``omega`` (T, C), draws (N,). -> (T, C)."""
    T, C = d.shape
    N = u_d.shape[0]
    s = direction(theta0, theta_d)[:, None, None]
    col = lambda x: x[:, None, None]  # noqa: E731
    p = lane_params(params, (T, 1, 1))
    r = swing_core(
        p, col(theta0) + scale[2] * z_t, s * omega[..., None] * (1.0 + scale[1] * z_w),
        d[..., None] + scale[0] * u_d, col(g_p), col(alpha), **swing_opts,
    )  # fmt: skip
    hit = jnp.abs(jnp.broadcast_to(r.theta_f, (T, C, N)) - col(theta_d)) <= delta
    return jnp.mean(hit, axis=-1)


@partial(jax.jit, static_argnames=("swing_opts",))
def _rate_jit(params, theta0, theta_d, g_p, alpha, d, omega, u_d, z_w, z_t, scale, delta, *,
              swing_opts):  # fmt: skip
    return _success_rate(params, theta0, theta_d, g_p, alpha, d, omega, u_d, z_w, z_t, scale,
                         delta, dict(swing_opts))  # fmt: skip


def candidates(per_d, n_cand: int):
    """(T, D, n_cand + 1) velocity magnitudes and validity from refine's per-d results."""
    t = np.linspace(0.0, 1.0, n_cand)
    lo, hi = per_d["lo"][..., None], per_d["hi"][..., None]
    w = np.concatenate([lo + (hi - lo) * t, per_d["omega"][..., None]], axis=-1)
    ok = np.broadcast_to(per_d["ok"][..., None], w.shape)
    return w, ok


def robust_choice(params, theta0, theta_d, g_p, alpha, d_set, per_d, chosen, *, noise, seed,
                  n_samples, delta, n_cand: int = 5, n_final: int = 4):  # fmt: skip
    """Replace refine's ``chosen`` (T,) by the candidate with the highest success estimate.

    Two stages, both with common random numbers: every candidate on ``n_samples`` draws; then
    the ``n_final`` best and refine's own choice on ``4 n_samples`` fresh draws, whose estimate
    decides (this guards against picking a candidate for its lucky draws). Returns (chosen
    dict, success probability (T,) from the second stage). Tasks without any success keep
    refine's nearest action with probability 0.
    """
    from .actions import SWING_OPTS

    scale = jnp.asarray(_noise_values(noise))
    w, ok = candidates(per_d, n_cand)
    T, D, K = w.shape
    dd = np.broadcast_to(np.asarray(d_set)[None, :, None], w.shape).reshape(T, -1)
    wf, okf = w.reshape(T, -1), ok.reshape(T, -1)
    lo, hi = (np.broadcast_to(per_d[k][..., None], w.shape).reshape(T, -1) for k in ("lo", "hi"))
    margin = np.minimum(wf - lo, hi - wf)

    def rates(cols, n, stream):
        u_d, z_w, z_t = draws(seed * 7919 + stream, int(n))
        take = lambda x: np.take_along_axis(x, cols, axis=-1)  # noqa: E731
        r = _rate_jit(params, theta0, theta_d, g_p, alpha, jnp.asarray(take(dd)),
                      jnp.asarray(take(wf)), u_d, z_w, z_t, scale, jnp.float64(delta),
                      swing_opts=SWING_OPTS)  # fmt: skip
        return np.where(take(okf), np.asarray(r), -1.0)

    all_cols = np.broadcast_to(np.arange(D * K), (T, D * K))
    r1 = rates(all_cols, n_samples, 0)
    top = np.argsort(-(r1 + 1e-9 * np.tanh(margin)), axis=-1, kind="stable")[:, :n_final]
    ref = (np.asarray(chosen["index"]) * K + K - 1)[:, None]  # refine's own point
    cols = np.concatenate([top, ref], axis=-1)
    r2 = rates(cols, 4 * n_samples, 1)
    pick = _argbest(r2, np.take_along_axis(margin, cols, axis=-1))
    best = np.take_along_axis(cols, pick[:, None], axis=-1)[:, 0]
    take = lambda x: np.take_along_axis(x, best[:, None], axis=-1)[:, 0]  # noqa: E731
    feasible = np.asarray(chosen["ok"]).astype(bool)
    di = best // K
    e_nom = _nominal_error(params, theta0, theta_d, g_p, alpha, np.asarray(d_set)[di], take(wf))
    out = dict(chosen)
    out.update(
        index=np.where(feasible, di, chosen["index"]), omega=np.where(feasible, take(wf), chosen["omega"]),
        e=np.where(feasible, e_nom, chosen["e"]), margin=np.where(feasible, take(margin), 0.0),
        lo=np.where(feasible, take(lo), chosen["lo"]), hi=np.where(feasible, take(hi), chosen["hi"]),
    )  # fmt: skip
    out["ok"] = feasible & (np.abs(out["e"]) <= delta)
    p = np.take_along_axis(r2, pick[:, None], axis=-1)[:, 0]
    return out, np.where(feasible, np.maximum(p, 0.0), 0.0)


def _argbest(rate, margin):
    key = rate + 1e-9 * np.tanh(margin)  # rate first, margin breaks ties
    return np.argmax(key, axis=-1)


@partial(jax.jit, static_argnames=("swing_opts",))
def _nominal_jit(params, theta0, theta_d, g_p, alpha, d, omega, *, swing_opts):
    s = direction(theta0, theta_d)
    r = swing_core(lane_params(params, theta0.shape), theta0, s * omega, d, g_p, alpha,
                   **dict(swing_opts))  # fmt: skip
    return s * (r.theta_f - theta_d)


def _nominal_error(params, theta0, theta_d, g_p, alpha, d, omega):
    from .actions import SWING_OPTS

    return np.asarray(_nominal_jit(params, theta0, theta_d, g_p, alpha, jnp.asarray(d),
                                   jnp.asarray(omega), swing_opts=SWING_OPTS))  # fmt: skip


@x64
def success_probability(params, theta0, theta_d, g_p, alpha, d, omega0, *, noise=None,
                        n_samples: int = 2000, seed: int = 1, delta: float = 0.05) -> float:  # fmt: skip
    """Monte Carlo probability (in [0, 1]) that the action (d m, omega0 rad/s signed) succeeds.

    For checking a choice on fresh samples (use a seed other than the one that chose it).
    """
    from .actions import SWING_OPTS

    scale = jnp.asarray(_noise_values(noise))
    u_d, z_w, z_t = draws(seed, int(n_samples))
    arr = lambda x: jnp.asarray([float(x)])  # noqa: E731
    s = 1.0 if theta_d >= theta0 else -1.0
    rate = _rate_jit(params, arr(theta0), arr(theta_d), arr(g_p), arr(alpha),
                     jnp.asarray([[float(d)]]), jnp.asarray([[s * float(omega0)]]), u_d, z_w, z_t,
                     scale, jnp.float64(delta), swing_opts=SWING_OPTS)  # fmt: skip
    return float(rate[0, 0])
