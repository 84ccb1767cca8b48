"""The forced phase of the stop: fixed-step RK4 on the forcing table's grid, with stick-slip events.

Used by ``jaxpivot.pivot.stop``. Time is measured in table samples, tau = (t - t0) k / dt
(k = speed_scale), so every lane shares the grid of *nodes* tau = n / S (S = ``substeps``) and
no step straddles a sample (where the interpolated forcing has kinks). The forcing inside an
interval: see ``make_table`` (linear in time, the in-plane vectors carried round by gravity's
turn over the interval). One *iteration* moves each lane by one step of its state machine:

* SLIDING: one classical RK4 step to the next node (the first step of a lane starts at its
  release, anywhere between nodes). The acceleration at the current point is carried (first
  stage), and the one at the end is evaluated for the next step and for stop location; sin and
  cos of theta are carried too (stages without ``sin``: see ``_rk4``). A step that carries
  theta' through zero is not taken: the quintic Hermite interpolant of the step
  (``_integrator._hermite_stop``) gives the stop's fraction u, and the lane goes to STOPPING.
* STOPPING: one RK4 step of length u h from the same start, corrected to theta' = 0 by the local
  quadratic; there the static test: |T| <= Cthr sticks (STUCK), otherwise the object slides on
  in the direction of T (a reversal).
* STUCK: theta' = 0 and theta fixed, so T is a function of time only. If |T| at the next node
  still is <= Cthr the lane moves there; otherwise it breaks away where the linear interpolant
  of T between the nodes reaches +-Cthr, and slides.
* DONE: reached tau_e, the first sample from which the table is motionless (the arm at rest),
  or the lane's own earlier end ``tau_end`` (a trace's intermediate instants).

The loops over these iterations (sorted chunks, lanes held throughout, traces) are in
``jaxpivot.pivot._stop_runner``; lanes that have not reached tau_e within its iteration cap
are reported as unfinished by the caller. Forward-mode differentiable.

Records are NamedTuples of 1-D arrays, one entry per lane (the caller flattens). Units: rad,
rad/s, rad/s^2, N m, s; tau in samples.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxpivot.pivot._integrator import _hermite_stop, rotate

SLIDING, STOPPING, STUCK, DONE = 0, 1, 2, 3  # modes of a lane


class Lanes(NamedTuple):
    """Per-lane constants of the forced phase, each (L,)."""

    J: jax.Array  # kg m^2, I + m r^2
    mu: jax.Array  # N m s
    C: jax.Array  # N m, sliding Coulomb torque
    Cthr: jax.Array  # N m, static threshold max(C_s, C)
    mr: jax.Array  # kg m, m r
    mr2: jax.Array  # kg m^2, m r^2
    k: jax.Array  # speed scale (dimensionless)
    ct: jax.Array  # cos(turn)
    st: jax.Array  # sin(turn)
    hs: jax.Array  # s per sample, dt / k
    theta0: jax.Array  # rad, angle at the release
    tau_end: jax.Array  # samples, where the lane's forced phase ends: tau_e, or earlier (traces)


class Table(NamedTuple):
    """The forcing table by intervals (K - 1 of them; see ``make_table``)."""

    base: jax.Array  # (K - 1, 7), the rows of Forcing.table at the start of each interval
    slope: jax.Array  # (K - 1, 7), in-plane pairs: Rot(-phi) next - base; Omega'_z: next - base
    phi: jax.Array  # (K - 1,), rad, turn of gravity over the interval (0 where undefined)
    rate0: jax.Array  # (K - 1,), rad per sample, gravity's turning rate at the interval's start
    rate1: jax.Array  # (K - 1,), rad per sample, at its end
    tau_e: jax.Array  # samples (scalar), where the arm comes to rest
    node_rows: jax.Array  # ((K - 1) S, 7), the interpolated rows at the grid nodes n = 1..
    node_tau: jax.Array  # ((K - 1) S,), samples, those nodes' positions n / S


class State(NamedTuple):
    """Forced-phase state of every lane, each (L,)."""

    theta: jax.Array  # rad
    omega: jax.Array  # rad/s
    acc: jax.Array  # rad/s^2, theta'' here in direction s (SLIDING)
    tau: jax.Array  # samples, position in the table
    node: jax.Array  # int32, the next grid node to reach (tau < node / S)
    s: jax.Array  # +-1, sliding direction
    hp: jax.Array  # samples, STOPPING: the step to the stop
    mode: jax.Array  # int32, SLIDING / STOPPING / STUCK / DONE
    max_slip: jax.Array  # rad, largest |theta - theta0| so far
    moved: jax.Array  # bool, has slid since the release
    tau_stick: jax.Array  # samples, where the lane last came to a stick (or started stuck)
    n_events: jax.Array  # int32, stops and breakaways
    torque: jax.Array  # N m, STUCK: T at the current point
    sn: jax.Array  # sin theta, carried (no sin in the loop)
    cs: jax.Array  # cos theta, carried


class _Field(NamedTuple):
    """The forcing in a lane's terms at one time, each (L,): effective field e = g - a (m/s^2),
    (Omega_x, Omega_y) (rad/s) and J Omega'_z (N m)."""

    ex: jax.Array
    ey: jax.Array
    wx: jax.Array
    wy: jax.Array
    jw: jax.Array


