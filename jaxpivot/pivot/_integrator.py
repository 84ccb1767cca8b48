"""One step of the batched adaptive integrator of the sliding pivot (for ``pivot.dynamics``).

Every lane (one swing) is integrated by its own adaptive Dormand-Prince 5(4) step sequence; all
lanes advance together (``jaxpivot.pivot._runner`` loops over :func:`step`: one *iteration* =
one trial step per lane).

* FSAL: the acceleration at the current point is carried in the state (``acc``), so a trial
  step evaluates six new stages; the seventh is the acceleration at the new point.
* No float64 ``sin`` in the loop: sin and cos of theta + alpha are carried in the state
  (``sn``, ``cs``) and each stage's value comes from them by the angle-addition formulas with
  Taylor series of the (small) angle change (``rotate``, to ~1 ulp; steps that would turn by
  more than ``_MAX_TURN`` are rejected). Seven ``sin`` calls were two thirds of an iteration.
* Stops (theta' = 0): when an accepted step carries omega through zero, the quintic Hermite
  interpolant of theta over the step (values, velocities and accelerations at both ends) is
  solved for omega = 0 by safeguarded Newton; the lane then takes one step of that length from
  the same start (mode 1), corrects it to omega = 0 by the local quadratic and applies the
  static test: stick, or reverse (Karnopp's switch without a velocity band).
* Creep is resolved in closed form by a phase-plane test (see ``_creep_test``).

XLA on CPU fuses elementwise producers into *each* consumer, duplicating them: written naively,
the stage values would be recomputed for every output of the loop body (measured: 68 ``sin``
per iteration instead of 7, 8x the cost). It does not duplicate divisions, so every value that
several outputs need ends in a division (by J, or by ``one``, an opaque per-lane 1.0); the
compiled loop then computes each once.

Records: :class:`State` (what changes from step to step) and :class:`Lanes` (per-lane
constants), both NamedTuples (pytrees) of 1-D arrays with one entry per lane (the caller
flattens and broadcasts). Units: rad, rad/s, rad/s^2, s, N m, kg m^2.
"""

from __future__ import annotations

from fractions import Fraction
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

# Dormand-Prince 5(4) tableau, exact. B5 is the last row of A (first-same-as-last).
_F = Fraction
_A = (
    (),
    (_F(1, 5),),
    (_F(3, 40), _F(9, 40)),
    (_F(44, 45), _F(-56, 15), _F(32, 9)),
    (_F(19372, 6561), _F(-25360, 2187), _F(64448, 6561), _F(-212, 729)),
    (_F(9017, 3168), _F(-355, 33), _F(46732, 5247), _F(49, 176), _F(-5103, 18656)),
    (_F(35, 384), _F(0), _F(500, 1113), _F(125, 192), _F(-2187, 6784), _F(11, 84)),
)
_B4 = (
    _F(5179, 57600),
    _F(0),
    _F(7571, 16695),
    _F(393, 640),
    _F(-92097, 339200),
    _F(187, 2100),
    _F(1, 40),
)
_E = tuple(b5 - b4 for b5, b4 in zip(_A[6] + (_F(0),), _B4, strict=True))
# theta' = omega exactly, so the angle stages need only the accelerations k (Nystrom form):
#   z1_i = theta + c_i h omega + h^2 sum_l (A A)_il k_l,   z2_i = omega + h sum_l A_il k_l
_NODE = tuple(sum(row, _F(0)) for row in _A)
_AA = tuple(
    tuple(sum((_A[i][j] * _A[j][m] for j in range(m + 1, i)), _F(0)) for m in range(i))
    for i in range(7)
)
_EA = tuple(sum((_E[j] * _A[j][m] for j in range(m + 1, 7)), _F(0)) for m in range(7))

