"""Pure JAX core of the grid and refine action searches, batched over a leading task axis.

Shapes: ``T`` tasks, ``D`` finger distances, ``W`` grid velocities. Every task array is ``(T,)``;
``ObjectParams`` leaves are scalars or ``(T,)``. Velocities here are magnitudes ``omega >= 0``
(rad/s); the signed initial velocity is ``s * omega`` with ``s = sign(theta_d - theta0)``
(``+1`` where equal), and the oriented error ``e = s (theta_f - theta_d)`` (rad) is negative
short of the target and positive past it. Nothing here validates or raises: a NaN lane simply
never succeeds (``e = NaN``).

Refinement: on a coarse grid each ``d`` gets the flattest bracket of a sign change of ``e``
(smallest jump of ``e`` between neighbours, a proxy for the widest success interval) and the
brackets of the two band edges ``e = +-delta`` around it; the three roots are found together by
Newton's method with the derivative ``de/domega`` from ``jax.jvp`` through ``swing_core``,
falling back to bisection whenever the Newton step leaves the bracket (``theta_f(omega)`` jumps
where the swing's regime changes, and is flat while creeping).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxpivot.action.types import Choice, PerDistance
from jaxpivot.pivot.dynamics import swing_core

# root finder tolerances: the hit lanes (rad, rad/s), the band-edge lanes (rad, rad/s)
HIT_TOL = (1e-9, 1e-9)
EDGE_TOL = (1e-6, 1e-5)
JUMP_WIDTH, JUMP_RATIO = 1e-2, 50.0  # rad/s, -: see _root_step
_PACK_MIN, _PACK_SHARE = 256, 8  # lanes from which the root finder steps 1/8 at a time


def lane_params(params, shape):
    """Broadcast ``params`` leaves (scalar or ``(T,)``) to ``shape = (T, ...)``."""

    def one(x):
        x = jnp.asarray(x)
        if x.ndim == 1:
            x = x.reshape(x.shape + (1,) * (len(shape) - 1))
        return jnp.broadcast_to(x, shape)

    return jax.tree_util.tree_map(one, params)


def oriented_error(params, theta0, theta_d, s, g_p, alpha, d, omega, swing_opts):
    """``e = s (theta_f - theta_d)`` in rad and ``theta_f`` for arguments that broadcast."""
    r = swing_core(params, theta0, s * omega, d, g_p, alpha, **swing_opts)
    return s * (r.theta_f - theta_d), r.theta_f


def direction(theta0, theta_d):
    """``+1`` where ``theta_d >= theta0`` else ``-1`` (float)."""
    return jnp.where(theta_d >= theta0, 1.0, -1.0)


def grid_errors(params, theta0, theta_d, g_p, alpha, d_set, omegas, swing_opts):
    """Oriented errors ``e`` (T, D, W), rad, on the grid ``d_set (D,) x omegas (W,)``."""
    T, D, W = theta0.shape[0], d_set.shape[0], omegas.shape[0]
    col = lambda x: x[:, None, None]  # noqa: E731
    p = lane_params(params, (T, 1, 1))
    s = direction(theta0, theta_d)
    e, _ = oriented_error(
        p,
        col(theta0),
        col(theta_d),
        col(s),
        col(g_p),
        col(alpha),
        d_set[None, :, None],
        omegas[None, None, :],
        swing_opts,
    )
    return jnp.broadcast_to(e, (T, D, W))


def widest_runs(ok, omegas):
    """Widest contiguous run of ``ok`` along the last axis (uniform ``omegas``).

    Returns ``(centre_index, lo, hi, has)``: the grid point in the middle of the run and the
    run's first and last velocities (rad/s); ``has`` is False where nothing succeeds.
    """
    W = ok.shape[-1]
    idx = jnp.arange(W)
    last_bad = jax.lax.cummax(jnp.where(ok, -1, idx), axis=ok.ndim - 1)
    length = jnp.where(ok, idx - last_bad, 0)
    end = jnp.argmax(length, axis=-1)
    n = jnp.max(length, axis=-1)
    start = jnp.maximum(end - n + 1, 0)
    centre = (start + end) // 2
    return centre, omegas[start], omegas[end], n > 0


def _pick(x, j):
    return jnp.take_along_axis(x, j[..., None], axis=-1)[..., 0]


def brackets(e, omegas, delta):
    """Brackets ``(a, b, target, active)``, each (T, D, 3): the hit, the low and the high edge."""
    W = e.shape[-1]
    e0, e1 = e[..., :-1], e[..., 1:]
    cross = ((e0 <= 0) & (e1 >= 0)) | ((e0 >= 0) & (e1 <= 0))
    # prefer crossings touching the widest success run, then the flattest
    _, lo, hi, _ = widest_runs(jnp.abs(e) <= delta, jnp.arange(W))
    jj = jnp.arange(W - 1)
    near_run = (jj >= lo[..., None] - 1) & (jj <= hi[..., None])
    score = jnp.where(cross, jnp.abs(e1 - e0) + jnp.where(near_run, 0.0, 1e3), jnp.inf)
    j = jnp.argmin(score, axis=-1)  # (T, D): hit in [omegas[j], omegas[j + 1]]
    has = jnp.any(cross, axis=-1)
    out = jnp.abs(e) > delta  # NaN counts as inside: then no edge bracket, grid fallback
    idx = jnp.arange(W)
    jlo = jnp.max(jnp.where(out & (idx <= j[..., None]), idx, -1), axis=-1)
    jhi = jnp.min(jnp.where(out & (idx >= j[..., None] + 1), idx, W), axis=-1)
    lo_a = jnp.where(jlo == j, j, jnp.maximum(jlo, 0))
    hi_b = jnp.where(jhi == j + 1, j + 1, jnp.minimum(jhi, W - 1))
    a = jnp.stack([omegas[j], omegas[lo_a], omegas[hi_b - 1]], axis=-1)
    b = jnp.stack([omegas[j + 1], omegas[lo_a + 1], omegas[hi_b]], axis=-1)
    y_lo = delta * jnp.sign(_pick(e, jnp.maximum(jlo, 0)))
    y_hi = delta * jnp.sign(_pick(e, jnp.minimum(jhi, W - 1)))
    target = jnp.stack([jnp.zeros_like(y_lo), y_lo, y_hi], axis=-1)
    active = jnp.stack([has, has & (jlo >= 0), has & (jhi < W)], axis=-1)
    # a band reaching the end of the range: the edge is the range's end
    fixed = jnp.stack(
        [omegas[j], jnp.full_like(y_lo, omegas[0]), jnp.full_like(y_lo, omegas[-1])], -1
    )
    return a, b, target, active, fixed, has


class _RootState(NamedTuple):
    """The safeguarded Newton iteration on flat lanes (every field (n,)).

    ``[a, b]`` the bracket with ``g`` values ``ga``, ``gb`` and slopes ``da``, ``db`` at its
    ends; ``x`` the next point; ``xbest``/``gbest`` the smallest ``|g|`` seen; ``tol_g``,
    ``tol_x`` the lane's tolerances; ``done``, ``it``, ``max_it`` the stop state; ``lane``
    the lane's index into the problem (gathering keeps it with the lane).
    """

    a: jax.Array
    b: jax.Array
    ga: jax.Array
    gb: jax.Array
    da: jax.Array
    db: jax.Array
    x: jax.Array
    xbest: jax.Array
    gbest: jax.Array
    tol_g: jax.Array
    tol_x: jax.Array
    done: jax.Array
    it: jax.Array
    max_it: jax.Array
    lane: jax.Array


def _root_step(g_fn, st: _RootState) -> _RootState:
    """One safeguarded Newton step on every lane of ``st`` (flat arrays).

    A lane stops when ``|g| <= tol_g``, when its bracket is narrower than ``tol_x``, or when
    the bracket (narrower than ``JUMP_WIDTH``) holds a jump: the change of ``g`` across it is
    ``JUMP_RATIO`` times what the slopes at its ends explain. There no exact root exists and
    bisecting on would only locate the jump more finely.
    """
    g, dg = g_fn(st.x, st.lane)
    same = jnp.sign(g) == jnp.sign(st.ga)
    a, b = jnp.where(same, st.x, st.a), jnp.where(same, st.b, st.x)
    ga, gb = jnp.where(same, g, st.ga), jnp.where(same, st.gb, g)
    da, db = jnp.where(same, dg, st.da), jnp.where(same, st.db, dg)
    newton = st.x - g / dg
    inside = jnp.isfinite(newton) & (newton > jnp.minimum(a, b)) & (newton < jnp.maximum(a, b))
    x_new = jnp.where(inside, newton, 0.5 * (a + b))
    w = jnp.abs(b - a)
    slope = jnp.maximum(jnp.maximum(jnp.abs(da), jnp.abs(db)), 1e-3)
    jump = (w <= JUMP_WIDTH) & (jnp.abs(gb - ga) > JUMP_RATIO * w * slope)
    better = jnp.abs(g) < jnp.abs(st.gbest)  # a NaN g is never better
    conv = (jnp.abs(g) <= st.tol_g) | (w <= st.tol_x) | jump | ~jnp.isfinite(g)
    keep = st.done
    upd = lambda new, old: jnp.where(keep, old, new)  # noqa: E731
    return st._replace(
        a=upd(a, st.a),
        b=upd(b, st.b),
        ga=upd(ga, st.ga),
        gb=upd(gb, st.gb),
        da=upd(da, st.da),
        db=upd(db, st.db),
        x=upd(x_new, st.x),
        xbest=jnp.where(keep | ~better, st.xbest, st.x),
        gbest=jnp.where(keep | ~better, st.gbest, g),
        done=keep | conv | (st.it + 1 >= st.max_it),
        it=st.it + jnp.where(keep, 0, 1),
    )


def find_roots(g_fn, a, b, ga, gb, tol_g, tol_x, active, max_iter):
    """Safeguarded Newton on flat lanes: roots of ``g(x, lane)`` in brackets ``[a, b]``.

    ``g_fn(x, lane) -> (g, dg/dx)`` evaluates lanes ``lane`` (int indices) at ``x``. Each
    iteration gathers up to ``m`` unfinished lanes (all of them for small problems, 1/8 of them
    for large ones), steps them and scatters them back, so that converged lanes cost nothing
    (a batched swing costs as much as its number of lanes) and the swing is traced once.
    Returns ``(x_best, g_best, iters)``.
    """
    n = a.shape[0]
    secant = a - ga * (b - a) / (gb - ga)
    w = b - a
    x0 = jnp.clip(
        jnp.where(jnp.isfinite(secant), secant, 0.5 * (a + b)), a + 0.01 * w, b - 0.01 * w
    )
    st = _RootState(
        a=a,
        b=b,
        ga=ga,
        gb=gb,
        da=jnp.zeros(n),
        db=jnp.zeros(n),
        x=x0,
        xbest=x0,
        gbest=jnp.where(active, jnp.inf, 0.0),
        tol_g=tol_g,
        tol_x=tol_x,
        done=~active,
        it=jnp.zeros(n, jnp.int32),
        max_it=jnp.full(n, max_iter, jnp.int32),
        lane=jnp.arange(n),
    )
    for xe, ge in ((a, ga), (b, gb)):  # the bracket ends are candidates too
        better = active & (jnp.abs(ge) < jnp.abs(st.gbest))
        st = st._replace(
            xbest=jnp.where(better, xe, st.xbest), gbest=jnp.where(better, ge, st.gbest)
        )
    m = n if n < _PACK_MIN else n // _PACK_SHARE

    def cond(st):
        return jnp.any(~st.done)

    def body(st):
        if m == n:
            return _root_step(g_fn, st)
        (idx,) = jnp.nonzero(~st.done, size=m, fill_value=n)
        sub = jax.tree_util.tree_map(lambda x: jnp.take(x, idx, mode="clip"), st)
        sub = _root_step(g_fn, sub._replace(done=sub.done | (idx >= n)))
        return jax.tree_util.tree_map(lambda x, y: x.at[idx].set(y, mode="drop"), st, sub)

    st = jax.lax.while_loop(cond, body, st)
    return st.xbest, st.gbest, st.it


def _lane_error_fn(params, theta0, theta_d, g_p, alpha, d_set, target, swing_opts):
    """``g_fn(x, lane) -> (g, dg/dx)`` for the flat (T D 3) lanes of the three roots per d.

    ``g = e(x) - target`` on lane ``lane`` (the hit targets 0, the band edges +-delta).
    """
    shape = target.shape
    flat = lambda x: jnp.broadcast_to(x, shape).reshape(-1)  # noqa: E731
    col = lambda x: x[:, None, None]  # noqa: E731
    lanes = dict(
        params=jax.tree_util.tree_map(flat, lane_params(params, shape)),
        theta0=flat(col(theta0)),
        theta_d=flat(col(theta_d)),
        s=flat(col(direction(theta0, theta_d))),
        g_p=flat(col(g_p)),
        alpha=flat(col(alpha)),
        d=flat(d_set[None, :, None]),
        y=flat(target),
    )

    def g_fn(x, lane):
        L = jax.tree_util.tree_map(lambda v: jnp.take(v, lane, mode="clip"), lanes)
        args = (L["params"], L["theta0"], L["theta_d"], L["s"], L["g_p"], L["alpha"], L["d"])

        def g(x):
            return oriented_error(*args, x, swing_opts)[0] - L["y"]

        return jax.jvp(g, (x,), (jnp.ones_like(x),))

    return g_fn


def _refine_roots(g_fn, e, omegas, a, b, target, active, fixed, max_iter):
    """The three roots per (T, D) from their brackets: (x, g, iters, active), each (T, D, 3)."""
    shape = a.shape
    flat = lambda x: jnp.broadcast_to(x, shape).reshape(-1)  # noqa: E731
    # bracket-end values come from the grid
    j_a = jnp.argmin(jnp.abs(omegas[None, None, None, :] - a[..., None]), axis=-1)
    j_b = jnp.argmin(jnp.abs(omegas[None, None, None, :] - b[..., None]), axis=-1)
    e3 = jnp.broadcast_to(e[:, :, None, :], shape + e.shape[-1:])
    ga = _pick(e3, j_a) - target
    gb = _pick(e3, j_b) - target
    is_hit = jnp.arange(3)[None, None, :] == 0
    tol_g = jnp.where(is_hit, HIT_TOL[0], EDGE_TOL[0])
    tol_x = jnp.where(is_hit, HIT_TOL[1], EDGE_TOL[1])
    act = active & jnp.isfinite(ga) & jnp.isfinite(gb)
    x, g, it = find_roots(
        g_fn, flat(a), flat(b), flat(ga), flat(gb), flat(tol_g), flat(tol_x), flat(act), max_iter
    )
    x, g, it = (v.reshape(shape) for v in (x, g, it))
    return jnp.where(act, x, fixed), g, it, act


def _hit_or_grid(x, g, it, act, e, omegas, delta) -> PerDistance:
    """Per (T, D): the Newton hit and its band edges, unless the grid's widest run is better."""
    e_hit = g[..., 0]
    w_hit, w_lo, w_hi = (
        x[..., 0],
        jnp.minimum(x[..., 1], x[..., 0]),
        jnp.maximum(x[..., 2], x[..., 0]),
    )
    hit_ok = act[..., 0] & (jnp.abs(e_hit) <= delta)
    # fallback: the coarse grid's widest run
    c, glo, ghi, gok = widest_runs(jnp.abs(e) <= delta, omegas)
    ge = _pick(e, c)
    margin_hit = jnp.minimum(w_hit - w_lo, w_hi - w_hit)
    margin_grid = jnp.minimum(omegas[c] - glo, ghi - omegas[c])
    # the hit wins unless the grid found a clearly wider success run elsewhere
    in_run = (w_hit >= glo) & (w_hit <= ghi)
    use_hit = hit_ok & (~gok | in_run | (margin_hit >= 0.5 * margin_grid))
    pick = lambda u, v: jnp.where(use_hit, u, v)  # noqa: E731
    return PerDistance(
        omega=pick(w_hit, omegas[c]),
        e=pick(e_hit, ge),
        lo=pick(w_lo, glo),
        hi=pick(w_hi, ghi),
        margin=pick(margin_hit, margin_grid),
        ok=hit_ok | gok,
        hit=use_hit,
        iters=it[..., 0],
        grid_e=e,
    )


