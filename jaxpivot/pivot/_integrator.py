"""Batched adaptive integrator of the sliding pivot (used by ``jaxpivot.pivot.dynamics``).

Every lane (one swing) is integrated by its own adaptive Dormand-Prince 5(4) step sequence; all
lanes advance together in one ``lax.while_loop`` (one *iteration* = one trial step per lane).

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
* Utilisation: a batched loop costs as many iterations as its slowest lane; ``run`` packs the
  stragglers into smaller batches, ``run_chunked`` runs large batches in cache-sized chunks.

XLA on CPU fuses elementwise producers into *each* consumer, duplicating them: written naively,
the stage values would be recomputed for every output of the loop body (measured: 68 ``sin``
per iteration instead of 7, 8x the cost). It does not duplicate divisions, so every value that
several outputs need ends in a division (by J, or by ``one``, an opaque per-lane 1.0); the
compiled loop then computes each once.

Shapes: every array here is 1-D, one entry per lane (the caller flattens and broadcasts).
Units: rad, rad/s, rad/s^2, s.
"""

from __future__ import annotations

from fractions import Fraction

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
_IDLE, _TAKE, _REJECT, _CROSS, _CREEP, _ARRIVE = (
    0.0,
    1.0,
    2.0,
    3.0,
    4.0,
    5.0,
)  # per-iteration action


def _comb(coef, ks):
    return sum(float(a) * k for a, k in zip(coef, ks, strict=False) if a != 0)


def acceleration(theta, omega, s, c):
    """theta'' (rad/s^2) while sliding in direction s (+-1), shape of theta."""
    return (c["G"] * jnp.sin(theta + c["alpha"]) - c["mu"] * omega - c["C"] * s) / c["J"]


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
    G, mu, Cs, J = c["G"], c["mu"], c["C"] * s, c["J"]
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
    one = c["one"]
    n1, n2 = n1 / one, z2 / one
    e1, e2 = hh * _comb(_EA, k), h * _comb(_E, k)
    # error scales: angles against 1 rad (they are not wrapped, so |theta| means nothing),
    # velocities against max(|omega|, 1 rad / tau), so the tolerance does not vanish at a stop
    sc1 = atol + rtol
    sc2 = atol + rtol * jnp.maximum(jnp.maximum(jnp.abs(omega), jnp.abs(n2)), c["wscale"])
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
    base = np.pi - s * c["asr"]
    u = (theta + c["alpha"] - base) / _TWO_PI
    k = jnp.where(s > 0, jnp.ceil(u), jnp.floor(u))
    th_star = base + _TWO_PI * k - c["alpha"]
    x = s * (theta - th_star)  # <= 0: still behind theta*
    v = s * omega
    creep = c["can_creep"] & (v >= 0) & (-x < c["span"]) & (c["fast"] * x + v < 0)
    # A lane that sits within the integrator's resolution of theta* (either side: the one
    # ahead or the one just passed), with |theta'| below the velocity resolution, is at theta*:
    # where gravity barely beats friction the tolerance-limited steps would otherwise hover there.
    th_prev = th_star - s * _TWO_PI
    near_prev = jnp.abs(theta - th_prev) < rtol
    near = (jnp.abs(x) < rtol) | near_prev
    slow = jnp.abs(omega) < rtol * c["wscale"]
    settled = c["can_creep"] & near & slow & ~creep
    th_star = jnp.where(settled & near_prev, th_prev, th_star)
    gap = jnp.where(creep, -x, jnp.where(settled, 0.0, -1.0))
    return gap / c["one"], th_star / c["one"]


