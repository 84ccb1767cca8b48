"""Dense search over the widened release family (issue 28 part 1): how far the planner is from
the best that the braking stop model allows on a scene's pivot path.

The default plan's pivot path is timed as every member of the family (speed shares x brake
shares, each also after each run-up, ``jaxpivot.task.runup``); on each member every release
of a dense grid (``--n-d`` finger distances from 10 mm, or the gripper's tightest grip, to
d0 - 0.2 mm, x ``--n-t`` release times over the member's release window) gets its success
rate under ``NoiseModel.paper()`` on ``--draws`` shared Latin-hypercube draws (success within
the scene's delta). Printed per member: its duration, the best rate and where.

Run: ``.venv/bin/python benchmarks/release_dense.py exp1 --shares 1,0.8 --brakes 1,0.7
[--run-ups 0.05,0.1]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from jaxpivot.action._release_mc import success_rates
from jaxpivot.action.noise import NoiseModel
from jaxpivot.task._context import CandidateFailed
from jaxpivot.task.algorithm1 import _context, _release_choices, plan_task
from jaxpivot.task.braking import _release_window, executed_motion, forcing_table
from jaxpivot.task.runup import run_up, velocity_limited
from jaxpivot.timing.law import time_path
from jaxpivot.timing.release_family import timing_family


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(x) for x in text.split(",") if x)


def member_best(ctx, theta0, traj, ds, n_t, draws, seed) -> tuple[float, float, float, tuple]:
    """(best rate, its d m, its t_release s, the window (lo, hi) s) on one member."""
    lo, hi, _ = _release_window(ctx.robot, traj, ctx.robot.finger_delay)
    forcing = forcing_table(ctx.robot, executed_motion(ctx.robot, traj), lo)
    ts = np.linspace(lo, hi, n_t)
    D, T = np.meshgrid(ds, ts, indexing="ij")
    rate = success_rates(ctx.params, theta0, ctx.scene.theta_d, forcing, D.ravel(), T.ravel(),
                         ctx.scene.integration.delta, NoiseModel.paper(), draws,
                         seed).reshape(D.shape)  # fmt: skip
    i, j = np.unravel_index(int(np.argmax(rate)), rate.shape)
    return float(rate[i, j]), float(ds[i]), float(ts[j]), (lo, hi)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--shares", default="1.0,0.9,0.8")
    ap.add_argument("--brakes", default="1.0,0.7")
    ap.add_argument("--run-ups", default="", help="back-off lengths, m")
    ap.add_argument("--n-d", type=int, default=36)
    ap.add_argument("--n-t", type=int, default=48)
    ap.add_argument("--draws", type=int, default=128)
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args()
    plan = plan_task(a.scene)
    piv = plan.pivot
    path = plan.segments[piv.segment].path
    ctx = _context(a.scene, None, None, None, None, None, None, None, 300, None, "braking")
    _release_choices(ctx, None)
    tightest = 0.010 if ctx.robot.d_range is None else max(float(ctx.robot.d_range[0]), 0.010)
    ds = np.linspace(tightest, float(ctx.params.d0) - 2e-4, a.n_d)
    optimum = time_path(ctx.robot, path, 0.0, n_grid=300, **ctx.timing_options)
    print(f"{a.scene}: the optimum runs a joint at its velocity limit: "
          f"{velocity_limited(ctx.robot, optimum, ctx.timing_options)}")
    paths = {0.0: path}
    for length in _floats(a.run_ups):
        try:
            paths[length] = run_up(ctx, path, piv.theta0, length).pivot_path
        except CandidateFailed as e:
            print(f"run-up {length * 1e3:.0f} mm: {e}")
    print("| run-up mm | share | brake | T s | best | d mm | t_release s | window s |\n"
          "|---:|---:|---:|---:|---:|---:|---:|---|")
    for length, p in paths.items():
        family = timing_family(ctx.robot, p, _floats(a.shares), brakes=_floats(a.brakes),
                               n_grid=300, **ctx.timing_options)  # fmt: skip
        for m in family:
            t0 = time.perf_counter()
            best, d, t, (lo, hi) = member_best(ctx, piv.theta0, m.trajectory, ds, a.n_t,
                                               a.draws, a.seed)  # fmt: skip
            print(f"| {length * 1e3:.0f} | {m.share:.2f} | {m.brake:.2f} | "
                  f"{m.trajectory.duration:.3f} | {100 * best:.1f} % | {d * 1e3:.2f} | {t:.3f} | "
                  f"{lo:.3f}-{hi:.3f} ({time.perf_counter() - t0:.0f} s) |", flush=True)


if __name__ == "__main__":
    main()
