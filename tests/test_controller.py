"""The robot file's ``[controller]`` table (``jaxpivot.arm.controller``, issue 30): parsed into
typed records, bad values refused in one line naming the key."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxpivot.arm.controller import (
    OMEGA_N,
    ComputedTorque,
    ControllerKind,
    FirstOrderLag,
    Servo,
)
from jaxpivot.arm.robot_file import read_robot_file
from jaxpivot.errors import RobotFileError
from jaxpivot.resources import robot_file

BAXTER = robot_file("baxter").read_text()
HEAD = BAXTER.split("\n[controller]")[0]


def read(tmp_path, table: str | None):
    """Baxter's robot file with its ``[controller]`` table replaced (None: no table)."""
    path = tmp_path / "robot.toml"
    path.write_text(HEAD + ("" if table is None else "\n[controller]\n" + table))
    return read_robot_file(path).controller


def test_baxter_runs_computed_torque_as_the_replay_does():
    c = read_robot_file("baxter").controller
    assert isinstance(c, ComputedTorque) and c.kind == ControllerKind.COMPUTED_TORQUE
    np.testing.assert_allclose(c.kp, np.full(7, OMEGA_N**2))
    np.testing.assert_allclose(c.kd, np.full(7, 2 * OMEGA_N))
    assert c.latency == 0.0
    assert "\n[controller]\n" in BAXTER   # the table is there, not the default


def test_no_table_is_the_default_computed_torque(tmp_path):
    c = read(tmp_path, None)
    assert isinstance(c, ComputedTorque)
    np.testing.assert_allclose(c.kp, 1e4)
    np.testing.assert_allclose(c.kd, 200.0)


def test_a_servo_with_units_and_per_joint_gains(tmp_path):
    c = read(tmp_path, 'kind = "servo"\nkp = "3000 Nm/rad"\n'
                       'kd = [100, 100, 100, 100, "20 Nm*s/rad", 20, 20]\n'
                       'feed_forward = true\nlatency = "8 ms"\n')  # fmt: skip
    assert isinstance(c, Servo) and c.kind == "servo"
    np.testing.assert_allclose(c.kp, np.full(7, 3000.0))
    np.testing.assert_allclose(c.kd, [100, 100, 100, 100, 20, 20, 20])
    assert c.gravity_compensation is True and c.feed_forward is True
    assert c.latency == pytest.approx(0.008)
    with pytest.raises(ValueError):
        c.kp[0] = 1.0     # the record is immutable, its arrays too


def test_a_first_order_lag(tmp_path):
    c = read(tmp_path, 'kind = "first_order_lag"\ntime_constant = "25 ms"\n')
    assert isinstance(c, FirstOrderLag)
    np.testing.assert_allclose(c.time_constant, np.full(7, 0.025))
    assert c.latency == 0.0


@pytest.mark.parametrize(("table", "match"), [
    ('kind = "pid"\n', r"controller.kind: unknown kind 'pid'; allowed: \['computed_torque'"),
    ('kind = "servo"\nkp = 3000\n', r"missing field 'controller.kd' \(kind 'servo'\)"),
    ('kind = "first_order_lag"\n', r"missing field 'controller.time_constant'"),
    ('kind = "servo"\nkp = 3000\nkd = 100\ntime_constant = 0.1\n',
     r"unknown key controller \(kind 'servo'\).'time_constant'"),
    ('kind = "servo"\nkp = "3000 Nm"\nkd = 100\n', r"controller.kp: unit 'Nm' is a torque, "
                                                    r"expected a stiffness"),
    ('kp = "3000 Nm/rad"\n', r"controller.kp: unit 'Nm/rad' is a stiffness, expected a "
                             r"rate_squared"),
    ('kind = "servo"\nkp = -5\nkd = 100\n', r"controller.kp: values must lie in \(0, 1e\+08\]"),
    ('kind = "servo"\nkp = 5\nkd = -1\n', r"controller.kd: values must lie in \[0, 1e\+06\]"),
    ('kind = "servo"\nkp = [1, 2]\nkd = 1\n', r"controller.kp: give one value or 7"),
    ('kind = "servo"\nkp = 1\nkd = 1\nfeed_forward = "yes"\n',
     r"controller.feed_forward: expected true or false, got 'yes'"),
    ('latency = "2 s"\n', r"controller.latency: must lie in \[0, 1\] s, got 2.0"),
    ('kind = "first_order_lag"\ntime_constant = 0\n',
     r"controller.time_constant: values must lie in \(0, 10\]"),
])  # fmt: skip
def test_bad_tables_are_refused_naming_the_key(tmp_path, table, match):
    with pytest.raises(RobotFileError, match=match):
        read(tmp_path, table)


def test_a_controller_that_is_not_a_table_is_refused(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text('controller = "servo"\n' + HEAD)
    with pytest.raises(RobotFileError, match=r"controller: expected a table \[controller\]"):
        read_robot_file(path)


def test_non_finite_gains_are_refused(tmp_path):
    with pytest.raises(RobotFileError, match="controller.kp: values must lie"):
        read(tmp_path, f'kind = "servo"\nkp = {math.inf}\nkd = 1\n')
