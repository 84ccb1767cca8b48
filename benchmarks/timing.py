"""Benchmark: timing law (jaxpivot.timing.law.time_path) against TOPP-RA on Baxter paths.

Run:  .venv/bin/python benchmarks/timing.py [--paths 4] [--repeats 7]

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
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np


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
    args = ap.parse_args()
    logging.getLogger("toppra").setLevel(logging.ERROR)

    from jaxpivot.arm.robot import load_robot
    from jaxpivot.timing.law import time_path

    robot = load_robot("baxter")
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
