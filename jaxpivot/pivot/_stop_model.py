"""The stop's pure pieces and its two compiled kernels (for ``jaxpivot.pivot.stop``).

A stop is computed in two parts:

* :func:`start`: the per-lane constants, the state at the release (``_stop_integrator``) and
  the lanes that static friction holds until the arm is at rest (``_stop_runner.settle_held``);
* :func:`forced`: the forced phase's loop (``_stop_runner.run``);
* :func:`final`: the final swing (``dynamics.swing_core``) and the :class:`StopResult`.

:func:`stop_on` is the two together, traceable (``stop_core``, a caller's transformation).
The concrete path of ``stop`` runs them as three kernels of ``_stop_kernels.KERNEL_LANES``
lanes each (``_start_jit``, ``_stop_jit``, ``_final_jit``), compiled once per table size and
options: after the start the host sorts the lanes by where their forced phase starts (held
lanes at the end), as ``_stop_runner.run`` does inside a traced program, and cuts them into
the other two kernels' calls. The forcing comes as :class:`Tab`, made on the host in numpy for
a concrete Forcing (:func:`prepare`), so no program builds the table.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxpivot.kernels.options import CHEAP_COMPILE
from jaxpivot.pivot import _stop_integrator as _si
from jaxpivot.pivot import _stop_runner
from jaxpivot.pivot.dynamics import Regime, swing_core
from jaxpivot.pivot.forcing import Forcing


class StopResult(NamedTuple):
    """Outcome of stops, each field of the lanes' broadcast shape S."""

    theta_f: jax.Array  # rad, final rest angle (NaN where not held / invalid)
    regime: jax.Array  # int32, Regime code of the final rest (STATIC: never moved at all)
    theta_rest: jax.Array  # rad, theta when the arm comes to rest (t_end, or the release if later)
    omega_rest: jax.Array  # rad/s, theta' then
    t_rest: jax.Array  # s, from the release to the object's rest (NaN if it never rests)
    max_slip: jax.Array  # rad, largest |theta - theta0| before the arm is at rest
    n_events: jax.Array  # int32, stops and breakaways before the arm is at rest


OPTIONS = ("substeps", "slack", "rtol", "atol", "max_steps")
SWING_CHUNK = 256  # lanes per chunk of the final swings


class Tab(NamedTuple):
    """What the stop takes of a Forcing: its table by intervals and grid nodes
    (``_stop_integrator.Table``), the clock (t0, dt: s) and the final field (g_p m/s^2, alpha
    rad; ``Forcing.final_field``)."""

    tab: _si.Table
    t0: jax.Array
    dt: jax.Array
    g_p: jax.Array
    alpha: jax.Array


def prepare(forcing: Forcing, S: int) -> Tab:
    """The stop's view of ``forcing`` for S substeps: made on the host in numpy when the
    forcing is concrete (once per call, outside the compiled programs), traced otherwise."""
    rows = forcing.table()
    concrete = isinstance(rows, np.ndarray) and not any(
        isinstance(x, jax.core.Tracer) for x in (forcing.t0, forcing.dt))
    xp = np if concrete else jnp
    tab = _si.make_table(xp.asarray(rows, xp.float64), int(S), xp)
    g_p, alpha = forcing.final_field()
    return Tab(tab, *(xp.asarray(x, xp.float64) for x in (forcing.t0, forcing.dt, g_p, alpha)))


class Start(NamedTuple):
    """What :func:`start` hands to :func:`forced` and :func:`final`, per lane (L,)."""

    st: _si.State  # the state at the release, held lanes DONE
    c: _si.Lanes  # the per-lane constants
    ok: jax.Array  # bool, usable inputs
    run: jax.Array  # bool, usable and held (d < d0)
    tau_s: jax.Array  # samples, the release on the table's clock (tau_e where not run)


