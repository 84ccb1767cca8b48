"""Benchmark: timing law (jaxpivot.timing.law.time_path) against TOPP-RA and the continuous optimum.

Run:  .venv/bin/python benchmarks/timing.py [--repeats 7] [--spline-only] [--n-grid 500]

Problems (Baxter right arm, the robot file's velocity/acceleration limits, rest at the start, a
gripper end speed of half the path's ``max_end_speed``):

* 4 "random" paths: 5-10 waypoints drawn around the neutral pose, within the joint limits;
* 2 "rrt" paths: 40-waypoint random walks of 0.12 rad steps (planner-like, curvy);
* 2 "sharp" paths: 7 waypoints with two 2 %-long segments at a corner (curvature in one place).

Columns, per path, all in the same run:

* ``T_ref``: the continuous optimum, estimated by TOPP-RA (seidel) on the same spline at
  N = 8000 and 16000 (knots included) and Richardson-extrapolated for O(1/N):
  T_ref = 2 T_16000 − T_8000;
* TOPP-RA at N = 500 (on our grid): duration gap to T_ref and its dense excess (our dense check,
  10 points per interval: the largest relative excess of the joint velocity/acceleration limits);
* ``time_path`` at its defaults: gap to T_ref, dense excess, grid points after refinement,
  median time per call (ms; the whole call: spline, feasibility, solve, refinement, repair,
  sampling) and its ratio to TOPP-RA N = 500's (constraint set-up + compute_parameterization);
* with ``torque_limits="urdf"``: the duration ratio to the call without, the largest motor
  torque ratio |τ_m| / effort limit on a dense RNEA check (2000 samples,
  ``trajectory_torques``), the time per call, and that of a rest-to-rest call at n_grid = 300
  with torque limits (what the stop issue calls per pivot segment).

A first table compares the joint spline's construction (issue 12): the coefficients of
``scipy.interpolate.CubicSpline(bc_type="not-a-knot")`` against the hand-written tridiagonal
(Thomas) solve used before issue 12, kept below in this script only as the baseline; the last
column is ``JointSpline.from_waypoints`` (its own solve again since issue 29, without scipy;
``_old_coeffs``, ``_old_derivatives``). Build = the coefficients from K chord-length knots and
waypoints of 7 joints; evaluation = q, q', q'' at 10 points per grid interval of a 500-point
grid (the dense check).
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np


def _old_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The hand-written not-a-knot knot slopes jaxpivot used before issue 12 (baseline only)."""
    K = x.shape[0]
    h = np.diff(x)
    delta = np.diff(y, axis=0) / h[:, None]
    if K == 2:
        return np.repeat(delta, 2, axis=0)
    if K == 3:
        A = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [h[1], 2.0 * (h[0] + h[1]), h[0]]])
        rhs = np.stack([2.0 * delta[0], 2.0 * delta[1],
                        3.0 * (h[1] * delta[0] + h[0] * delta[1])])
        return np.linalg.solve(A, rhs)
    lo, di, up, r = np.zeros(K), np.zeros(K), np.zeros(K), np.zeros_like(y)
    lo[1:-1], di[1:-1], up[1:-1] = h[1:], 2.0 * (h[:-1] + h[1:]), h[:-1]
    r[1:-1] = 3.0 * (h[1:, None] * delta[:-1] + h[:-1, None] * delta[1:])

    def end_row(h0, h1, d0, d1):
        r1 = 3.0 * (h1 * d0 + h0 * d1)
        return h1, h0 + h1, (2.0 * (h1**2 * d0 - h0**2 * d1) + h0 * r1) / (h0 + h1)

    di[0], up[0], r[0] = end_row(h[0], h[1], delta[0], delta[1])
    di[-1], lo[-1], r[-1] = end_row(h[-1], h[-2], delta[-1], delta[-2])
    c, d = np.zeros(K), np.zeros_like(y)
    c[0], d[0] = up[0] / di[0], r[0] / di[0]
    for i in range(1, K):
        m = di[i] - lo[i] * c[i - 1]
        c[i] = up[i] / m
        d[i] = (r[i] - lo[i] * d[i - 1]) / m
    k = np.empty_like(y)
    k[-1] = d[-1]
    for i in range(K - 2, -1, -1):
        k[i] = d[i] - c[i] * k[i + 1]
    return k