_PAIRS = ((0, 1), (2, 3), (4, 5))  # in-plane vector channels of a row: g, a_P, Omega_xy
_MAX_PHI = 0.5  # rad: gravity turning more between samples falls back to linear interpolation


def _rot(row, sn, cs, xp=jnp):
    """Each in-plane pair of ``row`` (..., 7) rotated by the angle with sine sn, cosine cs."""
    cols = [row[..., i] for i in range(7)]
    for i, k in _PAIRS:
        x, y = cols[i], cols[k]
        cols[i], cols[k] = cs * x - sn * y, sn * x + cs * y
    return xp.stack(cols, axis=-1)


def make_table(rows, S: int, xp=jnp) -> Table:
    """Table from the (K, 7) rows of ``Forcing.table`` (module docstring of ``stop``) for
    ``S`` substeps per sample; ``xp`` = jnp (traced tables) or np (a concrete table, made on
    the host once per call, so the compiled stop kernel takes it as an input).

    Interpolation on interval j at fraction u: Omega'_z linearly; the in-plane vectors (g, a_P,
    Omega_xy) as Rot(psi(u)) (v_j + u (Rot(-phi_j) v_j+1 - v_j)), phi_j the angle gravity turns
    from sample j to j + 1 and psi the cubic Hermite interpolant of that turn (psi(0) = 0,
    psi(1) = phi_j, rates from centred differences of the phi's, one-sided second order at the
    table's ends): exact for vectors fixed in the world while the plane turns about its normal
    at a rate linear in time (so for ``Forcing.line_brake``); linear interpolation where
    gravity does not turn. tau_e is the first sample q such that rows
    q..K-1 are motionless (a_P, Omega, Omega' all 0) with the last row's gravity, else K - 1.
    """
    K = rows.shape[0]
    g0, g1 = rows[:-1, :2], rows[1:, :2]
    cross = g0[:, 0] * g1[:, 1] - g0[:, 1] * g1[:, 0]
    dot = g0[:, 0] * g1[:, 0] + g0[:, 1] * g1[:, 1]
    tiny = xp.minimum(xp.hypot(*g0.T), xp.hypot(*g1.T)) <= 1e-9
    phi = xp.arctan2(cross, xp.where(tiny, 1.0, dot))
    phi = xp.where(tiny | (xp.abs(phi) > _MAX_PHI), 0.0, phi)
    nxt = _rot(rows[1:], -xp.sin(phi), xp.cos(phi), xp)
    if K >= 3:
        inner = 0.5 * (phi[:-1] + phi[1:])  # rates at samples 1..K-2
        first, last = 0.5 * (3 * phi[0] - phi[1]), 0.5 * (3 * phi[-1] - phi[-2])
        rates = xp.concatenate([first[None], inner, last[None]])
    else:
        rates = xp.concatenate([phi, phi])
    tau_e = xp.asarray(rest_sample(rows, xp)).astype(rows.dtype)
    base, slope = rows[:-1], nxt - rows[:-1]
    node_rows, node_tau = _node_rows(base, slope, phi, rates[:-1], rates[1:], S, xp)
    return Table(base, slope, phi, rates[:-1], rates[1:], tau_e, node_rows, node_tau)