def _lanes(params, theta0, d, k, turn, dt):
    """Per-lane constants (shape S) and the mask of lanes whose inputs are usable."""
    C = params.coulomb_torque(d)
    Cthr = jnp.maximum(params.static_coefficient * (params.d0 - d), C)
    ok = jnp.isfinite(theta0) & jnp.isfinite(d) & jnp.isfinite(k) & (k > 0) & jnp.isfinite(turn)
    run = ok & (d < params.d0)
    safe = lambda x, v: jnp.where(run, x, v)  # noqa: E731
    ks = safe(k, 1.0)
    lanes = _si.Lanes(
        J=params.total_inertia, mu=params.mu, C=safe(C, 1.0), Cthr=safe(Cthr, 1.0),
        mr=params.mass * params.r, mr2=params.mass * params.r**2, k=ks, ct=jnp.cos(safe(turn, 0.0)),
        st=jnp.sin(safe(turn, 0.0)), hs=dt / ks, theta0=safe(theta0, 0.0),
        tau_end=jnp.zeros_like(ks),  # set by the caller once the table is known
    )  # fmt: skip
    return lanes, ok, run


def flat_lanes(params, theta0, d, t_release, speed_scale, turn, t_stop):
    """The arguments broadcast together and raveled: (shape, theta0, d, t_rel, k, turn,
    t_stop, params with 1-D fields)."""
    leaves = jax.tree_util.tree_leaves(params)
    args = jnp.broadcast_arrays(
        *(jnp.asarray(a, jnp.float64) for a in (theta0, d, t_release, speed_scale, turn, t_stop)),
        *(jnp.asarray(x, jnp.float64) for x in leaves),
    )
    flat = [a.ravel() for a in args]
    p = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(params), flat[6:])
    return (args[0].shape, *flat[:6], p)


def _f64_tab(ft: Tab) -> _si.Table:
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float64), ft.tab)


def start(p, theta0, d, ft: Tab, t_rel, k, turn, t_stop, *, substeps) -> Start:
    """The lanes (1-D, ``flat_lanes``) at their release, held lanes settled."""
    tab = _f64_tab(ft)
    c, ok, run = _lanes(p, theta0, d, k, turn, ft.dt)
    tau_end = jnp.minimum(tab.tau_e, jnp.maximum((t_stop - ft.t0) / c.hs, 0.0))
    c = c._replace(tau_end=jnp.where(run & ~jnp.isnan(tau_end), tau_end, tab.tau_e))
    tau_s = jnp.where(run, jnp.maximum((t_rel - ft.t0) / c.hs, 0.0), tab.tau_e)
    ok = ok & jnp.isfinite(t_rel)
    st0 = _si.initial_state(c.theta0, tau_s, tab, c, int(substeps))
    return Start(_stop_runner.settle_held(st0, tab, c), c, ok, run, tau_s)


def forced(ft: Tab, s0: Start, *, substeps, slack) -> _si.State:
    """The forced phase of the lanes from :func:`start` to the arm's rest (or their end)."""
    tab, S = _f64_tab(ft), int(substeps)
    n_iter = tab.base.shape[0] * S + int(slack)
    return _stop_runner.run(s0.st, tab, s0.c, S, n_iter)


def final(p, theta0, d, ft: Tab, s0: Start, *, rtol, atol, max_steps) -> StopResult:
    """The final swing from the forced phase's end (``s0.st``: the state :func:`forced`
    returns) and the lanes' results (1-D)."""
    tab, c, st = _f64_tab(ft), s0.c, s0.st
    run, ok = s0.run, s0.ok
    theta_e = jnp.where(run, st.theta, theta0)
    # plain loops (the final swings are short, and one copy of the step compiles fast) over
    # chunks of SWING_CHUNK lanes (a kernel call's KERNEL_LANES lanes are one chunk)
    sw = swing_core(p.replace(transmission=1.0), theta_e, st.omega, d, ft.g_p, ft.alpha,
                    rtol=rtol, atol=atol, max_steps=max_steps, pack=False,
                    chunk=SWING_CHUNK)  # fmt: skip
    static = sw.regime == int(Regime.STATIC)
    regime = jnp.where(static & st.moved, int(Regime.STICK), sw.regime)
    regime = jnp.where(run & (st.mode != _si.DONE), int(Regime.MAX_STEPS), regime)
    regime = jnp.where(ok, regime, int(Regime.INVALID)).astype(jnp.int32)
    begin = jnp.minimum(s0.tau_s, tab.tau_e)
    forced_time = (tab.tau_e - begin) * c.hs
    t_stick = jnp.where(st.moved, (st.tau_stick - begin) * c.hs, 0.0)
    t_rest = jnp.where(static, t_stick, forced_time + sw.t_stop)
    bad = (regime == int(Regime.MAX_STEPS)) | (regime >= int(Regime.NOT_HELD))
    return StopResult(
        theta_f=jnp.where(ok, sw.theta_f, jnp.nan), regime=regime, theta_rest=theta_e,
        omega_rest=st.omega, t_rest=jnp.where(bad, jnp.nan, t_rest), max_slip=st.max_slip,
        n_events=st.n_events,
    )  # fmt: skip


