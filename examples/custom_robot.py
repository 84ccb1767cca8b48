"""A new robot is a new file: plan a pivot with a Franka Emika Panda instead of Baxter.

``examples/robots/panda/robot.toml`` describes the Panda and its hand from example-robot-data
(joint names, the gripper frame between the fingertips, the ready pose, Franka's acceleration
limits, the finger joints and pad gap, the rotation plane in the gripper frame); velocity and
effort limits come from its URDF. ``examples/robots/panda/scenes/lower.toml`` is a scene like
the paper's exp1 for it. No code changes: this script loads both and plans.

    python examples/custom_robot.py            # plan, write the outputs (and the 3D page)
    python examples/custom_robot.py --quick    # plan, JSON/CSV only (what the test suite runs)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import jaxpivot as jp

HERE = Path(__file__).resolve().parent / "robots" / "panda"

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--quick", action="store_true", help="no figures")
ap.add_argument("--out", default="out/panda", help="output folder (replaced)")
args = ap.parse_args()
jp.enable_compilation_cache()  # optional: compiled kernels kept for the next run

robot = jp.load_robot(HERE / "robot.toml")     # a path works where a name under robots/ does
print(f"{robot.name}: {len(robot.joint_names)} joints {robot.joint_names[0]} .. "
      f"{robot.joint_names[-1]}, velocity limits {np.round(robot.velocity_limits, 2).tolist()} "
      f"rad/s, effort limits {np.round(robot.effort_limits, 1).tolist()} N m")  # fmt: skip
x, y, z = (round(float(v), 3) + 0.0 for v in robot.gripper_pose(robot.neutral)[:3, 3])
print(f"gripper at the ready pose: ({x:.3f}, {y:.3f}, {z:.3f}) m in the base frame")

scene = jp.load_scene(HERE / "scenes" / "lower.toml")
plan = jp.plan_task(scene, robot=robot)
p = plan.pivot
theta_f = round(float(np.rad2deg(p.theta_f)), 2) + 0.0  # (no "-0.00")
print(f"{plan.strategy} plan for the Panda, {plan.duration:.3f} s: theta "
      f"{np.rad2deg(p.theta0):.1f} -> {theta_f:.2f} deg (wanted "
      f"{np.rad2deg(p.theta_d):.1f}), d = {p.d * 1e3:.1f} mm, g_p = {p.g_p:.2f} m/s^2")
files = jp.write_plan(plan, robot, args.out, figures=not args.quick, force=True)
if not args.quick:  # the 3D page draws the Panda's own meshes
    files.append(jp.show(plan, robot=robot).write(f"{args.out}/replay.html"))
print(f"wrote {len(files)} files to {args.out}")
