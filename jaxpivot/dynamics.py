"""The pivot swing (paper eqs. 1-4): from (theta0, omega0) to the rest angle, batched in JAX.

Model, with J = I + m r^2, G = m g_p r, C = sigma_k (d0 - d) and C_s = sigma_k_static (d0 - d):

* sliding:  J theta'' = G sin(theta + alpha) - mu theta' - C sgn(theta')
* at rest:  the object stays put while |G sin(theta + alpha)| <= max(C_s, C). (Where C_s < C a
  stopped object cannot start moving either: sliding either way would decelerate at once.)

Angles are in rad and never wrapped; times in s; torques in N m.

Integration (all arrays, elementwise, so one code path serves one case and a million):

* Dormand-Prince 5(4) with per-lane adaptive steps (``rtol``/``atol``) in a single
  ``lax.while_loop`` that runs until every lane is done.
* A stop (theta' = 0) is located by Newton's method on the length of the step that crosses it
  (|theta'| < 1e-10 rad/s at the end). There the static condition decides between sticking and
  a reversal (Karnopp's switch without a velocity band, so there is no chatter).
* Creep: when gravity's torque exceeds the Coulomb level, the sliding object approaches the angle
  theta* where G sin(theta* + alpha) = C sgn(theta') and, if that equilibrium is overdamped, never
  reaches theta' = 0 in finite time. A closed-form phase-plane test (below the fast eigen-line of
  the linearisation at theta*, which bounds the nonlinear motion) proves that the object will
  never cross theta*; the rest angle is then theta* exactly (regime CREEP) and ``t_stop`` is the
  linearised time to come within 1e-6 rad of it.

``rest_angle`` and ``swing`` validate concrete inputs and run in float64 (see ``jaxpivot._x64``);
``swing_core`` is the pure, jittable, forward-differentiable core with no checks. Forward mode
(``jax.jvp``, ``jax.jacfwd``) works through it; reverse mode does not go through ``while_loop``.
"""

from __future__ import annotations

import enum
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._x64 import x64
from .errors import InvalidInputError, NotHeldError
from .params import ObjectParams


class Regime(enum.IntEnum):
    """How a swing ended (one code per lane)."""

    STICK = 0  #: came to rest (theta' = 0) and static friction holds it
    CREEP = 1  #: slides asymptotically into the angle where gravity equals the Coulomb level
    STATIC = 2  #: never moved: omega0 = 0 and static friction holds at theta0
    NOT_HELD = 3  #: d >= d0, no normal force; theta_f is NaN
    MAX_STEPS = 4  #: did not finish within max_steps; theta_f is the last angle reached
    INVALID = 5  #: a NaN or infinite input; theta_f is NaN


class SwingResult(NamedTuple):
    """Outcome of swings, each field broadcast to the inputs' common shape ``S``.

    ``trace_*`` fields are present (shape ``S + (max_steps + 1,)``) only when ``trace=True``;
    past ``n_steps`` they repeat the final state.
    """

    theta_f: jax.Array  # S, rad, rest angle (NaN where not held / invalid)
    t_stop: jax.Array  # S, s, time of the stop (creep: time to within 1e-6 rad)
    regime: jax.Array  # S, int32, a Regime code
    n_steps: jax.Array  # S, int32, integrator iterations used
    trace_t: jax.Array | None = None  # S + (K,), s
    trace_theta: jax.Array | None = None  # S + (K,), rad
    trace_omega: jax.Array | None = None  # S + (K,), rad/s


# Dormand-Prince 5(4) tableau
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)
_B5 = _A[6] + (0.0,)
_B4 = (5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40)
_E = tuple(b5 - b4 for b5, b4 in zip(_B5, _B4, strict=True))

_SETTLE = 1e-6  # rad: creep "stop time" is when |theta - theta*| falls below this
_TWO_PI = 2.0 * np.pi


def _coefficients(params: ObjectParams, d, g_p):
    J = params.total_inertia
    G = params.gravity_torque(g_p)
    C = params.coulomb_torque(d)
    Cs = params.static_coefficient * (params.d0 - d)
    return J, G, C, jnp.maximum(Cs, C), params.mu