_TWO_PI = 2.0 * np.pi
_NEWTON = 2  # safeguarded Newton iterations for the stop inside a step
STICK, CREEP = 0, 1  # Regime codes used here (see jaxpivot.pivot.dynamics.Regime)
SLIDING, STOPPING = -1, -2  # internal codes of lanes still running (mode 0 and mode 1)
# What a lane does in one iteration, as a float code (so that it can end in a division by
# ``one`` and be materialised once; see the module docstring).
_IDLE = 0.0  # finished, or out of steps: nothing changes
_TAKE = 1.0  # accept the trial step
_REJECT = 2.0  # reject it (error too large, non-finite, or turns too far); shrink h
_CROSS = 3.0  # accepted step carries omega through zero: stay, switch to mode 1 (STOPPING)
_CREEP = 4.0  # the phase-plane test proves creep: snap to theta*
_ARRIVE = 5.0  # mode 1: take the step to the stop, then the static test


class Lanes(NamedTuple):
    """Per-lane constants of the swing, each (L,): hoisted out of the loop.

    Built by ``jaxpivot.pivot.dynamics``; G, C and Cthr are made safe (finite, G >= 0) in lanes
    that do not run.
    """

    G: jax.Array  # N m, gravity torque amplitude m |g_p| r (>= 0)
    mu: jax.Array  # N m s, viscous coefficient
    C: jax.Array  # N m, sliding Coulomb torque sigma_k (d0 - d)
    J: jax.Array  # kg m^2, inertia about the pivot I + m r^2
    alpha: jax.Array  # rad, eq. 1's angle (pi added where g_p < 0)
    Cthr: jax.Array  # N m, static threshold max(C_s, C)
    asr: jax.Array  # rad, arcsin(C / G) clipped to [0, pi/2]: theta* offset from the equilibrium
    wscale: jax.Array  # rad/s, velocity error scale 1 rad / tau (tau the swing's time scale)
    one: jax.Array  # an opaque 1.0 (J / J): dividing by it keeps XLA from duplicating work
    fast: jax.Array  # 1/s, fast rate of the linearised overdamped motion at theta*
    slow: jax.Array  # 1/s, slow rate of it (> 0; for the creep settling time)
    span: jax.Array  # rad, pi - 2 asr: from the unstable equilibrium behind to theta*
    can_creep: jax.Array  # bool, G > C and theta* overdamped (creep possible)


class State(NamedTuple):
    """Integrator state of every lane, each (L,); :func:`step` maps it to a new ``State``."""

    theta: jax.Array  # rad, angle (never wrapped)
    omega: jax.Array  # rad/s, angular velocity
    acc: jax.Array  # rad/s^2, theta'' at (theta, omega) in direction s (first-same-as-last)
    t: jax.Array  # s, time since the start of the swing
    h: jax.Array  # s, next trial step length
    s: jax.Array  # +1 or -1, sliding direction (sign of omega while sliding)
    hp: jax.Array  # s, mode 1 (STOPPING): step length from theta to the stop
    regime: jax.Array  # int32, SLIDING / STOPPING while running, else a Regime code
    n: jax.Array  # int32, iterations used
    gap: jax.Array  # rad, creep: distance to theta* when the creep was recognised
    sn: jax.Array  # sin(theta + alpha), carried (no sin in the loop)
    cs: jax.Array  # cos(theta + alpha), carried


def acceleration(theta, omega, s, c: Lanes):
    """theta'' (rad/s^2) while sliding in direction s (+-1), shape of theta."""
    return (c.G * jnp.sin(theta + c.alpha) - c.mu * omega - c.C * s) / c.J


def _comb(coef, ks):
    return sum(float(a) * k for a, k in zip(coef, ks, strict=False) if a != 0)


_MAX_TURN = 1.0  # rad: largest angle change within a step (the rotation series holds to ~1.2)
_SIN = (-1 / 6, 1 / 120, -1 / 5040, 1 / 362880, -1 / 39916800, 1 / 6227020800)
_COS = (-1 / 2, 1 / 24, -1 / 720, 1 / 40320, -1 / 3628800, 1 / 479001600, -1 / 87178291200)


def _horner(x2, coef):
    out = coef[-1]
    for a in coef[-2::-1]:
        out = a + x2 * out
    return 1.0 + x2 * out


