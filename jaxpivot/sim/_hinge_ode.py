"""The swing on the hinge alone, integrated in numpy for many lanes at once (no MuJoCo step).

The batched replay (:mod:`jaxpivot.sim._replay_batch`) hands a sample over to the hinge alone
once the arm is at rest (the per-step engine's rule); from there the object is one hinge in the
plane's constant gravity field, MuJoCo's hinge model of
:func:`jaxpivot.sim.mujoco_model.build_hinge_model`:

* sliding:  ``J theta'' = G sin(theta + alpha) - mu theta' - C sgn(theta')``, with
  ``J = I + m r^2`` (kg m^2) the inertia about the hinge, ``G = m g_p r`` (N m), ``mu`` the
  hinge damping (N m s) and ``C`` the grip's friction loss (N m);
* at rest (``theta' = 0``): stays while ``|G sin(theta + alpha)| <= C`` (MuJoCo's friction loss
  has one level, static = sliding), else starts sliding the way gravity pulls.

Between stops the motion is smooth: classical RK4 with the friction's sign held over a step, at
steps of ``h <= h_max`` (default 1 ms, ten times MuJoCo's; at most a tenth of the swing's time
scale ``min(J / mu, sqrt(J / max(G, C)))``). A step in which ``theta'`` changes sign is cut at
the stop: the root of the cubic Hermite interpolant of ``theta'`` over the step, then one RK4
step of that length from the step's start, where the static test decides. The stopping rule is
the replay's (:func:`jaxpivot.sim.mujoco_model.settle_rule`): ``|theta'| <= omega_tol`` at two
checks in a row, every ``chunk`` MuJoCo steps of ``dt`` from the hand-over, or the lane's step
budget runs out (then not settled), so a lane stops at the same check, on the same angle, as
MuJoCo's RK4 at ``dt`` (the per-step engine) would stop it; compared in ``tests/test_hinge_ode.py``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np


class HingeLanes(NamedTuple):
    """The hinge of each lane, (N,) each: J kg m^2 (about the hinge), G N m (m g_p r),
    alpha rad (the plane's gravity angle, eq. 1), mu N m s, C N m (friction loss)."""

    J: np.ndarray
    G: np.ndarray
    alpha: np.ndarray
    mu: np.ndarray
    C: np.ndarray

    @classmethod
    def of(cls, params: Sequence, g_p, alpha, C) -> HingeLanes:
        """Lanes of the objects ``params`` (ObjectParams, one a lane) in the plane gravity
        ``g_p`` (m/s^2) at ``alpha`` (rad), friction loss ``C`` (N m), (N,) each."""
        m, r, inertia, mu = (np.array([float(getattr(p, f)) for p in params])
                             for f in ("mass", "r", "inertia", "mu"))  # fmt: skip
        return cls(inertia + m * r**2, m * np.asarray(g_p, float) * r,
                   np.asarray(alpha, float), mu, np.asarray(C, float))  # fmt: skip

    def take(self, idx) -> HingeLanes:
        return HingeLanes(*(a[idx] for a in self))

    def gravity(self, theta) -> np.ndarray:
        """Gravity's torque about the hinge at theta (rad), N m."""
        return self.G * np.sin(theta + self.alpha)

    def acc(self, theta, omega, s) -> np.ndarray:
        """theta'' (rad/s^2) while sliding in direction ``s`` (+-1)."""
        return (self.gravity(theta) - self.mu * omega - self.C * s) / self.J

    def time_scale(self) -> float:
        """The shortest of the lanes' swing time scales, s."""
        with np.errstate(divide="ignore"):
            tau = np.minimum(self.J / self.mu, np.sqrt(self.J / np.maximum(self.G, self.C)))
        return float(np.min(tau)) if len(tau) else math.inf


class TailResult(NamedTuple):
    """Per lane (N,): theta_f rad (where the rule stopped), steps (MuJoCo steps of ``dt``
    from the hand-over), settled (the rule fired before the budget ran out)."""

    theta_f: np.ndarray
    steps: np.ndarray
    settled: np.ndarray


def _rk4(L: HingeLanes, th, om, s, h):
    """One RK4 step of length h (s, scalar or per lane) with the friction's sign s held."""
    a1 = L.acc(th, om, s)
    t2, o2 = th + 0.5 * h * om, om + 0.5 * h * a1
    a2 = L.acc(t2, o2, s)
    t3, o3 = th + 0.5 * h * o2, om + 0.5 * h * a2
    a3 = L.acc(t3, o3, s)
    t4, o4 = th + h * o3, om + h * a3
    a4 = L.acc(t4, o4, s)
    return (th + h / 6.0 * (om + 2.0 * o2 + 2.0 * o3 + o4),
            om + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4), a1)  # fmt: skip