def _init_state(theta0, omega0, J, G, C, Cthr, alpha, held, valid):
    tau_g = G * jnp.sin(theta0 + alpha)
    at_rest = omega0 == 0.0
    static = at_rest & (jnp.abs(tau_g) <= Cthr)
    s = jnp.where(at_rest, jnp.sign(tau_g), jnp.sign(omega0))
    s = jnp.where(s == 0, 1.0, s)
    regime = jnp.full(jnp.shape(theta0), int(Regime.MAX_STEPS), jnp.int32)
    regime = jnp.where(static, int(Regime.STATIC), regime)
    regime = jnp.where(~held, int(Regime.NOT_HELD), regime)
    regime = jnp.where(~valid, int(Regime.INVALID), regime)
    done = static | ~held | ~valid
    return s, regime, done


def swing_core(
    params: ObjectParams,
    theta0,
    omega0,
    d,
    g_p,
    alpha,
    *,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 4000,
    h_max: float = np.inf,
    trace: bool = False,
) -> SwingResult:
    """Pure swing for arrays that broadcast together (no validation, traceable).

    Args:
        params: object parameters (fields broadcast with the other arguments).
        theta0: initial angle, rad. omega0: commanded initial angular velocity, rad/s (scaled by
            ``params.transmission``). d: finger distance, m. g_p: in-plane gravity, m/s^2.
            alpha: angle between gravity and the gripper, rad (eq. 1).
        rtol, atol: integrator tolerances (relative; absolute in rad, rad/s and s).
        max_steps: iteration cap; lanes still moving then get ``Regime.MAX_STEPS``.
        h_max: largest time step, s (use a small one for smooth traces).
        trace: record the state after each iteration (for plotting one swing).
    """
    omega0 = omega0 * params.transmission
    args = jnp.broadcast_arrays(
        *(jnp.asarray(a) for a in (theta0, omega0, d, g_p, alpha)),
        *(jnp.asarray(x) for x in jax.tree_util.tree_leaves(params)),
    )
    shape = args[0].shape
    theta0, omega0, d, g_p, alpha = args[:5]
    params = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(params), args[5:])
    J, G, C, Cthr, mu = _coefficients(params, d, g_p)
    finite = jnp.isfinite(theta0) & jnp.isfinite(omega0) & jnp.isfinite(d)
    finite = finite & jnp.isfinite(g_p) & jnp.isfinite(alpha)
    held = d < params.d0
    valid = finite
    # work on safe values in lanes that are done from the start
    safe = lambda x, v: jnp.where(held & valid, x, v)  # noqa: E731
    theta0s, omega0s, alphas = safe(theta0, 0.0), safe(omega0, 0.0), safe(alpha, 0.0)
    C, Cthr = safe(C, 1.0), safe(Cthr, 1.0)
    G = safe(jnp.abs(G), 0.0)
    s, regime, done = _init_state(theta0s, omega0s, J, G, C, Cthr, alphas, held, valid)
    tau = jnp.minimum(J / jnp.maximum(mu, 1e-300), jnp.sqrt(J / jnp.maximum(jnp.maximum(G, C), 1e-300)))

    # per-lane constants, hoisted out of the loop (flattened to 1-D)
    ratio = jnp.clip(C / jnp.where(G > 0, G, 1.0), 0.0, 1.0)
    K = G * jnp.sqrt(jnp.maximum(1.0 - ratio**2, 0.0))  # stiffness at theta*, N m / rad
    disc = mu**2 - 4.0 * J * K
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    asr = jnp.arcsin(ratio)
    consts = dict(
        gJ=G / J, mJ=mu / J, cJ=C / J, alpha=alphas, G=G, Cthr=Cthr, asr=asr,
        fast=(mu + sq) / (2.0 * J),  # 1/s, rates of the linearised overdamped motion at theta*
        slow=jnp.maximum((mu - sq) / (2.0 * J), 1e-300),
        span=np.pi - 2.0 * asr,  # from the unstable equilibrium behind to theta*
        can_creep=(G > 0) & (C < G) & (disc > 0),
    )  # fmt: skip
    zero = jnp.zeros(shape)
    state = dict(
        theta=theta0s, omega=omega0s, t=zero, h=jnp.minimum(0.02 * tau, h_max), hl=zero, s=s,
        mode=jnp.zeros(shape, bool), done=done, regime=regime, n=jnp.zeros(shape, jnp.int32),
        gap=zero,  # creep: distance to theta* when the creep was recognised, rad
    )  # fmt: skip
    flat = lambda tree: jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, shape).ravel(), tree)  # noqa: E731
    consts, state = flat(consts), flat(state)
    step = partial(_step, rtol=rtol, atol=atol, h_max=h_max)
    size = int(np.prod(shape))

    if trace:
        state, (bt, bth, bom) = _run_traced(step, state, consts, max_steps)
        extra = tuple(b.reshape(shape + (max_steps + 1,)) for b in (bt, bth, bom))
    else:
        state = _run_chunked(step, state, consts, max_steps, size)
        extra = (None, None, None)
    st = jax.tree_util.tree_map(lambda x: x.reshape(shape), state)
    theta_f = jnp.where(held & valid, st["theta"], jnp.nan)
    # creep: add the linearised time to close the remaining gap to within _SETTLE
    slow = consts["slow"].reshape(shape)
    settle = jnp.log(jnp.maximum(st["gap"], _SETTLE) / _SETTLE) / slow
    t_stop = jnp.where(st["regime"] == int(Regime.CREEP), st["t"] + settle, st["t"])
    return SwingResult(theta_f, t_stop, st["regime"], st["n"], *extra)