def refine_core(
    params, theta0, theta_d, g_p, alpha, d_set, omegas, delta, swing_opts, max_iter
) -> PerDistance:
    """Grid on ``omegas`` then Newton per ``d``; see the module docstring. Shapes (T, D) out."""
    e = grid_errors(params, theta0, theta_d, g_p, alpha, d_set, omegas, swing_opts)
    a, b, target, active, fixed, _ = brackets(e, omegas, delta)
    g_fn = _lane_error_fn(params, theta0, theta_d, g_p, alpha, d_set, target, swing_opts)
    x, g, it, act = _refine_roots(g_fn, e, omegas, a, b, target, active, fixed, max_iter)
    return _hit_or_grid(x, g, it, act, e, omegas, delta)


def grid_core(params, theta0, theta_d, g_p, alpha, d_set, omegas, delta, swing_opts) -> PerDistance:
    """Exhaustive grid: per (T, D) the centre of the widest success run and its interval."""
    e = grid_errors(params, theta0, theta_d, g_p, alpha, d_set, omegas, swing_opts)
    c, lo, hi, ok = widest_runs(jnp.abs(e) <= delta, omegas)
    w = omegas[c]
    return PerDistance(
        omega=w,
        e=_pick(e, c),
        lo=lo,
        hi=hi,
        margin=jnp.minimum(w - lo, hi - w),
        ok=ok,
        hit=jnp.zeros_like(ok),
        iters=jnp.zeros(ok.shape, jnp.int32),
        grid_e=e,
    )


