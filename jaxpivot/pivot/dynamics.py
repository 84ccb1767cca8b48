"""The pivot swing (paper eqs. 1-4): from (theta0, omega0) to the rest angle, batched in JAX.

Model, with J = I + m r^2, G = m g_p r, C = sigma_k (d0 - d) and C_s = sigma_k_static (d0 - d):

* sliding:  J theta'' = G sin(theta + alpha) - mu theta' - C sgn(theta')
* at rest:  the object stays put while |G sin(theta + alpha)| <= max(C_s, C). (Where C_s < C a
  stopped object cannot start moving either: sliding either way would decelerate at once.)

Angles are in rad and never wrapped; times in s; torques in N m.

Integration (``jaxpivot.pivot._integrator``: one step; ``jaxpivot.pivot._runner``: the loops;
all arrays, elementwise, so one code path serves one case and a million):

* Dormand-Prince 5(4) with per-lane adaptive steps in a batched ``lax.while_loop``; the error
  of an angle is measured against 1 rad (angles are not wrapped), that of an angular velocity
  against max(|theta'|, 1 rad / tau), tau = min(J / mu, sqrt(J / max(G, C))) the swing's time
  scale. Measured against an LSODA reference at rtol 1e-12: max |error| ~1e-6 rad at the
  default rtol 1e-6 (~5e-7 on the paper's object), ~8 iterations per swing on average.
* A stop (theta' = 0) inside an accepted step is located on the quintic Hermite interpolant of
  the step, then reached by one more step of that length, corrected to theta' = 0 to second
  order. There the static test decides between sticking and a reversal (Karnopp's switch
  without a velocity band, so there is no chatter).
* Creep: when gravity's torque exceeds the Coulomb level, the sliding object approaches the angle
  theta* where G sin(theta* + alpha) = C sgn(theta') and, if that equilibrium is overdamped, never
  reaches theta' = 0 in finite time. A closed-form phase-plane test (below the fast eigen-line of
  the linearisation at theta*, which bounds the nonlinear motion) proves that the object will
  never cross theta*; the rest angle is then theta* exactly (regime CREEP) and ``t_stop`` is the
  linearised time to come within 1e-6 rad of it.
* Speed: no float64 ``sin`` inside the loop (sin and cos of theta + alpha are carried and rotated
  by short Taylor series), values that several outputs need are materialised once, stragglers
  are packed into smaller batches, and large batches run in cache-sized chunks.

``rest_angle`` and ``swing`` validate concrete inputs and run in float64 (see ``jaxpivot._x64``);
``swing_core`` is the pure, jittable, forward-differentiable core with no checks. Forward mode
(``jax.jvp``, ``jax.jacfwd``) works through it; reverse mode does not go through ``while_loop``.
"""

from __future__ import annotations

import enum
import threading
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import jaxpivot._checks as _checks
from jaxpivot._x64 import x64
from jaxpivot.errors import InvalidInputError
from jaxpivot.kernels import store as _kernel_store
from jaxpivot.kernels.options import CHEAP_COMPILE
from jaxpivot.pivot import _integrator as _ig
from jaxpivot.pivot import _runner
from jaxpivot.pivot.batching import to_lanes
from jaxpivot.pivot.integrator_options import integrator_options
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.pivot.statics import check_held, coefficients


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


_SETTLE = 1e-6  # rad: creep "stop time" is when |theta - theta*| falls below this
_H0 = 0.2  # first step as a fraction of the swing's time scale (tuned: fewest iterations)


def _start_direction(theta0, omega0, G, Cthr, alpha):
    """Initial sliding direction s (+-1) and whether the object never moves (static), each S."""
    tau_g = G * jnp.sin(theta0 + alpha)
    at_rest = omega0 == 0.0
    static = at_rest & (jnp.abs(tau_g) <= Cthr)
    s = jnp.where(at_rest, jnp.sign(tau_g), jnp.sign(omega0))
    return jnp.where(s == 0, 1.0, s), static