def _rk_step(theta, omega, h, cs, c, rtol, atol):
    """One Dormand-Prince 5(4) step of (theta, omega) over time h.

    Returns the 5th-order solution, the error ratio (<= 1: accepted) and the angular
    accelerations at the start and at the new point (the last stage, first-same-as-last).
    """
    gJ, mJ, alpha = c["gJ"], c["mJ"], c["alpha"]
    k1, k2 = [], []
    for i in range(7):
        if i == 0:
            z1, z2 = theta, omega
        else:
            z1 = theta + h * sum(a * k for a, k in zip(_A[i], k1, strict=False) if a != 0)
            z2 = omega + h * sum(a * k for a, k in zip(_A[i], k2, strict=False) if a != 0)
        k1.append(z2)
        k2.append(gJ * jnp.sin(z1 + alpha) - mJ * z2 - cs)
    n1 = theta + h * sum(b * k for b, k in zip(_B5, k1, strict=True) if b != 0)
    n2 = omega + h * sum(b * k for b, k in zip(_B5, k2, strict=True) if b != 0)
    e1 = h * sum(e * k for e, k in zip(_E, k1, strict=True) if e != 0)
    e2 = h * sum(e * k for e, k in zip(_E, k2, strict=True) if e != 0)
    sc1 = atol + rtol * jnp.maximum(jnp.abs(theta), jnp.abs(n1))
    sc2 = atol + rtol * jnp.maximum(jnp.abs(omega), jnp.abs(n2))
    err = jnp.maximum(jnp.abs(e1) / sc1, jnp.abs(e2) / sc2)
    return n1, n2, err, k2[0], k2[6]


def _new_size(h, err):
    fac = 0.9 * jnp.where(err > 0, err, 1e-10) ** -0.2
    return jax.lax.stop_gradient(h * jnp.clip(fac, 0.2, 5.0))


_ARRIVE = 1e-6  # rad/s: |omega| below this ends a stop's Newton search (the neglected travel
# omega^2 / (2 |theta''|) is below 1e-12 rad)


def _hermite_root(w0, d0, w1, d1):
    """Root in (0, 1) of the cubic Hermite interpolant of omega over a step.

    w0, w1: omega at the ends (opposite signs); d0, d1: their derivatives times the step.
    A few Newton iterations from the secant root; the result seeds the exact search.
    """
    tau = w0 / jnp.where(w0 != w1, w0 - w1, 1.0)
    for _ in range(3):
        t2, t3 = tau * tau, tau * tau * tau
        p = (2 * t3 - 3 * t2 + 1) * w0 + (t3 - 2 * t2 + tau) * d0 + (-2 * t3 + 3 * t2) * w1
        p = p + (t3 - t2) * d1
        dp = (6 * t2 - 6 * tau) * (w0 - w1) + (3 * t2 - 4 * tau + 1) * d0 + (3 * t2 - 2 * tau) * d1
        tau = jnp.clip(tau - p / jnp.where(dp != 0, dp, 1.0), 0.0, 1.0)
    return tau