def rotate(sn, cs, d, *, cos=True):
    """sin and cos of (u + d) from sn = sin u, cs = cos u, for |d| <= ~1.2 rad (to ~1 ulp).

    Taylor series of sin and cos at d / 2 (|d / 2| <= 0.6: the first omitted terms are below
    4e-16), then the double-angle formulas. Seven float64 ``sin`` calls per step cost two
    thirds of an iteration; this costs a third of that.
    """
    x = 0.5 * d
    x2 = x * x
    sx, cx = x * _horner(x2, _SIN), _horner(x2, _COS)
    sd, cm1 = 2.0 * sx * cx, -2.0 * sx * sx  # sin d, cos d - 1
    new_sn = sn + (sn * cm1 + cs * sd)
    return (new_sn, cs + (cs * cm1 - sn * sd)) if cos else new_sn


def _dp5(theta, omega, acc, sn, cs, h, s, c, rtol, atol):
    """One Dormand-Prince 5(4) trial step from theta, omega (sn, cs: sin, cos of theta + alpha).

    Returns theta1, omega1, acc1, the error ratio (<= 1: accepted; inf where an angle change
    inside the step exceeds _MAX_TURN), and sin, cos of theta1 + alpha.
    """
    k = [acc]
    hh = h * h
    G, mu, Cs, J = c.G, c.mu, c.C * s, c.J
    turn = jnp.abs(h * omega)
    for i in range(1, 7):
        d1 = float(_NODE[i]) * h * omega + hh * _comb(_AA[i], k)
        z2 = omega + h * _comb(_A[i], k)
        turn = jnp.maximum(turn, jnp.abs(d1))
        if i < 6:
            sin_z = rotate(sn, cs, d1, cos=False)
        else:  # the last stage is the new point (first-same-as-last)
            sin_z, cos_z = rotate(sn, cs, d1)
            n1 = theta + d1
        k.append((G * sin_z - mu * z2 - Cs) / J)  # ends in a division: computed once
    one = c.one
    n1, n2 = n1 / one, z2 / one
    e1, e2 = hh * _comb(_EA, k), h * _comb(_E, k)
    # error scales: angles against 1 rad (they are not wrapped, so |theta| means nothing),
    # velocities against max(|omega|, 1 rad / tau), so the tolerance does not vanish at a stop
    sc1 = atol + rtol
    sc2 = atol + rtol * jnp.maximum(jnp.maximum(jnp.abs(omega), jnp.abs(n2)), c.wscale)
    err = jnp.maximum(jnp.abs(e1) / sc1, jnp.abs(e2) / sc2)
    err = jnp.where(turn <= _MAX_TURN, err, jnp.inf) / one
    # keep sin^2 + cos^2 = 1 (one Newton step on the norm) so rounding cannot drift
    f = 1.5 - 0.5 * (sin_z * sin_z + cos_z * cos_z)
    return n1, n2, k[6], err, sin_z * f / one, cos_z * f / one


def _hermite_stop(theta, omega, acc, n1, n2, a1, h, s, one):
    """Fraction u in [0, 1] of a step where omega = 0 (the step carries s*omega from > 0 to < 0).

    The quintic Hermite interpolant p(u) matches theta, h*omega and h^2*theta'' at both ends;
    u is found by Newton on p'(u) = 0, kept inside the bracket [lo, hi] (s p' >= 0 at lo,
    < 0 at hi) by bisection.
    """
    r0 = n1 - theta - h * omega - 0.5 * h * h * acc
    r1 = h * (n2 - omega) - h * h * acc
    r2 = h * h * (a1 - acc)
    c3 = (10.0 * r0 - 4.0 * r1 + 0.5 * r2) / one
    c4 = (-15.0 * r0 + 7.0 * r1 - r2) / one
    c5 = (6.0 * r0 - 3.0 * r1 + 0.5 * r2) / one
    v0, a0 = h * omega, h * h * acc

    def dp(u):  # h * omega(u) and h^2 * theta''(u)
        return (
            v0 + u * (a0 + u * (3.0 * c3 + u * (4.0 * c4 + u * 5.0 * c5))),
            a0 + u * (6.0 * c3 + u * (12.0 * c4 + u * 20.0 * c5)),
        )

    lo, hi = jnp.zeros_like(theta), jnp.ones_like(theta)
    u = jnp.clip(omega / jnp.where(omega != n2, omega - n2, 1.0), 0.0, 1.0)
    for _ in range(_NEWTON):
        f, df = dp(u)
        fwd = s * f >= 0
        lo, hi = jnp.where(fwd, u, lo), jnp.where(fwd, hi, u)
        nu = u - f / jnp.where(df != 0, df, 1.0)
        u = jnp.where((nu > lo) & (nu < hi), nu, 0.5 * (lo + hi)) / one
    return u


