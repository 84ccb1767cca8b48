"""The success estimate of exp3's pivot against the in-plane gravity (g_p, alpha) at P_i
(issue 28 part 2, second round): which turn of the gripper would help most, at the launch the
planner found.

exp3 is planned as shipped (the hanging pose at P_164) and with
``pivot_orientation_tolerance`` 0 (the path's pose at P_97, the faster launch). For each, the
release the planner solved last on the chosen pivot's forcing table (the same keywords:
noise, budgets, d_range, window, seed) is solved again with the table's gravity channel
turned in the plane and scaled so that its last row gives (g_p, alpha); the accelerations and
rates of the gripper are kept. That is what a turn of the pivot pose would do if the run-up,
timed along r_perp of the turned pose, kept the same launch (the split times each turned
pose's own run-up; this map isolates gravity's share).

    .venv/bin/python benchmarks/pivot_turn_map.py [--gp 9.81,7,4] [--alpha 120,90,60,30,-77]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

SCENE = Path(__file__).resolve().parents[1] / "robots" / "baxter" / "scenes" / "exp3.toml"


def turned_gravity(forcing, g_p: float, alpha: float):
    """``forcing`` with its gravity channel (K, 2) rotated in the plane and scaled so that the
    last row has magnitude ``g_p`` (m/s^2) and eq. 1's angle ``alpha`` (rad)."""
    g = np.asarray(forcing.gravity, float)
    b_old = math.atan2(g[-1, 1], g[-1, 0])
    db = (math.pi - alpha) - b_old
    c, s = math.cos(db), math.sin(db)
    rot = np.array([[c, -s], [s, c]])
    return dataclasses.replace(forcing, gravity=(g_p / float(np.hypot(*g[-1]))) * g @ rot.T)


def _recorded_plan(scene, robot):
    """(plan, the planner's solve_release calls) for ``scene``."""
    import jaxpivot.action.release as rel
    from jaxpivot.task import plan_task

    calls, orig = [], rel.solve_release

    def spy(params, theta0, theta_d, forcing, **kw):
        calls.append((params, theta0, theta_d, forcing, kw))
        return orig(params, theta0, theta_d, forcing, **kw)

    rel.solve_release = spy
    try:
        plan = plan_task(scene, robot=robot)
    finally:
        rel.solve_release = orig
    return plan, calls


def main(argv: list[str]) -> int:
    from jaxpivot.action.release import solve_release
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.task.scene import load_scene

    ap = argparse.ArgumentParser()
    ap.add_argument("--gp", default="9.81,7,4", help="g_p values, m/s^2")
    ap.add_argument("--alpha", default="120,105,92,90,88,85,75,60,30,0,-40,-77",
                    help="alpha values, deg")  # fmt: skip
    args = ap.parse_args(argv)
    gps = [float(x) for x in args.gp.split(",")]
    alphas = [float(x) for x in args.alpha.split(",")]
    shipped = load_scene(SCENE)
    robot = shared_robot(shipped.robot, shipped.arm)
    off = dataclasses.replace(shipped, integration=dataclasses.replace(
        shipped.integration, pivot_orientation_tolerance=0.0))
    for name, sc in (("shipped", shipped), ("tolerance 0", off)):
        plan, calls = _recorded_plan(sc, robot)
        p = plan.pivots[0]
        params, theta0, theta_d, forcing, kw = [c for c in calls if c[3] is p.stop.forcing][-1]
        print(f"{name}: pivot g_p {p.g_p:.2f}, alpha {math.degrees(p.alpha):+.1f} deg, estimate "
              f"{p.success_probability:.3f}, release speed "
              f"{float(np.linalg.norm(p.stop.v_release)):.2f} m/s", flush=True)  # fmt: skip
        print("  g_p \\ alpha " + " ".join(f"{a:+7.0f}" for a in alphas), flush=True)
        for gp in gps:
            t0 = time.perf_counter()
            row = []
            for a in alphas:
                act = solve_release(params, theta0, theta_d,
                                    turned_gravity(forcing, gp, math.radians(a)), **kw)
                row.append("     --" if act.success_probability is None or not act.feasible
                           else f"{act.success_probability:7.3f}")  # fmt: skip
            print(f"  {gp:11.2f} " + " ".join(row) + f"   ({time.perf_counter() - t0:.1f} s)",
                  flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