def step(st, c, *, rtol, atol, h_max, max_steps):
    """Advance every active lane by one trial step (state dict -> state dict, same shapes).

    Mode 0 takes adaptive steps. When an accepted step carries omega through zero, the lane
    stays put and switches to mode 1 with ``hp``, the step length to the stop from the Hermite
    interpolant. Mode 1 takes that step from the same start and moves to its end, corrected to
    omega = 0 by the local quadratic (theta += -omega^2 / (2 theta'')), then applies the static
    test: stick, or reverse and go on in mode 0.
    """
    theta, omega, acc, t, h, s = (st[k] for k in ("theta", "omega", "acc", "t", "h", "s"))
    regime = st["regime"]
    mode = regime == STOPPING
    active = (regime < 0) & (st["n"] < max_steps)

    gap, th_star = _creep_test(theta, omega, s, c, rtol)
    hh = jnp.where(mode, st["hp"], h)
    n1, n2, a1, err, sn1, cs1 = _dp5(theta, omega, acc, st["sn"], st["cs"], hh, s, c, rtol, atol)
    # what each lane does, as one materialised code (so the outputs do not recompute the tests)
    ok = jnp.isfinite(err) & jnp.isfinite(n1) & jnp.isfinite(n2) & (err <= 1.0)
    code = jnp.where(s * n2 < 0, _CROSS, _TAKE)
    code = jnp.where(~ok, _REJECT, code)
    code = jnp.where(gap >= 0, _CREEP, code)
    code = jnp.where(mode, _ARRIVE, code)
    code = jnp.where(active, code, _IDLE) / c["one"]
    take, crossed, creep, arrive = code == _TAKE, code == _CROSS, code == _CREEP, code == _ARRIVE
    go = take | crossed | (code == _REJECT)
    u = _hermite_stop(theta, omega, acc, n1, n2, a1, h, s, c["one"])

    # mode 1: the step to the stop, then the quadratic correction to omega = 0
    # (only where the motion really decelerates into the stop; else no extrapolation)
    dt = jnp.where(n2 * a1 < 0, -n2 / jnp.where(a1 != 0, a1, 1.0), 0.0)
    th_stop = n1 + 0.5 * n2 * dt
    sn_stop, cs_stop = rotate(sn1, cs1, 0.5 * n2 * dt)
    gs = c["G"] * sn_stop / c["one"]  # gravity torque at the stop, N m
    stick = arrive & (jnp.abs(gs) <= c["Cthr"])
    reverse = arrive & ~stick
    s_new = jnp.where(reverse, jnp.sign(gs), s)

    err = jnp.where(jnp.isfinite(err), err, 1e10)  # (also a step that turns too far)
    fac = 0.9 * jnp.where(err > 0, err, 1e-10) ** -0.2
    h_next = jnp.minimum(jax.lax.stop_gradient(h * jnp.clip(fac, 0.2, 5.0)), h_max)

    return dict(
        theta=jnp.where(take, n1, jnp.where(arrive, th_stop, jnp.where(creep, th_star, theta))),
        omega=jnp.where(take, n2, jnp.where(arrive | creep, 0.0, omega)),
        acc=jnp.where(take, a1, jnp.where(arrive, (gs - c["C"] * s_new) / c["J"], acc)),
        t=jnp.where(take, t + h, jnp.where(arrive, t + hh + dt, t)),
        h=jnp.where(go, h_next, h),
        s=s_new,
        sn=jnp.where(take, sn1, jnp.where(arrive, sn_stop, st["sn"])),
        cs=jnp.where(take, cs1, jnp.where(arrive, cs_stop, st["cs"])),
        hp=jnp.where(crossed, u * h, st["hp"]),
        regime=jnp.where(
            stick,
            STICK,
            jnp.where(
                creep, CREEP, jnp.where(crossed, STOPPING, jnp.where(reverse, SLIDING, regime))
            ),
        ),
        n=st["n"] + active.astype(jnp.int32),
        gap=jnp.where(creep, gap, st["gap"]),
    )


def _live(st, max_steps):
    return (st["regime"] < 0) & (st["n"] < max_steps)


