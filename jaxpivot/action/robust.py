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

from jaxpivot._x64 import x64
from jaxpivot.action._search import direction, lane_params
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.dynamics import swing_core


@dataclasses.dataclass(frozen=True)
class ActionNoise:
    """Per-trial execution noise (SI units). Any object with these attributes is accepted, and so
    is :class:`jaxpivot.action.noise.NoiseModel` (``finger_distance``, ``speed``, ``theta0``).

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


# compatible field names: ours, then jaxpivot.action.noise.NoiseModel's
_ALIASES = (
    ("d_halfwidth", "finger_distance"),
    ("omega_rel_std", "speed"),
    ("theta0_std", "theta0"),
)


def _noise_values(noise) -> tuple[float, float, float]:
    """(d half-width m, relative omega sigma, theta0 sigma rad) from ActionNoise or NoiseModel.

    A ``NoiseModel``'s other errors (direction, friction, theta_f) are not modelled here.
    """
    noise = ActionNoise() if noise is None else noise
    vals = []
    for names in _ALIASES:
        found = [getattr(noise, n) for n in names if hasattr(noise, n)]
        if not found:
            raise InvalidInputError(f"noise needs one of {names}, got {noise!r}")
        vals.append(float(found[0]))
    ActionNoise(*vals)  # validates
    return tuple(vals)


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
    from jaxpivot.action.types import SWING_OPTS

    T, C = d.shape
    u_d, z_w, z_t = draws(seed, n)
    if nominal:
        u_d, z_w, z_t = (x.at[-1].set(0.0) for x in (u_d, z_w, z_t))
    rep = lambda x: np.repeat(x, n, axis=-1)  # noqa: E731
    tile = lambda x: jnp.tile(x, C)  # noqa: E731
    hit, e = _hits_jit(
        params,
        *tasks,
        jnp.asarray(rep(d)),
        jnp.asarray(rep(omega)),
        tile(u_d),
        tile(z_w),
        tile(z_t),
        scale,
        np.float64(delta),
        swing_opts=SWING_OPTS,
    )
    hit, e = np.asarray(hit).reshape(T, C, n), np.asarray(e).reshape(T, C, n)
    if nominal:
        return hit[..., :-1].mean(axis=-1), e[..., -1]
    return hit.mean(axis=-1), None


def candidates(per_d, n_cand: int):
    """(T, D, n_cand + 1) velocity magnitudes and validity from refine's per-d results."""
    t = np.linspace(0.0, 1.0, n_cand)
    lo, hi = per_d["lo"][..., None], per_d["hi"][..., None]
    w = np.concatenate([lo + (hi - lo) * t, per_d["omega"][..., None]], axis=-1)
    ok = np.broadcast_to(per_d["ok"][..., None], w.shape)
    return w, ok


def robust_choice(
    params,
    theta0,
    theta_d,
    g_p,
    alpha,
    d_set,
    per_d,
    chosen,
    *,
    noise,
    seed,
    n_samples,
    delta,
    n_cand: int = 5,
    n_final: int = 4,
):
    """Replace refine's ``chosen`` (T,) by the candidate with the highest success estimate.

    Two stages, both with common random numbers: every candidate on ``n_samples`` draws; then
    the ``n_final`` best and refine's own choice on ``4 n_samples`` fresh draws, whose estimate
    decides (this guards against picking a candidate for its lucky draws). Returns (chosen
    dict, success probability (T,) from the second stage). Tasks without any success keep
    refine's nearest action with probability 0.
    """

    scale = jnp.asarray(_noise_values(noise))
    w, ok = candidates(per_d, n_cand)
    T, D, K = w.shape
    dd = np.broadcast_to(np.asarray(d_set)[None, :, None], w.shape).reshape(T, -1)
    wf, okf = w.reshape(T, -1), ok.reshape(T, -1)
    lo, hi = (np.broadcast_to(per_d[k][..., None], w.shape).reshape(T, -1) for k in ("lo", "hi"))
    margin = np.minimum(wf - lo, hi - wf)
    tasks = (theta0, theta_d, g_p, alpha)
    r1, _ = _rates(params, tasks, dd, wf, int(n_samples), seed * 7919, scale, delta)
    r1 = np.where(okf, r1, -1.0)
    top = np.argsort(-(r1 + 1e-9 * np.tanh(margin)), axis=-1, kind="stable")[:, :n_final]
    ref = (np.asarray(chosen["index"]) * K + K - 1)[:, None]  # refine's own point
    cols = np.concatenate([top, ref], axis=-1)
    take2 = lambda x: np.take_along_axis(x, cols, axis=-1)  # noqa: E731
    n2 = (D * K * int(n_samples)) // cols.shape[1]  # same lane count: same compiled swing
    r2, e2 = _rates(params, tasks, take2(dd), take2(wf), n2, seed * 7919 + 1, scale, delta, True)
    r2 = np.where(take2(okf), r2, -1.0)
    pick = _argbest(r2, take2(margin))
    best = np.take_along_axis(cols, pick[:, None], axis=-1)[:, 0]
    take = lambda x: np.take_along_axis(x, best[:, None], axis=-1)[:, 0]  # noqa: E731
    feasible = np.asarray(chosen["ok"]).astype(bool)
    di = best // K
    e_nom = np.take_along_axis(e2, pick[:, None], axis=-1)[:, 0]
    out = dict(chosen)
    out.update(
        index=np.where(feasible, di, chosen["index"]),
        omega=np.where(feasible, take(wf), chosen["omega"]),
        e=np.where(feasible, e_nom, chosen["e"]),
        margin=np.where(feasible, take(margin), 0.0),
        lo=np.where(feasible, take(lo), chosen["lo"]),
        hi=np.where(feasible, take(hi), chosen["hi"]),
    )
    out["ok"] = feasible & (np.abs(out["e"]) <= delta)
    p = np.take_along_axis(r2, pick[:, None], axis=-1)[:, 0]
    return out, np.where(feasible, np.maximum(p, 0.0), 0.0)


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
    """
    scale = jnp.asarray(_noise_values(noise))
    arr = lambda x: jnp.asarray([float(x)])  # noqa: E731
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