def _broadcast(params: ObjectParams, theta0, omega0, d, g_p, alpha):
    """The five inputs and every array field of ``params`` broadcast to their common shape S.

    Returns (S, (theta0, omega0, d, g_p, alpha), params with broadcast fields).
    """
    args = jnp.broadcast_arrays(
        *(jnp.asarray(a) for a in (theta0, omega0, d, g_p, alpha)),
        *(jnp.asarray(x) for x in jax.tree_util.tree_leaves(params)),
    )
    params = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(params), args[5:])
    return args[0].shape, args[:5], params


def _lane_constants(J, G, C, Cthr, mu, alpha) -> tuple[_ig.Lanes, jax.Array]:
    """Per-lane constants (shape S, not yet flattened) and the swing's time scale tau (s),
    tau = min(J / mu, sqrt(J / max(G, C))), from safe values (G >= 0)."""
    tau = jnp.minimum(
        J / jnp.maximum(mu, 1e-300), jnp.sqrt(J / jnp.maximum(jnp.maximum(G, C), 1e-300))
    )
    ratio = jnp.clip(C / jnp.where(G > 0, G, 1.0), 0.0, 1.0)
    K = G * jnp.sqrt(jnp.maximum(1.0 - ratio**2, 0.0))  # stiffness at theta*, N m / rad
    disc = mu**2 - 4.0 * J * K
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    asr = jnp.arcsin(ratio)
    lanes = _ig.Lanes(
        G=G, mu=mu, C=C, J=J, alpha=alpha, Cthr=Cthr, asr=asr, wscale=1.0 / tau, one=J / J,
        fast=(mu + sq) / (2.0 * J), slow=jnp.maximum((mu - sq) / (2.0 * J), 1e-300),
        span=np.pi - 2.0 * asr, can_creep=(G > 0) & (C < G) & (disc > 0),
    )  # fmt: skip
    return lanes, tau


def _initial_state(theta, omega, s, regime, h, c: _ig.Lanes) -> _ig.State:
    """The integrator's start (1-D lanes): at theta, omega in direction s, first step h (s)."""
    zero = jnp.zeros(theta.shape)
    return _ig.State(
        theta=theta, omega=omega, acc=_ig.acceleration(theta, omega, s, c), t=zero, h=h, s=s,
        hp=zero, regime=regime, n=jnp.zeros(theta.shape, jnp.int32), gap=zero,
        sn=jnp.sin(theta + c.alpha), cs=jnp.cos(theta + c.alpha),
    )  # fmt: skip


def _setup(params: ObjectParams, theta0, omega0, d, g_p, alpha, h_max):
    """Lanes (1-D) and the initial state for broadcast inputs of shape S, and the mask (S) of
    lanes that run (held, finite inputs); the others start finished with their Regime code."""
    shape = theta0.shape
    J, G, C, Cthr, mu = coefficients(params, d, g_p)
    finite = jnp.isfinite(theta0) & jnp.isfinite(omega0) & jnp.isfinite(d)
    valid = finite & jnp.isfinite(g_p) & jnp.isfinite(alpha)
    held = d < params.d0
    run = held & valid
    # gravity pointing the other way: G sin(theta + alpha) = |G| sin(theta + alpha + pi)
    alpha = jnp.where(G < 0, alpha + np.pi, alpha)
    # work on safe values in lanes that are done from the start
    safe = lambda x, v: jnp.where(run, x, v)  # noqa: E731
    theta0s, omega0s, alphas = safe(theta0, 0.0), safe(omega0, 0.0), safe(alpha, 0.0)
    C, Cthr, G = safe(C, 1.0), safe(Cthr, 1.0), safe(jnp.abs(G), 0.0)
    s, static = _start_direction(theta0s, omega0s, G, Cthr, alphas)
    regime = jnp.full(shape, _ig.SLIDING, jnp.int32)
    regime = jnp.where(static, int(Regime.STATIC), regime)
    regime = jnp.where(~held, int(Regime.NOT_HELD), regime)
    regime = jnp.where(~valid, int(Regime.INVALID), regime)
    lanes, tau = _lane_constants(J, G, C, Cthr, mu, alphas)
    flat = lambda tree: jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, shape).ravel(), tree)  # noqa: E731
    lanes = flat(lanes)
    h0 = jnp.minimum(_H0 * tau, h_max)
    start = _initial_state(*flat((theta0s, omega0s, s, regime, h0)), lanes)
    return lanes, start, run