def _loop(step_fn, st, c, max_steps, budget=None):
    """Iterate until no lane is live (or ``budget`` iterations)."""

    def cond(carry):
        st, it = carry
        more = jnp.any(_live(st, max_steps))
        return more if budget is None else more & (it < budget)

    def body(carry):
        st, it = carry
        return step_fn(st, c), it + 1

    return jax.lax.while_loop(cond, body, (st, jnp.asarray(0, jnp.int32)))[0]


COMPACT_AFTER = 8  # iterations on the full batch before the stragglers are packed together
COMPACT_SHARE = 4  # each packing level is 1/4 of the one above


def run(step_fn, st, c, max_steps, size, budget=COMPACT_AFTER, share=COMPACT_SHARE):
    """Run all lanes to the end, packing stragglers into smaller batches (recursively).

    A batched while loop costs as many iterations as its slowest lane needs. After ``budget``
    iterations the unfinished lanes are gathered into a batch ``1/share`` the size, which is
    run the same way (so its own stragglers are packed again), and scattered back; repeated
    while more than that many remain.
    """
    cap = size // share
    if cap < 64:
        return _loop(step_fn, st, c, max_steps)
    st = _loop(step_fn, st, c, max_steps, budget=budget)

    def cond(st):
        return jnp.any(_live(st, max_steps))

    def body(st):
        (idx,) = jnp.nonzero(_live(st, max_steps), size=cap, fill_value=size)
        gather = lambda x: jnp.take(x, idx, mode="clip")  # noqa: E731
        sub, subc = jax.tree_util.tree_map(gather, st), jax.tree_util.tree_map(gather, c)
        sub["n"] = jnp.where(idx >= size, max_steps, sub["n"])  # padding: not live
        sub = run(step_fn, sub, subc, max_steps, cap, budget, share)
        return jax.tree_util.tree_map(lambda x, y: x.at[idx].set(y, mode="drop"), st, sub)

    return jax.lax.while_loop(cond, body, st)


CHUNK = 2048  # lanes per chunk: keeps the loop's working set in cache


def run_chunked(step_fn, st, c, max_steps, size):
    """Run large batches chunk by chunk (``lax.map``): same result, better cache use."""
    if size <= 2 * CHUNK:
        return run(step_fn, st, c, max_steps, size)
    n_chunks = -(-size // CHUNK)
    pad = n_chunks * CHUNK - size

    def split(x):
        x = jnp.concatenate([x, jnp.broadcast_to(x[:1], (pad,))]) if pad else x
        return x.reshape(n_chunks, CHUNK)

    st_c, c_c = jax.tree_util.tree_map(split, st), jax.tree_util.tree_map(split, c)
    out = jax.lax.map(lambda sc: run(step_fn, sc[0], sc[1], max_steps, CHUNK), (st_c, c_c))
    return jax.tree_util.tree_map(lambda x: x.reshape(-1)[:size], out)


def run_traced(step_fn, st, c, max_steps):
    """Like ``run`` without packing, recording (t, theta, omega) after every iteration.

    Returns the final state and three arrays of shape (lanes, max_steps + 1); past a lane's
    last iteration they repeat its final state.
    """
    steps = jnp.arange(max_steps + 1)
    init = tuple(
        jnp.broadcast_to(st[k][:, None], st[k].shape + (max_steps + 1,))
        for k in ("t", "theta", "omega")
    )

    def cond(carry):
        i, st, _ = carry
        return jnp.any(_live(st, max_steps)) & (i < max_steps)

    def body(carry):
        i, st, bufs = carry
        new = step_fn(st, c)
        rec = steps[None, :] >= i + 1
        bufs = tuple(
            jnp.where(rec, new[k][:, None], b)
            for k, b in zip(("t", "theta", "omega"), bufs, strict=True)
        )
        return i + 1, new, bufs

    _, st, bufs = jax.lax.while_loop(cond, body, (jnp.asarray(0, jnp.int32), st, init))
    return st, bufs