def _old_coeffs(x: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Power-form coefficients (K-1, 4, n) from the old hand-written solve (baseline only)."""
    k = _old_slopes(x, q)
    h = np.diff(x)[:, None]
    dlt = np.diff(q, axis=0) / h
    c2 = (3.0 * dlt - 2.0 * k[:-1] - k[1:]) / h
    c3 = (k[:-1] + k[1:] - 2.0 * dlt) / h**2
    return np.stack([q[:-1], k[:-1], c2, c3], axis=1)


def _old_derivatives(knots, coeffs, s):
    """The hand-written Horner evaluation of q, q', q'' used before issue 12 (baseline only)."""
    idx = np.clip(np.searchsorted(knots, s, side="right") - 1, 0, knots.shape[0] - 2)
    u = (s - knots[idx])[:, None]
    c = coeffs[idx]
    c0, c1, c2, c3 = c[:, 0], c[:, 1], c[:, 2], c[:, 3]
    return (c0 + u * (c1 + u * (c2 + u * c3)), c1 + u * (2.0 * c2 + 3.0 * u * c3),
            2.0 * c2 + 6.0 * u * c3)


def _scipy_coeffs(x: np.ndarray, q: np.ndarray) -> np.ndarray:
    """What ``JointSpline.from_waypoints`` now does for the coefficients (scipy, power form)."""
    from scipy.interpolate import CubicSpline

    pp = CubicSpline(x, q, axis=0, bc_type="not-a-knot")
    return np.ascontiguousarray(np.moveaxis(pp.c[::-1], 0, 1))


def spline_table(robot, repeats: int) -> None:
    """Old hand-written spline vs scipy's CubicSpline: build, evaluation, max difference."""
    from jaxpivot.timing.spline import JointSpline

    rng = np.random.default_rng(3)
    print("joint spline (7 joints): hand-written solve (before issue 12) vs scipy CubicSpline")
    head = (f"{'K':>5} {'build old us':>12} {'build now us':>12} {'ratio':>6} "
            f"{'eval old ms':>11} {'eval now ms':>11} {'ratio':>6} {'max |diff|':>10} "
            f"{'from_waypoints us':>17}")
    print(head)
    print("-" * len(head))
    s = np.linspace(0.0, 1.0, 10 * 499 + 1)
    for K in (8, 100, 1000):
        wp = robot.neutral + np.cumsum(rng.uniform(-0.05, 0.05, (K, robot.nq)), axis=0)
        spl = JointSpline.from_waypoints(wp)
        x, q = spl.knots, spl.waypoints
        old_c = _old_coeffs(x, q)
        reps = 20 * repeats
        t_old = median_time(lambda x=x, q=q: _old_coeffs(x, q), reps)
        t_new = median_time(lambda x=x, q=q: _scipy_coeffs(x, q), reps)
        t_all = median_time(lambda wp=wp: JointSpline.from_waypoints(wp), reps)
        t_eo = median_time(lambda x=x, c=old_c: _old_derivatives(x, c, s), repeats)
        t_en = median_time(lambda spl=spl: spl.derivatives(s), repeats)
        diff = max(float(np.max(np.abs(a - b))) for a, b in
                   zip(_old_derivatives(x, old_c, s), spl.derivatives(s), strict=True))
        print(f"{K:>5} {1e6 * t_old:>12.1f} {1e6 * t_new:>12.1f} {t_new / t_old:>6.2f} "
              f"{1e3 * t_eo:>11.3f} {1e3 * t_en:>11.3f} {t_en / t_eo:>6.2f} {diff:>10.1e} "
              f"{1e6 * t_all:>17.1f}")
    print("ratio = now / old; old = the hand-written solve and Horner pass kept in this script; "
          "from_waypoints = the whole constructor now (de-duplication included).\n")


def make_paths(robot, n_paths: int, seed: int = 0) -> list[np.ndarray]:
    """Random paths: 5-10 waypoints around the neutral pose, within the joint limits."""
    rng = np.random.default_rng(seed)
    paths = []
    for _ in range(n_paths):
        k = int(rng.integers(5, 11))
        wp = robot.neutral + rng.uniform(-0.7, 0.7, size=(k, robot.nq))
        paths.append(np.clip(wp, robot.lower + 0.05, robot.upper - 0.05))
    return paths


def rrt_path(robot, seed: int, k: int = 40, step: float = 0.12) -> np.ndarray:
    """A planner-like path: a k-waypoint random walk of ``step`` rad with a drifting direction."""
    rng = np.random.default_rng(seed)
    wp = [robot.neutral.copy()]
    d = rng.normal(size=robot.nq)
    for _ in range(k - 1):
        d = d / np.linalg.norm(d) + 0.8 * rng.normal(size=robot.nq)
        d /= np.linalg.norm(d)
        wp.append(np.clip(wp[-1] + step * d, robot.lower + 0.05, robot.upper - 0.05))
    return np.array(wp)


def sharp_path(robot, seed: int) -> np.ndarray:
    """Two straight legs a→b→c with short (2 %) segments at the corner b."""
    rng = np.random.default_rng(seed)
    a = robot.neutral + rng.uniform(-0.5, 0.5, robot.nq)
    b = a + rng.uniform(-0.6, 0.6, robot.nq)
    c = b + rng.uniform(-0.6, 0.6, robot.nq)
    wp = np.array([a, a + 0.5 * (b - a), b - 0.02 * (b - a), b, b + 0.02 * (c - b),
                   b + 0.5 * (c - b), c])
    return np.clip(wp, robot.lower + 0.05, robot.upper - 0.05)


def median_time(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def toppra_solver(robot, spl, grid, sd_end):
    """TOPP-RA (seidel) on the spline ``spl`` and ``grid``: (solve(), duration, b)."""
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    path = toppra.SplineInterpolator(spl.knots, spl.waypoints, bc_type="not-a-knot")
    v = np.asarray(robot.velocity_limits)
    a = np.asarray(robot.acceleration_limits)

    def solve():
        cons = [constraint.JointVelocityConstraint(np.stack([-v, v], axis=1)),
                constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1))]
        inst = algo.TOPPRA(cons, path, gridpoints=grid, solver_wrapper="seidel")
        return inst.compute_parameterization(0.0, float(sd_end))

    sd = solve()[1]
    return solve, float(np.sum(2.0 * np.diff(grid) / (sd[:-1] + sd[1:]))), sd**2


