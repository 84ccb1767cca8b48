"""Rollouts per second of the pivot swing, beside two baselines in the same run.

    .venv/bin/python benchmarks/rollout.py            # batches 1, 1k, 10k, 100k
    .venv/bin/python benchmarks/rollout.py --quick    # batches 1, 1k, 10k; smaller baselines

* jaxpivot: ``swing`` (and ``rest_angle`` at the largest batch), compile time (first call) apart,
  then the median of ``--repeats`` warm calls, each ended by ``block_until_ready``.
* scipy: event-based ``solve_ivp`` per case (RK45 at rtol 1e-6, the same method and tolerance
  as jaxpivot's default; the reference's stop / reverse / creep logic), timed on a subset and
  given as a per-rollout rate.
* numpy: a vectorised fixed-step RK4 over all lanes at once (dt = 0.5 ms, 3 s horizon) with
  masks; a step that carries omega through zero is cut at the root of the cubic Hermite
  interpolant, then the static test sticks or reverses the lane; creep is resolved by the same
  phase-plane test as jaxpivot's (the lane snaps to theta*); lanes still moving at the horizon
  keep their last angle. It runs until its slowest lane is done.

Errors: each method's max |theta_f - reference| in rad over a common subset, the reference being
tests/reference.py (LSODA at rtol 1e-12); where the reference creeps (it ends within 1e-7 rad of
theta* or is still creeping at its horizon), the closed-form theta* is the truth. Cases: the
paper's object, theta0 in [-1, 1] rad, omega0 in [-21, 21] rad/s, d in the paper's range,
g_p in [0, 9.81] m/s^2, alpha in (-pi, pi].
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
import jax  # noqa: E402
from reference import PAPER, reference_swing  # noqa: E402

from jaxpivot.pivot.dynamics import rest_angle, swing  # noqa: E402
from jaxpivot.pivot.params import ObjectParams  # noqa: E402

KEYS = ("theta0", "omega0", "d", "g_p", "alpha")


def cases(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """n random conditions (shape (n,) each) for the paper's object."""
    rng = np.random.default_rng(seed)
    u = rng.uniform
    return dict(
        theta0=u(-1.0, 1.0, n), omega0=u(-21.0, 21.0, n), d=u(0.0171, 0.0187, n),
        g_p=u(0.0, 9.81, n), alpha=-u(-np.pi, np.pi, n),
    )  # fmt: skip


def time_jax(fn, args, repeats: int):
    """(compile + first call s, warm median s) of fn(*args), blocking on the result."""
    t = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t
    warm = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        warm.append(time.perf_counter() - t)
    return first, statistics.median(warm)


def scipy_baseline(c: dict[str, np.ndarray], **opts) -> np.ndarray:
    """Event-based solve_ivp, one case at a time (the reference's logic at looser tolerances)."""
    out = np.empty(c["theta0"].size)
    for i in range(out.size):
        out[i] = reference_swing(**PAPER, **{k: float(c[k][i]) for k in KEYS}, **opts).theta_f
    return out


def numpy_rk4(c: dict[str, np.ndarray], dt: float = 5e-4, horizon: float = 3.0) -> np.ndarray:
    """Vectorised fixed-step RK4 with masks and its own stop handling; returns theta_f (rad)."""
    J = PAPER["inertia"] + PAPER["mass"] * PAPER["r"] ** 2
    G = PAPER["mass"] * c["g_p"] * PAPER["r"]
    C = PAPER["sigma_k"] * (PAPER["d0"] - c["d"])
    mu, al = PAPER["mu"], c["alpha"]
    th, om = c["theta0"].astype(float).copy(), c["omega0"].astype(float).copy()
    tau0 = G * np.sin(th + al)
    moving = ~((om == 0) & (np.abs(tau0) <= C))
    s = np.where(om == 0, np.sign(tau0), np.sign(om))
    s[s == 0] = 1.0

    def acc(x, v):
        return (G * np.sin(x + al) - mu * v - C * s) / J

    for _ in range(int(horizon / dt)):
        if not moving.any():
            break
        a1 = acc(th, om)
        k2v = om + 0.5 * dt * a1
        k2a = acc(th + 0.5 * dt * om, k2v)
        k3v = om + 0.5 * dt * k2a
        k3a = acc(th + 0.5 * dt * k2v, k3v)
        k4v = om + dt * k3a
        k4a = acc(th + dt * k3v, k4v)
        nth = th + dt / 6 * (om + 2 * k2v + 2 * k3v + k4v)
        nom = om + dt / 6 * (a1 + 2 * k2a + 2 * k3a + k4a)
        cross = moving & (s * nom <= 0)
        # stop inside the step: root of the cubic Hermite of omega, theta by its integral
        a2 = acc(nth, nom)
        u = np.clip(om / np.where(om != nom, om - nom, 1.0), 0.0, 1.0)
        for _ in range(3):
            u2, u3 = u * u, u * u * u
            h00, h10, h01, h11 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2
            f = h00 * om + h10 * dt * a1 + h01 * nom + h11 * dt * a2
            df = (6 * u2 - 6 * u) * (om - nom) + (3 * u2 - 4 * u + 1) * dt * a1
            df = df + (3 * u2 - 2 * u) * dt * a2
            u = np.clip(u - f / np.where(df != 0, df, 1.0), 0.0, 1.0)
        u2, u3, u4 = u * u, u * u * u, u * u * u * u
        i00, i10 = u4 / 2 - u3 + u, u4 / 4 - 2 * u3 / 3 + u2 / 2  # integrals of the basis
        i01, i11 = -u4 / 2 + u3, u4 / 4 - u3 / 3
        th_stop = th + dt * (i00 * om + i10 * dt * a1 + i01 * nom + i11 * dt * a2)
        th = np.where(cross, th_stop, np.where(moving, nth, th))
        om = np.where(cross, 0.0, np.where(moving, nom, om))
        tau = G * np.sin(th + al)
        stick = cross & (np.abs(tau) <= C)
        s = np.where(cross & ~stick, np.sign(tau), s)
        # creep into theta* (G sin(theta* + alpha) = C s, ahead): the phase-plane test of
        # jaxpivot (below the fast eigen-line of the linearisation there), then snap to it
        asr = np.arcsin(np.clip(C / np.where(G > 0, G, 1.0), 0.0, 1.0))
        base = np.pi - s * asr
        k = (th + al - base) / (2 * np.pi)
        star = base + 2 * np.pi * np.where(s > 0, np.ceil(k), np.floor(k)) - al
        x, v = s * (th - star), s * om
        disc = mu**2 - 4 * J * np.sqrt(np.maximum(G**2 - C**2, 0.0))
        fast = (mu + np.sqrt(np.maximum(disc, 0.0))) / (2 * J)
        creep = moving & (C < G) & (disc > 0) & (v >= 0) & (-x < np.pi - 2 * asr)
        creep &= fast * x + v < 0
        th = np.where(creep, star, th)
        moving &= ~(stick | creep)
    return th