def _finish(st: _ig.State, lanes: _ig.Lanes, run, shape, extra) -> SwingResult:
    """SwingResult of shape S from the final 1-D state (creep: t_stop adds the settling time)."""
    st = jax.tree_util.tree_map(lambda x: x.reshape(shape), st)
    regime = jnp.where(st.regime < 0, int(Regime.MAX_STEPS), st.regime)
    theta_f = jnp.where(run, st.theta, jnp.nan)
    # creep: add the linearised time to close the remaining gap to within _SETTLE
    slow = lanes.slow.reshape(shape)
    settle = jnp.log(jnp.maximum(st.gap, _SETTLE) / _SETTLE) / slow
    t_stop = jnp.where(regime == int(Regime.CREEP), st.t + settle, st.t)
    return SwingResult(theta_f, t_stop, regime, st.n, *extra)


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
    pack: bool = True,
    chunk: int = _runner.CHUNK,
) -> SwingResult:
    """Pure swing for arrays that broadcast together (no validation, traceable).

    Args:
        params: object parameters (fields broadcast with the other arguments).
        theta0: initial angle, rad. omega0: commanded initial angular velocity, rad/s (scaled by
            ``params.transmission``). d: finger distance, m. g_p: in-plane gravity, m/s^2 (a
            negative value is gravity pointing the other way, i.e. alpha + pi).
            alpha: angle between gravity and the gripper, rad (eq. 1).
        rtol, atol: integrator tolerances per step: angles to atol + rtol * (1 rad), angular
            velocities to atol + rtol * max(|theta'|, 1 rad / tau), tau the swing's time scale.
        max_steps: iteration cap; lanes still moving then get ``Regime.MAX_STEPS``.
        h_max: largest time step, s (use a small one for smooth traces).
        trace: record the state after each iteration (for plotting one swing).
        pack: pack the slow lanes into smaller batches (``_runner.run``); False runs every
            chunk in one plain loop, a smaller program to compile (same results).
        chunk: lanes per chunk of a large batch (``_runner.run_chunked``; same results).

    Returns:
        ``SwingResult`` with fields of the broadcast shape ``S`` (see there).
    """
    omega0 = omega0 * params.transmission
    shape, conds, params = _broadcast(params, theta0, omega0, d, g_p, alpha)
    lanes, start, run = _setup(params, *conds, h_max)
    step = partial(_ig.step, rtol=rtol, atol=atol, h_max=h_max, max_steps=max_steps)
    if trace:
        final, bufs = _runner.run_traced(step, start, lanes, max_steps)
        extra = tuple(b.reshape(shape + (max_steps + 1,)) for b in bufs)
    else:
        final = _runner.run_chunked(step, start, lanes, max_steps, int(np.prod(shape)),
                                    pack=pack, chunk=chunk)  # fmt: skip
        extra = (None, None, None)
    return _finish(final, lanes, run, shape, extra)


_STATIC = ("rtol", "atol", "max_steps", "h_max", "trace", "pack")


def _swing_body(params, theta0, omega0, d, g_p, alpha, *, rtol, atol, max_steps, h_max, trace,
                pack=True):  # fmt: skip
    return swing_core(
        params, theta0, omega0, d, g_p, alpha,
        rtol=rtol, atol=atol, max_steps=max_steps, h_max=h_max, trace=trace, pack=pack,
    )  # fmt: skip


