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


# -- the stop: the swing in a moving gripper, computed in the world frame --------------------


def _axis_rotation(axis, angle):
    """3x3 rotation by ``angle`` (rad) about the unit vector ``axis`` (Rodrigues)."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


@dataclass
class BrakingMotion:
    """A gripper braking along a straight world line while turning, all in the world frame.

    Over [0, t_brake] the pivot point's velocity falls linearly from ``v0`` (world, m/s) to 0
    and the gripper turns about the world axis ``axis`` at a rate falling linearly from
    ``omega_g`` (rad/s) to 0: R(t) = Rot(axis, phi(t)) R0, phi = omega_g (t - t^2 / (2 t_brake)).
    R0's columns are the plane's x, y, z axes (z the hinge) in the world. At rest afterwards.
    """

    R0: np.ndarray
    v0: np.ndarray
    axis: np.ndarray
    omega_g: float
    t_brake: float
    g_world: np.ndarray = None

    def __post_init__(self):
        if self.g_world is None:
            self.g_world = np.array([0.0, 0.0, -9.81])
        self.axis = np.asarray(self.axis, float) / np.linalg.norm(self.axis)

    def state(self, t):
        """(R, a_P, Omega, Omega') in the world at time t (s); at t_brake the left limits."""
        T = self.t_brake
        if t > T:
            return _axis_rotation(self.axis, self.omega_g * T / 2) @ self.R0, np.zeros(3), \
                np.zeros(3), np.zeros(3)
        tt = max(t, 0.0)
        R = _axis_rotation(self.axis, self.omega_g * (tt - tt * tt / (2 * T))) @ self.R0
        return R, -self.v0 / T, self.axis * self.omega_g * (1 - tt / T), \
            -self.axis * self.omega_g / T

    def table(self, K):
        """The forcing table sampled at K points over [0, t_brake] (plane coordinates), as a
        dict of Forcing's fields; the last sample holds the left limits at t_brake."""
        rows = []
        for t in np.linspace(0.0, self.t_brake, K):
            R, a, W, Wd = self.state(t)
            g, ap, w, wd = R.T @ self.g_world, R.T @ a, R.T @ W, R.T @ Wd
            rows.append(np.concatenate([g[:2], ap[:2], w[:2], wd[2:]]))
        rows = np.array(rows)
        return dict(t0=0.0, dt=self.t_brake / (K - 1), gravity=rows[:, :2], accel=rows[:, 2:4],
                    omega=rows[:, 4:6], omega_dot=rows[:, 6])


def _hinge_torque(motion, obj, theta, omega, t):
    """J theta'' without friction (N m), from Newton for the centre of mass in the world frame
    plus I (theta'' + z . Omega') for the body's own spin (isotropic I): the COM is at
    x_c = P + R rho, rho = r (cos, sin, 0), so x_c'' = a_P + R'' rho + 2 R' rho' + R rho'' with
    R' = [W] R, R'' = ([W'] + [W]^2) R; the tangent t = R (-sin, cos, 0) carries theta''."""
    R, a, W, Wd = motion.state(t)
    m, r, I = obj["mass"], obj["r"], obj["inertia"]
    c, s = math.cos(theta), math.sin(theta)
    rho = r * np.array([c, s, 0.0])
    rho_dot = r * omega * np.array([-s, c, 0.0])
    tang = R @ np.array([-s, c, 0.0])
    Rd = _skew(W) @ R
    Rdd = (_skew(Wd) + _skew(W) @ _skew(W)) @ R
    pseudo = a + Rdd @ rho + 2.0 * Rd @ rho_dot  # x_c'' without R rho''
    spin = float((R @ np.array([0.0, 0.0, 1.0])) @ Wd)
    return m * r * float((motion.g_world - pseudo) @ tang) - I * spin


def reference_stop(obj, motion: BrakingMotion, *, theta0, d, t_release, rtol=1e-12,
                   atol=1e-13, max_events=100):  # fmt: skip
    """The object released at t_release (s) at rest relative to the gripper at theta0 (rad):
    event-based solve_ivp (stops theta' = 0 and breakaways |T| = Cthr located by events) up to
    the end of braking, then ``reference_swing`` in the final field. Returns (theta_f, info):
    info has the state at the end of braking, the largest slip, the event kinds ("stick",
    "reverse", "breakaway") and times (s) during braking, and the final swing's kind."""
    J = obj["inertia"] + obj["mass"] * obj["r"] ** 2
    C = obj["sigma_k"] * (obj["d0"] - d)
    Cs = obj.get("sigma_k_static") or obj["sigma_k"]
    Cthr = max(C, Cs * (obj["d0"] - d))
    T_end, mu = motion.t_brake, obj["mu"]
    theta, omega, t = float(theta0), 0.0, float(t_release)
    events, slip, kinds, times = 0, 0.0, [], []
    while t < T_end and events < max_events:
        tau = _hinge_torque(motion, obj, theta, 0.0, t) if omega == 0.0 else None
        if omega == 0.0 and abs(tau) <= Cthr:  # stuck: wait for the breakaway
            def brk(tt, y, th=theta):
                return abs(_hinge_torque(motion, obj, th, 0.0, tt)) - Cthr

            brk.terminal = True
            sol = solve_ivp(lambda tt, y: [0.0], (t, T_end), [0.0], events=brk,
                            max_step=T_end / 400, rtol=rtol, atol=atol)  # fmt: skip
            if not sol.t_events[0].size:
                t = T_end
                break
            t = float(sol.t_events[0][0])
            tau = _hinge_torque(motion, obj, theta, 0.0, t)
            events += 1
            kinds.append("breakaway")
            times.append(t)
        s = math.copysign(1.0, omega if omega != 0.0 else tau)
        if omega == 0.0:  # from rest: a nudge of 1e-12 rad/s, so the stop event cannot fire
            omega = s * 1e-12  # at the start point itself

        def rhs(tt, y, s=s):
            return (y[1], (_hinge_torque(motion, obj, y[0], y[1], tt) - mu * y[1] - C * s) / J)

        def stop(tt, y):
            return y[1]

        stop.terminal, stop.direction = True, -s
        sol = solve_ivp(rhs, (t, T_end), (theta, omega), method="DOP853", rtol=rtol, atol=atol,
                        events=stop, dense_output=True)  # fmt: skip
        ts = np.linspace(sol.t[0], sol.t[-1], 200)
        slip = max(slip, float(np.max(np.abs(sol.sol(ts)[0] - theta0))))
        if sol.t_events[0].size:
            t, theta, omega = float(sol.t_events[0][0]), float(sol.y_events[0][0][0]), 0.0
            events += 1
            tau = _hinge_torque(motion, obj, theta, 0.0, t)
            kinds.append("stick" if abs(tau) <= Cthr else "reverse")
            times.append(t)
        else:
            t, theta, omega = T_end, float(sol.y[0, -1]), float(sol.y[1, -1])
    R = motion.state(T_end)[0]
    g = R.T @ motion.g_world
    g_p, alpha = math.hypot(g[0], g[1]), math.pi - math.atan2(g[1], g[0])
    keys = ("inertia", "mass", "r", "d0", "mu", "sigma_k", "sigma_k_static")
    tail = reference_swing(**{k: obj.get(k) for k in keys}, theta0=theta, omega0=omega, d=d,
                           g_p=g_p, alpha=alpha)  # fmt: skip
    info = dict(theta_rest=theta, omega_rest=omega, events=events, slip=slip, tail=tail.kind,
                g_p=g_p, alpha=alpha, kinds=kinds, times=times)
    return tail.theta_f, info