def reference(c: dict[str, np.ndarray]) -> np.ndarray:
    """High-accuracy theta_f (rad); the closed-form theta* where the reference creeps."""
    out = np.empty(c["theta0"].size)
    for i in range(out.size):
        r = reference_swing(**PAPER, **{k: float(c[k][i]) for k in KEYS})
        out[i] = r.theta_star if r.kind == "creep" else r.theta_f
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="batches up to 10k, smaller baselines")
    ap.add_argument("--repeats", type=int, default=5, help="warm calls per batch size")
    ap.add_argument("--subset", type=int, default=200, help="cases for scipy and the error check")
    args = ap.parse_args(argv)
    batches = [1, 1000, 10_000] if args.quick else [1, 1000, 10_000, 100_000]
    subset = min(args.subset, 100) if args.quick else args.subset
    p = ObjectParams.paper()
    load = os.getloadavg()[0]
    print(f"jax {jax.__version__}, {os.cpu_count()} CPU cores, load average {load:.1f}")

    # accuracy on a common subset
    sub = cases(subset, seed=1)
    truth = reference(sub)
    t = time.perf_counter()
    th_scipy = scipy_baseline(sub, method="RK45", rtol=1e-6, atol=1e-8)
    scipy_rate = subset / (time.perf_counter() - t)
    n_np = 2000 if args.quick else 10_000
    big = cases(n_np, seed=2)
    t = time.perf_counter()
    numpy_rk4(big)
    numpy_rate = n_np / (time.perf_counter() - t)
    err = {
        "jaxpivot": np.max(np.abs(np.asarray(swing(p, *(sub[k] for k in KEYS)).theta_f) - truth)),
        "scipy": np.max(np.abs(th_scipy - truth)),
        "numpy": np.max(np.abs(numpy_rk4(sub) - truth)),
    }

    print(f"\nscipy solve_ivp (RK45, rtol 1e-6, events), {subset} cases: {scipy_rate:9.3g} /s")
    print(f"numpy fixed-step RK4 (dt 0.5 ms), {n_np} lanes:           {numpy_rate:9.3g} /s")
    head = ("batch", "compile s", "warm ms", "rollouts/s", "x scipy", "x numpy")
    print("\n{:>8} {:>10} {:>10} {:>12} {:>9} {:>9}".format(*head))
    for n in batches:
        c = cases(n)
        first, warm = time_jax(lambda *a: swing(p, *a).theta_f, [c[k] for k in KEYS], args.repeats)
        rate = n / warm
        row = (n, first, warm * 1e3, rate, rate / scipy_rate, rate / numpy_rate)
        print("{:>8} {:>10.2f} {:>10.3f} {:>12.3g} {:>9.0f} {:>9.1f}".format(*row))
    first, warm = time_jax(lambda *a: rest_angle(p, *a), [c[k] for k in KEYS], args.repeats)
    print(f"{'rest_angle':>8} at {n}: {first:.2f} s first call, {n / warm:.3g} rollouts/s warm")

    print(f"\nmax |theta_f - reference| over {subset} common cases (rad):")
    for k, v in err.items():
        print(f"  {k:9s} {v:.2e}")
    if math.isfinite(err["jaxpivot"]) and err["jaxpivot"] > 1e-5:
        print("WARNING: jaxpivot error above 1e-5 rad")


if __name__ == "__main__":
    main()