_swing_jit = jax.jit(_swing_body, static_argnames=_STATIC)
# a traced swing is one plot's worth of lanes, run once: compiled for a short compile
# (``jaxpivot.kernels.options``: 0.6 instead of 2.0 CPU s, the same results)
_swing_trace_jit = jax.jit(_swing_body, static_argnames=_STATIC, compiler_options=CHEAP_COMPILE)


_SEEN: set = set()  # (shape, options) of the batches run once in this process
PACK_FROM = _runner.MIN_PACK * _runner.COMPACT_SHARE  # lanes where packing starts (512)
_SEEN_LOCK = threading.Lock()


def _pack_this_time(key, lanes: int) -> bool:
    """A batch's first run in a process takes the plain loop (``pack=False``: one copy of the
    step, compiled in ~40 % of the packed kernel's time, measured 1.6 against 3.8 CPU s at
    16k lanes); from its second run on, the packed kernel (up to 3x faster on swings of mixed
    lengths). Same results either way; a one-shot script compiles only the cheap one. Batches
    under ``PACK_FROM`` lanes have one program (the packed kernel is the plain loop there):
    packed at once, nothing recorded."""
    if lanes < PACK_FROM:
        return True
    with _SEEN_LOCK:
        seen = key in _SEEN
        _SEEN.add(key)
    return seen


def _as_f64(name, value):
    """float64 numpy array (jnp array for tracers); InvalidInputError if not numeric."""
    if isinstance(value, jax.core.Tracer):
        return jnp.asarray(value, dtype=jnp.float64)
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a real number or array, got {value!r}") from exc


def _prepare(params, theta0, omega0, d, g_p, alpha, *, strict: bool):
    """Convert the inputs; raise on g_p < 0; with ``strict`` also on NaN/inf, d >= d0, d < 0."""
    if not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be an ObjectParams, got {type(params).__name__}")
    arrays = dict(theta0=theta0, omega0=omega0, d=d, g_p=g_p, alpha=alpha)
    arrays = {k: _as_f64(k, v) for k, v in arrays.items()}
    concrete = not any(isinstance(a, jax.core.Tracer) for a in arrays.values())
    if concrete and np.any(arrays["g_p"] < 0):  # NaN lanes pass here (Regime.INVALID)
        raise InvalidInputError(
            f"in-plane gravity g_p must be >= 0 m/s^2 (a magnitude; the direction is alpha), "
            f"got {arrays['g_p']!r}"
        )
    if strict and concrete:
        for name, arr in arrays.items():
            if not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"{name} must be finite (got NaN or inf in {arr!r})")
        check_held(params, arrays["d"])
    return arrays


def _run_swing(params, arrays, *, trace=False, rtol=1e-6, atol=1e-8, max_steps=4000, h_max=None):
    if h_max is None:
        h_max = 2e-3 if trace else float("inf")
    opts = {**integrator_options(rtol, atol, max_steps, h_max),
            "trace": _checks.flag("trace", trace)}  # fmt: skip
    leaves, tree = jax.tree_util.tree_flatten(params)
    if trace or any(isinstance(x, jax.core.Tracer) for x in (*leaves, *arrays.values())):
        return _swing_kernel(params, arrays, opts)
    # a concrete batch runs in its lane bucket (``batching.to_lanes``, theta0's padding NaN: no
    # steps): one program per bucket, not per shape; a single case in the 0-d one
    shapes = [np.shape(x) for x in (*arrays.values(), *leaves)]
    try:
        shape = np.broadcast_shapes(*shapes)
    except ValueError:
        raise InvalidInputError(f"theta0, omega0, d, g_p, alpha and the params' array fields "
                                f"must broadcast together, got shapes {shapes}") from None
    batched = any(np.ndim(x) > 0 for x in leaves)  # params of one value each: as given
    # the five conditions always fill the lanes: one signature per bucket, whatever their types
    vals, _ = to_lanes([*arrays.values(), *(leaves if batched else ())], shape,
                       chunk=_runner.CHUNK, dead=0, full=5)  # fmt: skip
    if batched:
        params = jax.tree_util.tree_unflatten(tree, vals[5:])
    res = _swing_kernel(params, dict(zip(arrays, vals[:5], strict=True)), opts)
    n = int(np.prod(shape, dtype=np.int64))
    # device_put, not jnp.asarray: the latter compiles a small copy program per shape
    return SwingResult(*jax.device_put([np.asarray(x).reshape(-1)[:n].reshape(shape)
                                        for x in res[:4]]))  # fmt: skip