def _node_rows(base, slope, phi, rate0, rate1, S: int, xp):
    """The interpolated forcing rows (N, 7) at the grid nodes n = 1..N (N = (K - 1) S) and
    their positions tau (N,), samples (table-wide, no lane terms; see ``make_table``)."""
    n = xp.arange(1, base.shape[0] * S + 1)
    j = (n - 1) // S
    u = n / S - j
    row = base[j] + u[:, None] * slope[j]
    u2 = u * u
    psi = phi[j] * u2 * (3.0 - 2.0 * u) + rate0[j] * u * (1.0 - u) ** 2 + rate1[j] * u2 * (u - 1.0)
    sp, cp = _sincos_small(psi)
    return _rot(row, sp, cp, xp), n / S


def rest_sample(rows, xp=jnp):
    """The first sample q of the (K, 7) table rows such that rows q..K-1 are motionless (a_P,
    Omega, Omega' all 0, the last row's gravity), at most K - 1 (int); ``xp`` = jnp or np."""
    K = rows.shape[0]
    still = xp.all(rows[:, 2:] == 0.0, axis=1) & xp.all(rows[:, :2] == rows[-1:, :2], axis=1)
    tail = xp.flip(xp.cumprod(xp.flip(still.astype(xp.int32))))  # 1 where rows j.. are still
    return xp.minimum(K - xp.sum(tail), K - 1)


class _Interval(NamedTuple):
    """The forcing on a lane's current interval in the lane's terms, each (L,): at fraction u,
    e = Rot(psi(u)) (e0 + u e1) (effective field g - k^2 Rot(turn) a_P, m/s^2),
    (Omega_x, Omega_y) = Rot(psi(u)) (w0 + u w1) (rad/s), J Omega'_z = q0 + u q1 (N m)."""

    e0x: jax.Array
    e0y: jax.Array
    e1x: jax.Array
    e1y: jax.Array
    w0x: jax.Array
    w0y: jax.Array
    w1x: jax.Array
    w1y: jax.Array
    q0: jax.Array
    q1: jax.Array
    phi: jax.Array  # rad, gravity's turn over the interval
    r0: jax.Array  # rad per sample, its rate at the start
    r1: jax.Array  # rad per sample, at the end


def _interval(tab: Table, j, c: Lanes) -> _Interval:
    """Gather interval j (int32, L) of the table and put it in each lane's terms."""
    b, sl = jnp.take(tab.base, j, axis=0), jnp.take(tab.slope, j, axis=0)
    k2 = c.k * c.k

    def eff(r):  # g - k^2 Rot(turn) a_P, (x, y)
        return (r[:, 0] - k2 * (c.ct * r[:, 2] - c.st * r[:, 3]),
                r[:, 1] - k2 * (c.st * r[:, 2] + c.ct * r[:, 3]))  # fmt: skip

    (e0x, e0y), (e1x, e1y) = eff(b), eff(sl)
    jk2 = c.J * k2
    return _Interval(
        e0x, e0y, e1x, e1y, c.k * b[:, 4], c.k * b[:, 5], c.k * sl[:, 4], c.k * sl[:, 5],
        jk2 * b[:, 6], jk2 * sl[:, 6], *(jnp.take(x, j) for x in (tab.phi, tab.rate0, tab.rate1)),
    )  # fmt: skip


_SIN_SMALL = tuple(-1.0 / ((2 * k) * (2 * k + 1)) for k in range(1, 7))
_COS_SMALL = tuple(-1.0 / ((2 * k - 1) * (2 * k)) for k in range(1, 8))


def _sincos_small(x):
    """sin x, cos x for |x| <= _MAX_PHI (Taylor to x^13 / x^14: relative error < 1e-14)."""
    x2 = x * x

    def nested(coef):
        out = 1.0
        for a in coef[::-1]:
            out = 1.0 + a * x2 * out
        return out

    return x * nested(_SIN_SMALL), nested(_COS_SMALL)


