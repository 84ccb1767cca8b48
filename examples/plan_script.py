"""A planning script: load a scene, move its goal, plan, write the outputs.

Loads exp2 (table -> cup), moves the goal 5 cm along y and asks for 10 deg instead of 0 deg,
plans (Algorithms 1 and 2 with the braking stop), prints the plan, and writes its files (plan
summary, trajectories as JSON/CSV, figures, the 3D replay page) to ``out/plan_script``.

    python examples/plan_script.py                 # figures and the replay page too
    python examples/plan_script.py --quick         # JSON/CSV only (what the test suite runs)
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import jaxpivot as jp

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", help="no figures and no replay page")
ap.add_argument("--out", default="out/plan_script", help="output folder (replaced)")
args = ap.parse_args()
jp.enable_compilation_cache()  # optional: compiled kernels kept for the next run

scene = jp.load_scene("exp2")
pose = scene.goal.pose.copy()                  # (4, 4), robot base frame, m
pose[1, 3] += 0.05                             # 5 cm further along y
scene = dataclasses.replace(scene, goal=dataclasses.replace(scene.goal, pose=pose),
                            theta_d=np.deg2rad(10.0))  # fmt: skip

try:
    plan = jp.plan_task(scene)
except jp.JaxPivotError as exc:                # infeasible, unreachable or bad input: say why
    raise SystemExit(f"no plan: {exc}") from exc
print(f"{plan.strategy} plan, {plan.duration:.3f} s to the last rest")
for k, p in enumerate(plan.pivots):
    print(f"  pivot {k}: {np.rad2deg(p.theta0):.1f} -> {np.rad2deg(p.theta_f):.2f} deg "
          f"(wanted {np.rad2deg(p.theta_d):.1f}), d = {p.d * 1e3:.1f} mm, arm at rest at "
          f"t = {p.t_stop:.3f} s")  # fmt: skip
files = jp.write_plan(plan, jp.load_robot(scene.robot), args.out, figures=not args.quick,
                      force=True)  # fmt: skip
if not args.quick:
    files.append(jp.show(plan).write(f"{args.out}/replay.html"))
print(f"wrote {len(files)} files to {args.out}")