def _swing_kernel(params, arrays, opts):
    """The swing kernel (its packed or plain loop, the traced one) on the prepared inputs."""
    trace = opts["trace"]
    # the key only picks the loop (either gives the same results): the inputs' shapes suffice
    shapes = tuple(np.shape(a) for a in arrays.values())
    lanes = max(int(np.prod(s, dtype=np.int64)) for s in shapes)
    pack = trace or _pack_this_time((shapes, tuple(sorted(opts.items()))), lanes)
    if trace:  # one swing's plot (the stop's trace): a stored executable when the store is on
        return _kernel_store.call(_swing_trace_jit, "swing-trace", (params, *arrays.values()),
                                  {**opts, "pack": pack},
                                  probe=_kernel_store.nan_theta0)  # fmt: skip
    return _kernel_store.call(_swing_jit, "swing", (params, *arrays.values()),
                              {**opts, "pack": pack}, probe=_kernel_store.nan_theta0)  # fmt: skip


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
    A negative ``g_p`` is a sign or unit slip, not a lane state: ``InvalidInputError``.

    Args:
        params: object parameters. theta0: rad. omega0: rad/s (signed). d: finger distance, m.
        g_p: in-plane gravity, m/s^2. alpha: rad (eq. 1).
        trace: also return theta(t), omega(t) at every integrator step (for one swing's plot;
            ``h_max`` defaults to 2 ms then).
        rtol, atol, max_steps, h_max: as for :func:`swing_core` (defaults give ~1e-6 rad).

    Example:
        >>> r = swing(ObjectParams.paper(), 0.42, 3.0, 0.0179, 9.7, np.deg2rad(-169), trace=True)
        >>> r.regime, r.theta_f  # doctest: +SKIP
    """
    arrays = _prepare(params, theta0, omega0, d, g_p, alpha, strict=False)
    return _run_swing(
        params, arrays, trace=trace, rtol=rtol, atol=atol, max_steps=max_steps, h_max=h_max
    )


@x64
def rest_angle(params: ObjectParams, theta0, omega0, d, g_p, alpha, **options):
    """Rest angle theta_f in rad after the swing (paper eqs. 1-4).

    Broadcasts like numpy: scalars in, a 0-d array out; arrays in, an array of the broadcast
    shape out. Raises ``NotHeldError`` if any ``d >= d0`` and ``InvalidInputError`` on NaN
    inputs or ``g_p < 0`` (use :func:`swing` for per-lane status codes instead).

    Options (keyword): ``rtol``, ``atol``, ``max_steps``, ``h_max`` as for :func:`swing`.

    Example:
        >>> float(rest_angle(ObjectParams.paper(), 0.0, 5.0, 0.0179, 0.0, 0.0))  # doctest: +SKIP
    """
    unknown = sorted(set(options) - {"rtol", "atol", "max_steps", "h_max"})
    if unknown:
        raise InvalidInputError(f"unknown option(s) {unknown} of rest_angle; allowed rtol, "
                                "atol, max_steps, h_max")  # fmt: skip
    arrays = _prepare(params, theta0, omega0, d, g_p, alpha, strict=True)
    return _run_swing(params, arrays, **options).theta_f