def _field_at(iv: _Interval, u) -> _Field:
    """The field at fraction u (L,) of the interval (see ``make_table``)."""
    u2 = u * u
    psi = iv.phi * u2 * (3.0 - 2.0 * u) + iv.r0 * u * (1.0 - u) ** 2 + iv.r1 * u2 * (u - 1.0)
    sp, cp = _sincos_small(psi)
    ex, ey = iv.e0x + u * iv.e1x, iv.e0y + u * iv.e1y
    wx, wy = iv.w0x + u * iv.w1x, iv.w0y + u * iv.w1y
    return _Field(cp * ex - sp * ey, sp * ex + cp * ey, cp * wx - sp * wy, sp * wx + cp * wy,
                  iv.q0 + u * iv.q1)  # fmt: skip


def torque_cs(cs, sn, f: _Field, c: Lanes):
    """T (N m) at cos theta = cs, sin theta = sn under the field f (module docstring of forcing)."""
    p = f.wx * cs + f.wy * sn
    q = f.wy * cs - f.wx * sn
    return c.mr * (cs * f.ey - sn * f.ex) - c.mr2 * p * q - f.jw


def _acc(sn, cs, omega, s, f: _Field, c: Lanes):
    return (torque_cs(cs, sn, f, c) - c.mu * omega - c.C * s) / c.J


def _rk4(st: State, h, fm, f1, c):
    """One RK4 step of length h (s) from the state (its carried acceleration is the first
    stage); returns theta1, omega1, theta'' there and sin, cos of theta1.

    The stages are those of RK4 on the augmented system (theta, omega, n), n = (cos, sin)
    theta with n' = omega (-sin, cos) theta: no sine at the stages. The new n is the carried
    one turned by the step's angle change (``rotate``), so it stays (cos, sin) of theta."""
    w, a0, s, cs, sn = st.omega, st.acc, st.s, st.cs, st.sn
    hh = 0.5 * h
    w2 = w + hh * a0
    cs2, sn2 = cs - hh * w * sn, sn + hh * w * cs
    k2 = _acc(sn2, cs2, w2, s, fm, c)
    w3 = w + hh * k2
    cs3, sn3 = cs - hh * w2 * sn2, sn + hh * w2 * cs2
    k3 = _acc(sn3, cs3, w3, s, fm, c)
    w4 = w + h * k3
    cs4, sn4 = cs - h * w3 * sn3, sn + h * w3 * cs3
    k4 = _acc(sn4, cs4, w4, s, f1, c)
    d1 = (h / 6.0) * (w + 2.0 * w2 + 2.0 * w3 + w4)
    w1 = w + (h / 6.0) * (a0 + 2.0 * k2 + 2.0 * k3 + k4)
    sn1, cs1 = rotate(sn, cs, d1)
    norm = 1.5 - 0.5 * (sn1 * sn1 + cs1 * cs1)  # keep sin^2 + cos^2 = 1 against drift
    sn1, cs1 = sn1 * norm, cs1 * norm
    return st.theta + d1, w1, _acc(sn1, cs1, w1, s, f1, c), sn1, cs1


def initial_state(theta0, tau_s, tab: Table, c: Lanes, S: int) -> State:
    """The state at the release (tau_s samples; lanes at or past tau_e start DONE)."""
    K1 = tab.base.shape[0]
    start = jnp.minimum(tau_s, c.tau_end)
    j = jnp.clip(jnp.floor(start).astype(jnp.int32), 0, K1 - 1)
    sn, cs = jnp.sin(theta0), jnp.cos(theta0)
    T = torque_cs(cs, sn, _field_at(_interval(tab, j, c), start - j), c)
    stuck = jnp.abs(T) <= c.Cthr
    s = jnp.where(T >= 0, 1.0, -1.0)
    done = start >= c.tau_end
    mode = jnp.where(done, DONE, jnp.where(stuck, STUCK, SLIDING)).astype(jnp.int32)
    zero = jnp.zeros_like(theta0)
    return State(
        theta=theta0, omega=zero, acc=jnp.where(stuck, 0.0, (T - c.C * s) / c.J),
        tau=jnp.where(done, c.tau_end, start), node=jnp.floor(start * S).astype(jnp.int32) + 1,
        s=s, hp=zero, mode=mode, max_slip=zero, moved=~stuck & ~done, tau_stick=start,
        n_events=jnp.zeros(theta0.shape, jnp.int32), torque=T, sn=sn, cs=cs,
    )  # fmt: skip