def _creep_test(theta, omega, s, c, rtol=0.0):
    """Creep detection: (distance to theta* in rad where creeping, else -1; theta*).

    theta* is the nearest stable sliding equilibrium ahead, G sin(theta* + alpha) = C s. Below
    the fast eigen-line of the linearisation at theta* the object cannot cross theta*: the true
    restoring torque f(x) = K sin(-x) - C (1 - cos x) never exceeds the linear K (-x), so the
    linear motion bounds the true one from above in the phase plane. This holds anywhere
    between the unstable equilibrium behind and theta*.
    """
    base = np.pi - s * c.asr
    u = (theta + c.alpha - base) / _TWO_PI
    k = jnp.where(s > 0, jnp.ceil(u), jnp.floor(u))
    th_star = base + _TWO_PI * k - c.alpha
    x = s * (theta - th_star)  # <= 0: still behind theta*
    v = s * omega
    creep = c.can_creep & (v >= 0) & (-x < c.span) & (c.fast * x + v < 0)
    # A lane that sits within the integrator's resolution of theta* (either side: the one
    # ahead or the one just passed), with |theta'| below the velocity resolution, is at theta*:
    # where gravity barely beats friction the tolerance-limited steps would otherwise hover there.
    th_prev = th_star - s * _TWO_PI
    near_prev = jnp.abs(theta - th_prev) < rtol
    near = (jnp.abs(x) < rtol) | near_prev
    slow = jnp.abs(omega) < rtol * c.wscale
    settled = c.can_creep & near & slow & ~creep
    th_star = jnp.where(settled & near_prev, th_prev, th_star)
    gap = jnp.where(creep, -x, jnp.where(settled, 0.0, -1.0))
    return gap / c.one, th_star / c.one



def live(st: State, max_steps: int):
    """Lanes still running (SLIDING or STOPPING) with iterations left, bool (L,)."""
    return (st.regime < 0) & (st.n < max_steps)


class _Trial(NamedTuple):
    """End of one trial step (see ``_dp5``), each (L,)."""

    theta: jax.Array  # rad
    omega: jax.Array  # rad/s
    acc: jax.Array  # rad/s^2, theta'' there
    err: jax.Array  # error ratio (<= 1: acceptable; inf: turns more than _MAX_TURN)
    sn: jax.Array  # sin(theta + alpha)
    cs: jax.Array  # cos(theta + alpha)


def _action_code(tr: _Trial, s, gap, stopping, active, one):
    """What each lane does this iteration: one of _IDLE ... _ARRIVE, float (L,), materialised
    once (a division by ``one``) so that the outputs do not recompute the tests."""
    ok = jnp.isfinite(tr.err) & jnp.isfinite(tr.theta) & jnp.isfinite(tr.omega) & (tr.err <= 1.0)
    code = jnp.where(s * tr.omega < 0, _CROSS, _TAKE)
    code = jnp.where(~ok, _REJECT, code)
    code = jnp.where(gap >= 0, _CREEP, code)
    code = jnp.where(stopping, _ARRIVE, code)
    return jnp.where(active, code, _IDLE) / one


class _Stop(NamedTuple):
    """Mode 1's arrival: the end of the step to the stop, corrected to omega = 0, each (L,)."""

    theta: jax.Array  # rad
    dt: jax.Array  # s, time of the quadratic correction beyond the step
    sn: jax.Array  # sin(theta + alpha)
    cs: jax.Array  # cos(theta + alpha)
    gs: jax.Array  # N m, gravity torque G sin(theta + alpha) there