def continuous_reference(robot, spl, sd_end) -> float:
    """T_ref = 2 T(16000) − T(8000), TOPP-RA on grids with the knots (O(1/N) Richardson)."""
    from jaxpivot.timing.topp import make_grid

    t8, t16 = (toppra_solver(robot, spl, make_grid(spl.knots, n), sd_end)[1]
               for n in (8000, 16000))
    return 2.0 * t16 - t8


def dense_excess(robot, spl, grid, b) -> float:
    """Largest relative excess of the joint velocity/acceleration limits (10 points/interval)."""
    from jaxpivot.timing.dense import Limits, dense_check

    lim = Limits(np.asarray(robot.velocity_limits), np.asarray(robot.acceleration_limits),
                 np.asarray(robot.lower), np.asarray(robot.upper))
    ex = dense_check(robot, spl, grid, b, lim, 10).excess
    return max(0.0, float(ex["velocity"].max()), float(ex["acceleration"].max()))


def path_row(robot, kind, wp, n_grid, repeats):
    """One table row: (kind, waypoints, T_ref, TOPP-RA gap/excess, ours gap/excess/N/ms/ratio,
    torque duration ratio and max torque ratio)."""
    from jaxpivot.timing.law import time_path
    from jaxpivot.timing.topp import make_grid
    from jaxpivot.timing.torque import trajectory_torques

    speed = 0.5 * time_path(robot, wp, 0.0, n_grid=n_grid).max_end_speed
    ours = time_path(robot, wp, speed, n_grid=n_grid)
    spl = ours.path
    sd_end = speed / (np.linalg.norm(ours.end_velocity) / np.sqrt(ours.b[-1]))
    ref = continuous_reference(robot, spl, sd_end)
    grid = make_grid(spl.knots, n_grid)
    solve, d_top, b_top = toppra_solver(robot, spl, grid, sd_end)
    t_ours = median_time(lambda: time_path(robot, wp, speed, n_grid=n_grid), repeats)
    t_top = median_time(solve, repeats)
    torq = time_path(robot, wp, speed, n_grid=n_grid, torque_limits="urdf")
    tau = trajectory_torques(robot, torq).max_ratio if torq.feasible else float("nan")
    t_tau = median_time(lambda: time_path(robot, wp, speed, n_grid=n_grid,
                                          torque_limits="urdf"), repeats)
    t_stop = median_time(lambda: time_path(robot, wp, 0.0, n_grid=300, torque_limits="urdf"),
                         repeats)
    return (kind, len(wp), ref, d_top / ref - 1.0, dense_excess(robot, spl, grid, b_top),
            ours.duration / ref - 1.0, max(ours.violations.values()), ours.n_grid,
            1e3 * t_ours, t_ours / t_top, torq.duration / ours.duration, tau, 1e3 * t_tau,
            1e3 * t_stop, ours.feasible and torq.feasible)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--n-grid", type=int, default=500)
    ap.add_argument("--spline-only", action="store_true", help="only the spline comparison")
    args = ap.parse_args()
    logging.getLogger("toppra").setLevel(logging.ERROR)

    from jaxpivot.arm.robot import load_robot

    robot = load_robot("baxter")
    spline_table(robot, args.repeats)
    if args.spline_only:
        return
    paths = ([("random", p) for p in make_paths(robot, 4)]
             + [("rrt", rrt_path(robot, s)) for s in (1, 2)]
             + [("sharp", sharp_path(robot, s)) for s in (3, 4)])
    print(f"Baxter right arm, end speed = 0.5 x max_end_speed, n_grid = {args.n_grid}, "
          f"median of {args.repeats} calls")
    head = (f"{'path':>6} {'K':>3} {'T_ref s':>8} {'TOPPRA dT':>9} {'excess':>7} "
            f"{'ours dT':>8} {'excess':>7} {'N':>5} {'ms':>6} {'ratio':>5} "
            f"{'T_tau/T':>7} {'tau/lim':>7} {'tau ms':>6} {'stop ms':>7} {'ok':>3}")
    print(head)
    print("-" * len(head))
    rows = []
    for kind, wp in paths:
        r = path_row(robot, kind, wp, args.n_grid, args.repeats)
        rows.append(r)
        print(f"{r[0]:>6} {r[1]:>3} {r[2]:>8.4f} {100 * r[3]:>+8.2f}% {100 * r[4]:>6.2f}% "
              f"{100 * r[5]:>+7.2f}% {100 * r[6]:>6.2f}% {r[7]:>5} {r[8]:>6.2f} {r[9]:>5.2f} "
              f"{r[10]:>7.4f} {r[11]:>7.3f} {r[12]:>6.2f} {r[13]:>7.2f} "
              f"{'yes' if r[14] else 'NO':>3}", flush=True)
    arr = np.array([r[3:12] for r in rows], dtype=float)
    print(f"worst: TOPP-RA dT {100 * arr[:, 0].max():+.2f}%, excess {100 * arr[:, 1].max():.2f}%;"
          f" ours dT {100 * arr[:, 2].max():+.2f}%, excess {100 * arr[:, 3].max():.2f}%, "
          f"median ratio {np.median(arr[:, 6]):.2f} (max {arr[:, 6].max():.2f})")
    print("dT = T / T_ref - 1; excess = largest relative limit excess on the dense check; "
          "ratio = ours ms / TOPP-RA N=500 ms on the same path; T_tau/T = duration with "
          "torque_limits='urdf' over without; tau/lim = largest |motor torque| / effort limit; "
          "tau ms = the call with torque limits; stop ms = rest to rest, n_grid = 300, torque "
          "limits (the stop issue's call).")


if __name__ == "__main__":
    main()