def _stop_fraction(w0, a0, w1, a1, h, s) -> np.ndarray:
    """Where in [0, 1] of the step the cubic Hermite interpolant of theta' (ends w0, w1 rad/s,
    slopes a0, a1 rad/s^2, length h s) reaches 0, by bisection (w0 s > 0 >= w1 s)."""
    lo, hi = np.zeros_like(w0), np.ones_like(w0)
    for _ in range(48):
        u = 0.5 * (lo + hi)
        u2, u3 = u * u, u * u * u
        w = ((2 * u3 - 3 * u2 + 1) * w0 + (u3 - 2 * u2 + u) * h * a0
             + (-2 * u3 + 3 * u2) * w1 + (u3 - u2) * h * a1)  # fmt: skip
        before = w * s > 0.0
        lo, hi = np.where(before, u, lo), np.where(before, hi, u)
    return hi


def _start_or_stick(L: HingeLanes, th) -> np.ndarray:
    """The sliding direction from rest at th: the sign gravity pulls, 0 where friction holds."""
    g = L.gravity(th)
    return np.where(np.abs(g) <= L.C, 0.0, np.sign(g))


def _advance(L: HingeLanes, th, om, s, h):
    """One step of length h (per lane) of the lanes (th, om, s); s = 0: at rest, held."""
    t1, o1, a0 = _rk4(L, th, om, s, h)
    stuck = s == 0.0
    t1, o1 = np.where(stuck, th, t1), np.where(stuck, 0.0, o1)
    cross = ~stuck & (o1 * s <= 0.0)
    if cross.any():
        c = np.flatnonzero(cross)
        Lc, hc = L.take(c), np.broadcast_to(h, th.shape)[c]
        a1 = Lc.acc(t1[c], o1[c], s[c])
        tc = hc * _stop_fraction(om[c], a0[c], o1[c], a1, hc, s[c])
        ts, _, _ = _rk4(Lc, th[c], om[c], s[c], tc)
        sn = _start_or_stick(Lc, ts)
        tr, orr, _ = _rk4(Lc, ts, np.zeros_like(ts), sn, hc - tc)
        held = sn == 0.0
        t1[c], o1[c] = np.where(held, ts, tr), np.where(held, 0.0, orr)
        s = s.copy()
        s[c] = sn
    return t1, o1, s


def settle(lanes: HingeLanes, theta, omega, budget, *, dt: float, chunk: int, omega_tol: float,
           h_max: float = 1e-3) -> TailResult:  # fmt: skip
    """Run the lanes from (theta rad, omega rad/s) (N,) until the stopping rule (module
    docstring) fires or their ``budget`` (N,) of MuJoCo steps of ``dt`` (s) is spent; checks
    every ``chunk`` steps."""
    N = len(lanes.J)
    th, om = np.array(theta, float).reshape(N), np.array(omega, float).reshape(N)
    left = np.array(budget, int).reshape(N)
    s = np.where(om != 0.0, np.sign(om), _start_or_stick(lanes, th))
    span = chunk * dt
    n_sub = max(1, math.ceil(span / min(h_max, 0.1 * lanes.time_scale())))
    out = TailResult(th.copy(), np.zeros(N, int), np.zeros(N, bool))
    idx, calm, L = np.arange(N), np.zeros(N, int), lanes
    done = left <= 0
    while True:
        keep = ~done
        idx, th, om, s, left, calm = (a[keep] for a in (idx, th, om, s, left, calm))
        L = L.take(keep)
        if not len(idx):
            break
        k = np.minimum(left, chunk)
        h = k * dt / n_sub
        for _ in range(n_sub):
            th, om, s = _advance(L, th, om, s, h)
        left = left - k
        out.steps[idx] += k
        calm = np.where(np.abs(om) <= omega_tol, calm + 1, 0)
        done = (calm >= 2) | (left <= 0)
        out.theta_f[idx[done]] = th[done]
        out.settled[idx[done]] = calm[done] >= 2
    return out
