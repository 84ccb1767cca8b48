"""Benchmark: timing law (jaxpivot.timing.law.time_path) against TOPP-RA on Baxter paths.

Run:  .venv/bin/python benchmarks/timing.py [--paths 4] [--repeats 7] [--spline-only]

Problems: a few random planner-like joint paths of the Baxter right arm (5-10 waypoints drawn
around the neutral pose, within the joint limits; not collision-checked), the robot file's
velocity/acceleration limits, rest at the start and a gripper end speed of half the path's
``max_end_speed``. Each problem is solved on the same grid (spline knots included) by

* ours, ``solver="passes"`` (default): the whole ``time_path`` call (spline, feasibility and
  max_end_speed, solve, sampling, dense check);
* ours, ``solver="casadi"``: the same with the CasADi/HiGHS LP (built once per grid size; the
  build is done in the warm-up and not timed);
* TOPP-RA (``toppra``, seidel solver): constraint set-up + ``compute_parameterization`` with
  ``sd_end`` equal to ours, on a ``SplineInterpolator`` with the same knots, waypoints and
  not-a-knot ends (the same path), gridpoints = our grid. No output trajectory is built.

Times are medians over ``--repeats`` calls per problem (half as many at N > 500 and for the LP),
then the median over problems; ratio = ours / TOPP-RA. dT = (T − T_toppra) / T_toppra, the
worst over the problems: "ours" with the default dense-check refinement, "raw" with
``refine=0`` (the same discretised problem as TOPP-RA), "casadi" the LP optimum.

A first table compares the joint spline's construction (issue 12): ``JointSpline`` now takes
its coefficients from ``scipy.interpolate.CubicSpline(bc_type="not-a-knot")``; the hand-written
tridiagonal (Thomas) solve it replaced is kept below, in this script only, as the baseline
(``_old_coeffs``, ``_old_derivatives``). Build = the coefficients from K chord-length knots and
waypoints of 7 joints (old solve vs ``CubicSpline`` + conversion to power form); evaluation =
q, q', q'' at 10 points per grid interval of a 500-point grid (the dense check), by the old
Horner pass vs ``JointSpline.derivatives`` now (scipy's ``PPoly``, nu = 0, 1, 2); max
|difference| old - now over q, q', q'' at those points.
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
    rng = np.random.default_rng(seed)
    paths = []
    for _ in range(n_paths):
        k = int(rng.integers(5, 11))
        wp = robot.neutral + rng.uniform(-0.7, 0.7, size=(k, robot.nq))
        paths.append(np.clip(wp, robot.lower + 0.05, robot.upper - 0.05))
    return paths


def median_time(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def toppra_solver(robot, traj, b_end):
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    path = toppra.SplineInterpolator(traj.path.knots, traj.path.waypoints, bc_type="not-a-knot")
    v = np.asarray(robot.velocity_limits)
    a = np.asarray(robot.acceleration_limits)
    grid = np.asarray(traj.s_grid)

    def solve():
        cons = [constraint.JointVelocityConstraint(np.stack([-v, v], axis=1)),
                constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1))]
        inst = algo.TOPPRA(cons, path, gridpoints=grid, solver_wrapper="seidel")
        return inst.compute_parameterization(0.0, float(np.sqrt(b_end)))

    def duration():
        sd = solve()[1]
        return float(np.sum(2.0 * np.diff(grid) / (sd[:-1] + sd[1:])))

    return solve, duration


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--grids", type=int, nargs="+", default=[100, 500, 2000])
    ap.add_argument("--spline-only", action="store_true", help="only the spline comparison")
    args = ap.parse_args()
    logging.getLogger("toppra").setLevel(logging.ERROR)

    from jaxpivot.arm.robot import load_robot
    from jaxpivot.timing.law import time_path

    robot = load_robot("baxter")
    spline_table(robot, args.repeats)
    if args.spline_only:
        return
    paths = make_paths(robot, args.paths)
    print(f"Baxter right arm, {len(paths)} paths ({[len(p) for p in paths]} waypoints), "
          f"end speed = 0.5 x max_end_speed, median of {args.repeats} calls")
    head = (f"{'N':>5} {'ours ms':>8} {'TOPP-RA ms':>10} {'ratio':>6} {'casadi ms':>9} "
            f"{'dT ours':>8} {'dT raw':>8} {'dT casadi':>9} {'refined':>7} {'feasible':>8}")
    print(head)
    print("-" * len(head))
    for n_grid in args.grids:
        reps = args.repeats if n_grid <= 500 else max(3, args.repeats // 2)
        rows = []
        for wp in paths:
            ref = time_path(robot, wp, 0.0, n_grid=n_grid)
            speed = 0.5 * ref.max_end_speed
            ours = time_path(robot, wp, speed, n_grid=n_grid)
            raw = time_path(robot, wp, speed, n_grid=n_grid, refine=0)
            lp = time_path(robot, wp, speed, n_grid=n_grid, solver="casadi")
            gain = np.linalg.norm(ours.end_velocity) / np.sqrt(ours.b[-1])
            solve, duration = toppra_solver(robot, ours, (speed / gain) ** 2)

            def run_ours(wp=wp, s=speed, n_grid=n_grid):
                return time_path(robot, wp, s, n_grid=n_grid)

            def run_lp(wp=wp, s=speed, n_grid=n_grid):
                return time_path(robot, wp, s, n_grid=n_grid, solver="casadi")

            t_ours = median_time(run_ours, reps)
            t_lp = median_time(run_lp, max(3, reps // 2))
            t_top = median_time(solve, reps)
            d_top = duration()
            rows.append((t_ours, t_top, t_lp, (ours.duration - d_top) / d_top,
                         (raw.duration - d_top) / d_top, (lp.duration - d_top) / d_top,
                         "tightened" in ours.message, ours.feasible and lp.feasible))
        r = np.array(rows, dtype=float)
        med = np.median(r, axis=0)

        def worst(col, r=r):
            return r[np.argmax(np.abs(r[:, col])), col]

        print(f"{n_grid:>5} {1e3 * med[0]:>8.2f} {1e3 * med[1]:>10.2f} {med[0] / med[1]:>6.2f} "
              f"{1e3 * med[2]:>9.2f} {worst(3):>+8.1e} {worst(4):>+8.1e} {worst(5):>+9.1e} "
              f"{int(r[:, 6].sum())}/{len(rows):<5} {int(r[:, 7].sum())}/{len(rows):<6}")
    print("dT = (T - T_toppra) / T_toppra, worst over the paths; 'raw' = refine=0 (the same "
          "discretised problem as TOPP-RA); 'refined' = paths where the dense check tightened "
          "limits.")


if __name__ == "__main__":
    main()
