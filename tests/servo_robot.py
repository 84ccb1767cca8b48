"""A plan made under a robot file whose controller is the issue-30 servo (shared by tests)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import jaxpivot

SERVO_TABLE = ('kind = "servo"\nkp = "3000 Nm/rad"\nkd = "100 Nm*s/rad"\n'
               'gravity_compensation = true\nfeed_forward = false\n')  # fmt: skip
"""The robot file's [controller] table of a gravity-compensated servo without feed-forward."""


def _line_options():
    from jaxpivot.task.options import ActionOptions, PlanOptions

    return PlanOptions(action=ActionOptions(flick_angles=()))


def servo_plan(tmp_path_factory, scene: str):
    """(plan, robot) for built-in ``scene`` planned under a copy of the Baxter robot files
    whose controller is the Kp 3000 / Kd 100 servo (``SERVO_TABLE``), without the flick (the
    path's own release: the motion these tests measure the servo on)."""
    import jaxpivot.arm.robot as robot_mod

    src = Path(jaxpivot.__file__).resolve().parents[1] / "robots" / "baxter"
    dst = tmp_path_factory.mktemp("servo_robots") / "baxter"
    shutil.copytree(src, dst)
    toml = dst / "robot.toml"
    ct = 'kind = "computed_torque"\nkp = "10000 1/s^2"\nkd = "200 1/s"\n'
    assert ct in toml.read_text()
    toml.write_text(toml.read_text().replace(ct, SERVO_TABLE))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JAXPIVOT_ROBOTS", str(dst.parent))
        mp.setattr(robot_mod, "_SHARED", {})
        plan = jaxpivot.plan_task(jaxpivot.load_scene(str(dst / "scenes" / f"{scene}.toml")),
                                  options=_line_options())
        robot = robot_mod.shared_robot(plan.scene_data.robot, plan.scene_data.arm)
    assert type(robot.spec.controller).__name__ == "Servo"
    return plan, robot
