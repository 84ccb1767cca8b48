"""exp3 with the split's pivot pose turned so that gravity helps (issue 28 part 2).

The scene as shipped (``pivot_orientation_tolerance_deg = 180``) beside the same scene with the
tolerance set to 0 (the path's orientation at P_i, as before), in one process: warm
``plan_task`` time (each planned once to warm up, then timed), the chosen pivot, and
``simulate(plan, noise=NoiseModel.paper(), n=1000, seed=321)`` single shot (and with
``--corrective`` the full strategy at its defaults). A third row plans the shipped scene
without the tilted turns (``pivot_pose.TILTS = ()``: the candidates of before the tilts).

    .venv/bin/python benchmarks/pivot_pose.py [--corrective]
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

SCENE = Path(__file__).resolve().parents[1] / "robots" / "baxter" / "scenes" / "exp3.toml"


def main(argv: list[str]) -> int:
    import jaxpivot as jp
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.task import plan_task
    from jaxpivot.task.scene import load_scene

    shipped = load_scene(SCENE)
    robot = shared_robot(shipped.robot, shipped.arm)
    off = dataclasses.replace(shipped, integration=dataclasses.replace(
        shipped.integration, pivot_orientation_tolerance=0.0))
    scenes = {"tolerance 0 (before)": off,
              f"tolerance {math.degrees(shipped.integration.pivot_orientation_tolerance):.0f} "
              "deg (shipped)": shipped}
    from jaxpivot.task import pivot_pose

    tilts = pivot_pose.TILTS
    runs = [(n, sc, tilts) for n, sc in scenes.items()]
    runs.insert(1, ("shipped without the tilts (TILTS = ())", shipped, ()))
    for _, sc, t in runs:  # warm-up: compilations, caches
        pivot_pose.TILTS = t
        plan_task(sc, robot=robot)
    for name, sc, t in runs:
        pivot_pose.TILTS = t
        t0 = time.perf_counter()
        plan = plan_task(sc, robot=robot)
        wall = time.perf_counter() - t0
        p = plan.pivots[0]
        used = [a for a in plan.attempts if a.strategy == "pivot_pose" and a.status == "used"]
        res = jp.simulate(plan, noise=NoiseModel.paper(), n=1000, seed=321)
        dropped = 100 * res.summary()["not_held_rate"]
        line = (f"{name}: warm plan_task {wall:.2f} s; pivot g_p {p.g_p:.2f} m/s^2, alpha "
                f"{math.degrees(p.alpha):+.1f} deg, d {p.d * 1e3:.2f} mm, theta_f "
                f"{math.degrees(p.theta_f):.2f} deg, estimate {p.success_probability:.3f}, "
                f"released at {p.t_stop - p.stop.braking[1] + p.stop.t_release:.3f} s at "
                f"{p.speed:.2f} m/s, {plan.duration:.2f} s in all; "
                f"{used[0].base if used else 'the path orientation'}; single shot "
                f"{100 * res.success_rate:.1f} % (dropped: not held {dropped:.1f} %)")
        if "--corrective" in argv:
            full = jp.simulate(plan, noise=NoiseModel.paper(), n=1000, seed=321,
                               corrective=True)  # fmt: skip
            line += f", full strategy {100 * full.success_rate:.1f} %"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