def step(st: State, tab: Table, c: Lanes, S: int) -> State:
    """One iteration of every lane's state machine (module docstring)."""
    K1 = tab.base.shape[0]
    sliding, stopping, stuck = st.mode == SLIDING, st.mode == STOPPING, st.mode == STUCK
    tau_n = st.node.astype(st.tau.dtype) / S  # the next node
    tau1 = jnp.where(stopping, st.tau + st.hp, tau_n)
    dtau = tau1 - st.tau
    h = dtau * c.hs
    j = jnp.clip((st.node - 1) // S, 0, K1 - 1)
    iv = _interval(tab, j, c)
    u0, u1 = st.tau - j, tau1 - j
    f1, fm = _field_at(iv, u1), _field_at(iv, 0.5 * (u0 + u1))
    th1, w1, a1, sn1, cs1 = _rk4(st, h, fm, f1, c)
    # SLIDING: a step through theta' = 0 is not taken; go to STOPPING
    cross = sliding & (st.s * w1 < 0)
    u = _hermite_stop(st.theta, st.omega, st.acc, th1, w1, a1, h, st.s, 1.0)
    # STOPPING: land on theta' = 0 (local quadratic; the forcing taken at the step's end, a
    # residual time |dtc| ~ |omega1 / theta''| away), static test there
    dtc = jnp.where(w1 * a1 < 0, -w1 / jnp.where(a1 != 0, a1, 1.0), 0.0)
    sn_s, cs_s = rotate(sn1, cs1, 0.5 * w1 * dtc)
    tau_s = jnp.minimum(tau1 + dtc / c.hs, tau_n)
    T_s = torque_cs(cs_s, sn_s, f1, c)
    # STUCK: hold to the next node, or break away where T reaches +-Cthr
    T0, T1 = st.torque, torque_cs(st.cs, st.sn, f1, c)
    sticks = stopping & (jnp.abs(T_s) <= c.Cthr)
    reverses = stopping & ~sticks
    breaks = stuck & (jnp.abs(T1) > c.Cthr)
    level = jnp.where(T1 > 0, c.Cthr, -c.Cthr)
    ub = jnp.clip((level - T0) / jnp.where(T1 != T0, T1 - T0, 1.0), 0.0, 1.0)
    s_new = jnp.where(reverses, jnp.where(T_s > 0, 1.0, -1.0),
                      jnp.where(breaks, jnp.where(T1 > 0, 1.0, -1.0), st.s))  # fmt: skip
    take = sliding & ~cross
    theta = jnp.where(take, th1, jnp.where(stopping, th1 + 0.5 * w1 * dtc, st.theta))
    tau = jnp.where(take | (stuck & ~breaks), tau_n,
                    jnp.where(stopping, tau_s, jnp.where(breaks, st.tau + ub * dtau, st.tau)))
    node = jnp.where(tau >= tau_n, st.node + 1, st.node)
    end = node.astype(tau.dtype) / S > c.tau_end + 0.5 / S  # passed the lane's last node
    mode = jnp.where(cross, STOPPING, jnp.where(sticks, STUCK,
                                                jnp.where(reverses | breaks, SLIDING, st.mode)))
    mode = jnp.where(end & (st.mode != DONE), DONE, mode)
    acc = jnp.where(take, a1, jnp.where(reverses, (T_s - c.C * s_new) / c.J,
                                        jnp.where(breaks, (level - c.C * s_new) / c.J, st.acc)))
    return State(
        theta=theta, omega=jnp.where(take, w1, jnp.where(stopping | stuck, 0.0, st.omega)),
        acc=acc, tau=tau, node=node, s=s_new, hp=jnp.where(cross, u * dtau, st.hp),
        mode=mode.astype(jnp.int32),
        max_slip=jnp.maximum(st.max_slip, jnp.abs(theta - c.theta0)),
        moved=st.moved | breaks, tau_stick=jnp.where(sticks, tau_s, st.tau_stick),
        n_events=st.n_events + (cross | breaks).astype(jnp.int32),
        torque=jnp.where(sticks, T_s, jnp.where(stuck, T1, st.torque)),
        sn=jnp.where(take, sn1, jnp.where(stopping, sn_s, st.sn)),
        cs=jnp.where(take, cs1, jnp.where(stopping, cs_s, st.cs)),
    )  # fmt: skip