def _arrive(tr: _Trial, c: Lanes) -> _Stop:
    """Correct the end of the step to the stop to omega = 0 by the local quadratic,
    theta += -omega^2 / (2 theta''), only where the motion really decelerates into the stop
    (else no extrapolation)."""
    dt = jnp.where(tr.omega * tr.acc < 0, -tr.omega / jnp.where(tr.acc != 0, tr.acc, 1.0), 0.0)
    th_stop = tr.theta + 0.5 * tr.omega * dt
    sn_stop, cs_stop = rotate(tr.sn, tr.cs, 0.5 * tr.omega * dt)
    gs = c.G * sn_stop / c.one  # gravity torque at the stop, N m
    return _Stop(th_stop, dt, sn_stop, cs_stop, gs)


def _next_h(err, h, h_max):
    """Next step length (s), from the error ratio ``err`` of the step of length ``h``."""
    err = jnp.where(jnp.isfinite(err), err, 1e10)  # (also a step that turns too far)
    fac = 0.9 * jnp.where(err > 0, err, 1e-10) ** -0.2
    return jnp.minimum(jax.lax.stop_gradient(h * jnp.clip(fac, 0.2, 5.0)), h_max)


def step(st: State, c: Lanes, *, rtol, atol, h_max, max_steps) -> State:
    """Advance every active lane by one trial step (``State`` -> ``State``, same shapes).

    Mode 0 takes adaptive steps. When an accepted step carries omega through zero, the lane
    stays put and switches to mode 1 with ``hp``, the step length to the stop from the Hermite
    interpolant. Mode 1 takes that step from the same start and moves to its end, corrected to
    omega = 0 by the local quadratic (theta += -omega^2 / (2 theta'')), then applies the static
    test: stick, or reverse and go on in mode 0.
    """
    theta, omega, acc, t, h, s = st.theta, st.omega, st.acc, st.t, st.h, st.s
    mode = st.regime == STOPPING
    active = live(st, max_steps)
    gap, th_star = _creep_test(theta, omega, s, c, rtol)
    hh = jnp.where(mode, st.hp, h)
    tr = _Trial(*_dp5(theta, omega, acc, st.sn, st.cs, hh, s, c, rtol, atol))
    code = _action_code(tr, s, gap, mode, active, c.one)
    take, crossed, creep, arrive = code == _TAKE, code == _CROSS, code == _CREEP, code == _ARRIVE
    go = take | crossed | (code == _REJECT)
    u = _hermite_stop(theta, omega, acc, tr.theta, tr.omega, tr.acc, h, s, c.one)
    stop = _arrive(tr, c)
    stick = arrive & (jnp.abs(stop.gs) <= c.Cthr)
    reverse = arrive & ~stick
    s_new = jnp.where(reverse, jnp.sign(stop.gs), s)
    h_next = _next_h(tr.err, h, h_max)
    regime = jnp.where(crossed, STOPPING, jnp.where(reverse, SLIDING, st.regime))
    return State(
        theta=jnp.where(take, tr.theta, jnp.where(arrive, stop.theta,
                                                  jnp.where(creep, th_star, theta))),
        omega=jnp.where(take, tr.omega, jnp.where(arrive | creep, 0.0, omega)),
        acc=jnp.where(take, tr.acc, jnp.where(arrive, (stop.gs - c.C * s_new) / c.J, acc)),
        t=jnp.where(take, t + h, jnp.where(arrive, t + hh + stop.dt, t)),
        h=jnp.where(go, h_next, h),
        s=s_new,
        hp=jnp.where(crossed, u * h, st.hp),
        regime=jnp.where(stick, STICK, jnp.where(creep, CREEP, regime)),
        n=st.n + active.astype(jnp.int32),
        gap=jnp.where(creep, gap, st.gap),
        sn=jnp.where(take, tr.sn, jnp.where(arrive, stop.sn, st.sn)),
        cs=jnp.where(take, tr.cs, jnp.where(arrive, stop.cs, st.cs)),
    )  # fmt: skip