def stop_on(params, theta0, d, ft: Tab, t_release, speed_scale, turn, t_stop, *, substeps,
            slack, rtol, atol, max_steps) -> StopResult:  # fmt: skip
    """The whole stop on a prepared table (:func:`prepare`), results of the lanes' shape."""
    shape, theta0, d, t_rel, k, turn, t_stop, p = flat_lanes(
        params, theta0, d, t_release, speed_scale, turn, t_stop)
    s0 = start(p, theta0, d, ft, t_rel, k, turn, t_stop, substeps=substeps)
    s0 = s0._replace(st=forced(ft, s0, substeps=substeps, slack=slack))
    out = final(p, theta0, d, ft, s0, rtol=rtol, atol=atol, max_steps=max_steps)
    return StopResult(*(x.reshape(shape) for x in out))


@partial(jax.jit, static_argnames=OPTIONS)
def _traced_jit(params, theta0, d, ft: Tab, t_release, speed_scale, turn, t_stop, **options):
    """:func:`stop_on` for a caller's transformation (its shapes)."""
    return stop_on(params, theta0, d, ft, t_release, speed_scale, turn, t_stop, **options)


# Compiled once per table size and options, KERNEL_LANES lanes each. The start and the final
# swing run briefly beside the forced phase (a 256-lane call of exp2: 1.1 ms, 0.2-0.4 ms,
# 18-35 ms), so they compile with the elemental emitters (``kernels.options``): 1.0 -> 0.6 and
# 1.6 -> 1.0 CPU s of compilation, their runs as fast within the noise.
@partial(jax.jit, static_argnames=("substeps",), compiler_options=CHEAP_COMPILE)
def _start_jit(p, theta0, d, ft: Tab, t_rel, k, turn, t_stop, *, substeps) -> Start:
    """:func:`start` on one call's lanes (1-D)."""
    return start(p, theta0, d, ft, t_rel, k, turn, t_stop, substeps=substeps)


@partial(jax.jit, static_argnames=("substeps", "slack"))
def _stop_jit(ft: Tab, s0: Start, *, substeps, slack) -> _si.State:
    """:func:`forced` on one call's lanes (1-D, sorted by ``Start.st.tau`` on the host)."""
    return forced(ft, s0, substeps=substeps, slack=slack)


@partial(jax.jit, static_argnames=("rtol", "atol", "max_steps"), compiler_options=CHEAP_COMPILE)
def _final_jit(p, theta0, d, ft: Tab, s0: Start, *, rtol, atol, max_steps) -> StopResult:
    """:func:`final` on one call's lanes (1-D)."""
    return final(p, theta0, d, ft, s0, rtol=rtol, atol=atol, max_steps=max_steps)


def done_probe(args: tuple) -> tuple:
    """``_stop_jit``'s (ft, s0) or ``_final_jit``'s (p, theta0, d, ft, s0) arguments with
    every lane finished before the loop and not run (the cheap check of a loaded kernel,
    ``kernels.store.call``'s ``probe``)."""
    s0 = args[-1]
    st = s0.st._replace(mode=np.full_like(s0.st.mode, _si.DONE))
    no = np.zeros_like(s0.run)
    s0 = s0._replace(st=st, ok=no, run=no)
    if len(args) == 2:
        return (args[0], s0)
    p, theta0, d, ft, _ = args
    return (p, np.full_like(theta0, np.nan), d, ft, s0)