def _step(st, c, *, rtol, atol, h_max):
    """Advance every active lane by one integrator iteration.

    Mode 0 takes adaptive steps. When an accepted step would carry omega through zero, the lane
    switches to mode 1 and searches the step length that ends at omega = 0 by Newton's method
    (from the same start; the derivative of omega at the end is the last stage), then applies
    the static test there.
    """
    theta, omega, t, h, hl, s = (st[k] for k in ("theta", "omega", "t", "h", "hl", "s"))
    mode, done = st["mode"], st["done"]
    active = ~done
    alpha = c["alpha"]

    # -- creep test (mode 0) ----------------------------------------------------------------
    # theta*: nearest stable sliding equilibrium ahead, G sin(theta* + alpha) = C s
    base = np.pi - s * c["asr"]
    u = theta + alpha
    k = jnp.where(s > 0, jnp.ceil((u - base) / _TWO_PI), jnp.floor((u - base) / _TWO_PI))
    th_star = base + _TWO_PI * k - alpha
    x = s * (theta - th_star)  # <= 0: still behind theta*
    v = s * omega
    # Below the fast eigen-line of the linearisation the object cannot cross theta*: the true
    # restoring torque f(x) = K sin(-x) - C (1 - cos x) never exceeds the linear K (-x), so the
    # linear motion bounds the true one from above in the phase plane. This holds anywhere
    # between the unstable equilibrium behind and theta*.
    creep = active & ~mode & c["can_creep"] & (v >= 0) & (-x < c["span"])
    creep = creep & (c["fast"] * x + v < 0)

    # -- one step of length h (mode 0) or hl (mode 1) from the current state ---------------
    hh = jnp.where(mode, hl, h)
    n1, n2, err, a_start, a_end = _rk_step(theta, omega, hh, c["cJ"] * s, c, rtol, atol)
    finite = jnp.isfinite(err) & jnp.isfinite(n1) & jnp.isfinite(n2)
    ok = finite & (err <= 1.0)
    err = jnp.where(jnp.isfinite(err), err, 1e10)

    # mode 0
    free = active & ~mode & ~creep
    crossed = free & ok & (s * n2 < 0)
    take = free & ok & ~crossed
    h_next = jnp.minimum(_new_size(h, err), h_max)
    first = h * _hermite_root(omega, a_start * h, n2, a_end * h)
    # mode 1: Newton on the step length, kept inside (0, h]
    search = active & mode & finite
    arrive = search & (jnp.abs(n2) <= _ARRIVE)
    newton = hl - n2 / jnp.where(a_end != 0, a_end, 1.0)
    newton = jnp.where((newton > 0) & (newton <= h), newton, 0.5 * hl)

    moved = take | arrive
    theta_new = jnp.where(moved, n1, jnp.where(creep, th_star, theta))
    omega_new = jnp.where(take, n2, jnp.where(arrive | creep, 0.0, omega))
    t_new = jnp.where(moved, t + hh, t)

    # at a stop: stick or reverse (Karnopp: static friction takes whatever torque it can hold)
    tau_g = c["G"] * jnp.sin(theta_new + alpha)
    stick = arrive & (jnp.abs(tau_g) <= c["Cthr"])
    reverse = arrive & ~stick
    regime = jnp.where(stick, int(Regime.STICK), st["regime"])
    regime = jnp.where(creep, int(Regime.CREEP), regime)
    return dict(
        theta=theta_new,
        omega=omega_new,
        t=t_new,
        h=jnp.where(free & ~crossed, h_next, h),
        hl=jnp.where(crossed, jnp.clip(first, 1e-3 * h, h), jnp.where(search, newton, hl)),
        s=jnp.where(reverse, jnp.sign(tau_g), s),
        mode=jnp.where(crossed, True, jnp.where(arrive, False, mode)),
        done=done | stick | creep,
        regime=regime,
        n=st["n"] + active.astype(jnp.int32),
        gap=jnp.where(creep, -x, st["gap"]),
    )


_COMPACT_AFTER = 16  # iterations before the unfinished lanes are packed together
_COMPACT_SHARE = 8  # the packed batch is 1/8 of the full one


def _live(st, max_steps):
    return ~st["done"] & (st["n"] < max_steps)


def _loop(step, st, c, max_steps, budget=None):
    def cond(carry):
        st, it = carry
        more = jnp.any(_live(st, max_steps))
        return more if budget is None else more & (it < budget)

    def body(carry):
        st, it = carry
        new = step(st, c)
        # lanes past their step cap stay frozen
        frozen = st["n"] >= max_steps
        new = jax.tree_util.tree_map(lambda a, b: jnp.where(frozen, b, a), new, st)
        return new, it + 1

    return jax.lax.while_loop(cond, body, (st, jnp.asarray(0, jnp.int32)))[0]