def choose(per_d: PerDistance, omegas) -> Choice:
    """Pick, per task, the ``d`` with the widest margin among successes, else the nearest.

    ``omegas`` (W,) is the grid behind ``per_d.grid_e``. Infeasible tasks get the nearest
    achievable ``e`` seen (grid points and refined points), margin 0 and ``lo = hi = omega``.
    """
    best = jnp.argmax(jnp.where(per_d.ok, per_d.margin, -jnp.inf), axis=-1)
    feasible = jnp.any(per_d.ok, axis=-1)
    sel = lambda x, i: jnp.take_along_axis(x, i[:, None], axis=-1)[:, 0]  # noqa: E731
    index, omega, e = _nearest(per_d, omegas)
    keep = lambda x, alt: jnp.where(feasible, sel(x, best), alt)  # noqa: E731
    return Choice(
        index=jnp.where(feasible, best, index),
        omega=keep(per_d.omega, omega),
        e=keep(per_d.e, e),
        margin=keep(per_d.margin, 0.0),
        lo=keep(per_d.lo, omega),
        hi=keep(per_d.hi, omega),
        ok=feasible,
        hit=sel(per_d.hit, best),
        iters=sel(per_d.iters, best),
    )


def _nearest(per_d: PerDistance, omegas):
    """(index, omega, e) (T,) of the smallest |e| over the whole grid and the per-d results."""
    T = per_d.ok.shape[0]
    sel = lambda x, i: jnp.take_along_axis(x, i[:, None], axis=-1)[:, 0]  # noqa: E731
    ge = per_d.grid_e
    gabs = jnp.where(jnp.isfinite(ge), jnp.abs(ge), jnp.inf).reshape(T, -1)
    k = jnp.argmin(gabs, axis=-1)
    kd, kw = k // ge.shape[-1], k % ge.shape[-1]
    pabs = jnp.where(jnp.isfinite(per_d.e), jnp.abs(per_d.e), jnp.inf)
    hd = jnp.argmin(pabs, axis=-1)
    use_grid = jnp.min(gabs, axis=-1) < jnp.min(pabs, axis=-1)
    return (
        jnp.where(use_grid, kd, hd),
        jnp.where(use_grid, omegas[kw], sel(per_d.omega, hd)),
        jnp.where(use_grid, ge.reshape(T, -1)[jnp.arange(T), k], sel(per_d.e, hd)),
    )
