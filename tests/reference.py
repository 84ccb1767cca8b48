"""Independent high-accuracy reference for the pivot swing (scipy ``solve_ivp``, no JAX).

Written from the equations, not from ``jaxpivot.pivot.dynamics``: with J = I + m r^2, G = m g_p r,
C = sigma_k (d0 - d) and C_s = sigma_k_static (d0 - d),

* sliding in direction s = sgn(theta'):  J theta'' = G sin(theta + alpha) - mu theta' - C s
* a stop (theta' = 0, found by an event) sticks if |G sin(theta + alpha)| <= max(C_s, C);
  otherwise the object restarts in the direction of the gravity torque.
* creep: the object slides towards theta*, the angle ahead where G sin(theta* + alpha) = C s,
  and may never stop. The reference ends the phase when it comes within ``near`` rad of theta*
  with |theta'| sqrt(J / K) <= near as well (K = sqrt(G^2 - C^2), the stiffness there, so the
  linearised motion cannot move more than ~``near`` further; an event) or at ``horizon`` s,
  and reports the angle there (kind "creep"); compare ``abs(theta_f - theta_star)`` to see how
  far from theta* it still was.

Angles in rad, velocities in rad/s, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp


@dataclass
class RefResult:
    theta_f: float  # rad, angle at the stop (or at the horizon while creeping)
    kind: str  # "static" (never moved), "stick", "creep", "not_held"
    t_end: float  # s
    theta_star: float  # rad, creep target of the last sliding phase (nan if none exists)
    energy_ok: bool  # E = J w^2 / 2 + G cos(theta + alpha) never rose while sliding
    n_stops: int  # stops with a reversal


def creep_target(theta, s, G, C, alpha):
    """theta* ahead of theta in direction s (nan if C >= G): G sin(theta* + alpha) = C s."""
    if G <= 0 or C >= G:
        return math.nan
    base = math.pi - s * math.asin(C / G)
    k = (theta + alpha - base) / (2 * math.pi)
    k = math.ceil(k) if s > 0 else math.floor(k)
    return base + 2 * math.pi * k - alpha


def reference_swing(
    *, inertia, mass, r, d0, mu, sigma_k, sigma_k_static=None, transmission=1.0,
    theta0, omega0, d, g_p, alpha,
    rtol=1e-12, atol=1e-13, horizon=30.0, near=1e-7, max_stops=200, method="LSODA",
) -> RefResult:  # fmt: skip
    """One swing to rest, event-based (LSODA by default). All arguments are floats in SI units."""
    if d >= d0:
        return RefResult(math.nan, "not_held", 0.0, math.nan, True, 0)
    J = inertia + mass * r * r
    G = mass * g_p * r
    if G < 0:
        G, alpha = -G, alpha + math.pi
    C = sigma_k * (d0 - d)
    Cs = (sigma_k if sigma_k_static is None else sigma_k_static) * (d0 - d)
    Cthr = max(C, Cs)
    theta, omega, t = float(theta0), float(omega0) * transmission, 0.0
    if omega == 0.0:
        tau = G * math.sin(theta + alpha)
        if abs(tau) <= Cthr:
            return RefResult(theta, "static", 0.0, math.nan, True, 0)
        s = 1.0 if tau > 0 else -1.0
    else:
        s = 1.0 if omega > 0 else -1.0
    energy_ok = True
    e_scale = G + C + 0.5 * J * omega * omega  # J
    # sqrt(J / K), K = sqrt(G^2 - C^2) the stiffness at theta*: |omega| sqrt(J / K) bounds the
    # further excursion of the linearised motion about theta* (damping only shrinks it)
    w_scale = math.sqrt(J / math.sqrt(G * G - C * C)) if C < G else 0.0
    sin = math.sin
    for n in range(max_stops):

        def rhs(_t, y, s=s):
            return (y[1], (G * sin(y[0] + alpha) - mu * y[1] - C * s) / J)

        def stop(_t, y):
            return y[1]

        star = creep_target(theta, s, G, C, alpha)

        def arrive(_t, y, star=star):  # within `near` rad of theta*, kinetic energy to match
            return max(abs(star - y[0]), abs(y[1]) * w_scale) - near

        stop.terminal = arrive.terminal = True
        stop.direction = -s
        events = [stop] if math.isnan(star) else [stop, arrive]
        sol = solve_ivp(
            rhs, (t, t + horizon), (theta, omega), method=method, rtol=rtol, atol=atol,
            events=events, dense_output=True,
        )  # fmt: skip
        # energy along the dense output of this sliding phase
        ts = np.linspace(sol.t[0], sol.t[-1], 400)
        y = sol.sol(ts)
        E = 0.5 * J * y[1] ** 2 + G * np.cos(y[0] + alpha)
        energy_ok &= bool(np.all(np.diff(E) <= 1e-10 * e_scale))
        if sol.status == 1 and sol.t_events[0].size:  # stopped: theta' = 0
            t = float(sol.t_events[0][0])
            theta = float(sol.y_events[0][0][0])
            omega = 0.0
            tau = G * math.sin(theta + alpha)
            # relative slack: a creep that reaches theta* numerically stops with |tau| = C
            if abs(tau) <= Cthr * (1 + 1e-9):
                return RefResult(theta, "stick", t, star, energy_ok, n)
            s = 1.0 if tau > 0 else -1.0
            continue
        return RefResult(float(sol.y[0, -1]), "creep", float(sol.t[-1]), star, energy_ok, n)
    raise RuntimeError("reference: too many stops")


def closed_form_no_gravity(J, mu, C, omega0):
    """g_p = 0: (stop time in s, travel in rad, signed like omega0)."""
    w = abs(omega0)
    t_stop = (J / mu) * math.log1p(mu * w / C)
    travel = (J / mu) * (w - (C / mu) * math.log1p(mu * w / C))
    return t_stop, math.copysign(travel, omega0)


PAPER = dict(inertia=0.000057248, mass=0.024, r=0.084, d0=0.0189, mu=0.00568, sigma_k=11.976)


def random_cases(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """n random swings (arrays of shape (n,)) covering stick, creep, reversals and weak grips.

    The paper's object with mu and sigma_k varied (x0.3..3), finger distances over the
    paper's range and up to 0.05 mm below d0, g_p in [0, 9.81], alpha in (-pi, pi],
    omega0 in [-21, 21] (a tenth exactly 0), theta0 in [-pi, pi]; a quarter of the cases have
    sigma_k_static != sigma_k and a quarter transmission != 1.
    """
    u = rng.uniform
    out = {k: np.full(n, v) for k, v in PAPER.items()}
    out["mu"] = PAPER["mu"] * np.exp(u(np.log(0.3), np.log(3.0), n))
    out["sigma_k"] = PAPER["sigma_k"] * np.exp(u(np.log(0.3), np.log(3.0), n))
    static = rng.random(n) < 0.25
    out["sigma_k_static"] = np.where(static, out["sigma_k"] * u(0.5, 2.0, n), out["sigma_k"])
    out["transmission"] = np.where(rng.random(n) < 0.25, u(0.5, 1.2, n), 1.0)
    weak = rng.random(n) < 0.2
    out["d"] = np.where(weak, PAPER["d0"] - u(1e-6, 5e-5, n), u(0.0171, 0.0187, n))
    out["g_p"] = u(0.0, 9.81, n)
    out["alpha"] = -u(-np.pi, np.pi, n)  # in (-pi, pi]
    out["omega0"] = np.where(rng.random(n) < 0.1, 0.0, u(-21.0, 21.0, n))
    out["theta0"] = u(-np.pi, np.pi, n)
    return out