def _run(step, st, c, max_steps, size):
    """Run all lanes to the end; after a few iterations, pack the stragglers together.

    A batched while loop costs as many iterations as its slowest lane needs. Most swings end
    in about a dozen iterations, a few need three times that: after ``_COMPACT_AFTER``
    iterations the unfinished lanes are gathered into a batch 1/8 the size, run to the end and
    scattered back (repeatedly, if more than 1/8 remain).
    """
    cap = size // _COMPACT_SHARE
    if cap < 64:
        return _loop(step, st, c, max_steps)
    st = _loop(step, st, c, max_steps, budget=_COMPACT_AFTER)

    def cond(st):
        return jnp.any(_live(st, max_steps))

    def body(st):
        (idx,) = jnp.nonzero(_live(st, max_steps), size=cap, fill_value=size)
        gather = lambda x: jnp.take(x, idx, mode="clip")  # noqa: E731
        sub, subc = jax.tree_util.tree_map(gather, st), jax.tree_util.tree_map(gather, c)
        sub["done"] = sub["done"] | (idx >= size)
        sub = _loop(step, sub, subc, max_steps)
        return jax.tree_util.tree_map(lambda x, y: x.at[idx].set(y, mode="drop"), st, sub)

    return jax.lax.while_loop(cond, body, st)


_CHUNK = 8192  # lanes per chunk: keeps the loop's working set in cache


def _run_chunked(step, st, c, max_steps, size):
    """Run large batches chunk by chunk (``lax.map``): same result, better cache use."""
    if size <= 2 * _CHUNK:
        return _run(step, st, c, max_steps, size)
    n_chunks = -(-size // _CHUNK)
    pad = n_chunks * _CHUNK - size

    def split(x):
        x = jnp.concatenate([x, jnp.broadcast_to(x[:1], (pad,))]) if pad else x
        return x.reshape(n_chunks, _CHUNK)

    st_c, c_c = jax.tree_util.tree_map(split, st), jax.tree_util.tree_map(split, c)
    out = jax.lax.map(lambda sc: _run(step, sc[0], sc[1], max_steps, _CHUNK), (st_c, c_c))
    return jax.tree_util.tree_map(lambda x: x.reshape(-1)[:size], out)


def _run_traced(step, st, c, max_steps):
    """Like ``_run`` without packing, recording (t, theta, omega) after every iteration."""
    steps = jnp.arange(max_steps + 1)

    def body(i, carry):
        st, bufs = carry
        new = step(st, c)
        new = jax.tree_util.tree_map(lambda a, b: jnp.where(st["done"], b, a), new, st)
        rec = steps[None, :] >= i + 1
        bufs = tuple(jnp.where(rec, new[k][:, None], b) for k, b in zip(("t", "theta", "omega"), bufs, strict=True))
        return new, bufs

    init = tuple(jnp.broadcast_to(st[k][:, None], st[k].shape + (max_steps + 1,)) for k in ("t", "theta", "omega"))

    def cond(carry):
        i, (st, _) = carry
        return jnp.any(~st["done"]) & (i < max_steps)

    def wbody(carry):
        i, inner = carry
        return i + 1, body(i, inner)

    _, (st, bufs) = jax.lax.while_loop(cond, wbody, (jnp.asarray(0, jnp.int32), (st, init)))
    return st, bufs


@partial(jax.jit, static_argnames=("rtol", "atol", "max_steps", "h_max", "trace"))
def _swing_jit(params, theta0, omega0, d, g_p, alpha, *, rtol, atol, max_steps, h_max, trace):
    return swing_core(
        params, theta0, omega0, d, g_p, alpha,
        rtol=rtol, atol=atol, max_steps=max_steps, h_max=h_max, trace=trace,
    )  # fmt: skip


def _as_f64(name, value):
    try:
        arr = jnp.asarray(value, dtype=jnp.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a real number or array, got {value!r}") from exc
    return arr


def _check(params, d, arrays, *, allow_bad_lanes: bool):
    if not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be an ObjectParams, got {type(params).__name__}")
    if allow_bad_lanes:
        return
    for name, arr in arrays.items():
        if not bool(jnp.all(jnp.isfinite(arr))):
            raise InvalidInputError(f"{name} must be finite (got NaN or inf in {np.asarray(arr)!r})")
    d0 = jnp.asarray(params.d0)
    if bool(jnp.any(d >= d0)):
        raise NotHeldError(
            f"finger distance d={np.asarray(d)!r} m is not below d0={np.asarray(d0)!r} m: "
            "the fingers exert no normal force and the object is not held; "
            f"allowed 0 <= d < d0"
        )
    if bool(jnp.any(d < 0)):
        raise InvalidInputError(f"finger distance d must be >= 0 m, got {np.asarray(d)!r}")


@x64
def swing(
    params: ObjectParams,
    theta0,
    omega0,
    d,
    g_p,
    alpha,
    *,
    trace: bool = False,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 4000,
    h_max: float | None = None,
) -> SwingResult:
    """Swing(s) to rest with the stop time and regime; never raises per lane.

    Broadcasts all arguments (and array fields of ``params``) like numpy. Lanes with ``d >= d0``
    get ``Regime.NOT_HELD``, lanes with NaN inputs ``Regime.INVALID``, both with theta_f = NaN.

    Args:
        params: object parameters. theta0: rad. omega0: rad/s (signed). d: finger distance, m.
        g_p: in-plane gravity, m/s^2. alpha: rad (eq. 1).
        trace: also return theta(t), omega(t) at every integrator step (for one swing's plot;
            ``h_max`` defaults to 2 ms then).

    Example:
        >>> r = swing(ObjectParams.paper(), 0.42, 3.0, 0.0179, 9.7, np.deg2rad(-169), trace=True)
        >>> r.regime, r.theta_f  # doctest: +SKIP
    """
    arrays = {k: _as_f64(k, v) for k, v in dict(theta0=theta0, omega0=omega0, d=d, g_p=g_p,
                                                  alpha=alpha).items()}  # fmt: skip
    _check(params, arrays["d"], arrays, allow_bad_lanes=True)
    if h_max is None:
        h_max = 2e-3 if trace else float("inf")
    return _swing_jit(
        params, *arrays.values(), rtol=rtol, atol=atol, max_steps=max_steps,
        h_max=float(h_max), trace=trace,
    )  # fmt: skip


@x64
def rest_angle(params: ObjectParams, theta0, omega0, d, g_p, alpha, **options):
    """Rest angle theta_f in rad after the swing (paper eqs. 1-4).

    Broadcasts like numpy: scalars in, a 0-d array out; arrays in, an array of the broadcast
    shape out. Raises ``NotHeldError`` if any ``d >= d0`` and ``InvalidInputError`` on NaN
    inputs (use :func:`swing` for per-lane status codes instead).

    Example:
        >>> float(rest_angle(ObjectParams.paper(), 0.0, 5.0, 0.0179, 0.0, 0.0))  # doctest: +SKIP
    """
    arrays = {k: _as_f64(k, v) for k, v in dict(theta0=theta0, omega0=omega0, d=d, g_p=g_p,
                                                  alpha=alpha).items()}  # fmt: skip
    _check(params, arrays["d"], arrays, allow_bad_lanes=False)
    res = swing(params, *arrays.values(), **options)
    return res.theta_f


def static_equilibrium(alpha, theta_ref=0.0):
    """Frictionless stable rest angle pi - alpha (rad), shifted by 2 pi k to lie nearest theta_ref."""
    alpha = np.asarray(alpha, dtype=float)
    base = np.pi - alpha
    return base + 2 * np.pi * np.round((np.asarray(theta_ref) - base) / (2 * np.pi))


def rest_band(params: ObjectParams, d, g_p, alpha, theta_ref=0.0):
    """Angles (lo, hi) in rad where the object can rest: |G sin(theta + alpha)| <= max(C_s, C).

    The band is centred on the frictionless equilibrium nearest ``theta_ref``; where friction
    alone can hold the object at every angle, returns (-inf, inf).
    """
    J, G, C, Cthr, _ = _coefficients(params, np.asarray(d, float), np.asarray(g_p, float))
    G = np.abs(np.asarray(G, float))
    Cthr = np.asarray(Cthr, float)
    centre = static_equilibrium(alpha, theta_ref)
    with np.errstate(divide="ignore", invalid="ignore"):
        half = np.where(Cthr >= G, np.inf, np.arcsin(np.clip(Cthr / np.where(G > 0, G, 1), 0, 1)))
    return centre - half, centre + half
