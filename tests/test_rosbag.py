"""The plan as a ROS 2 bag (``jaxpivot.task.rosbag``), read back with ``rosbags`` and compared
with the plan's own files point by point."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags", reason="needs the ros extra: pip install 'jaxpivot[ros]'")

from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from jaxpivot.errors import InvalidInputError, OutputPathError  # noqa: E402
from jaxpivot.task.rosbag import GRIPPER_TOPIC, PIVOT_TOPIC, TRAJECTORY_TOPIC, write_rosbag  # noqa: E402


def _read(bag: Path) -> dict[str, list]:
    """topic -> [(bag time ns, message)], decoded with a plain ROS 2 store: the jaxpivot types
    come from the definitions stored in the bag."""
    out: dict[str, list] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return out


def _seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """``jaxpivot plan exp2 --rosbag``: the plan folder and its bag."""
    from jaxpivot.cli.app import main

    root = tmp_path_factory.mktemp("rosbag")
    out, bag = root / "plan", root / "bag"
    assert main(["plan", "exp2", "--out", str(out), "--no-figures", "--no-html",
                 "--rosbag", str(bag)]) == 0  # fmt: skip
    return out, bag


def test_the_bag_of_plan_exp2_reads_back_equal_to_the_plan(planned):
    out, bag = planned
    doc = json.loads((out / "plan.json").read_text())
    msgs = _read(bag)
    assert set(msgs) == {TRAJECTORY_TOPIC, GRIPPER_TOPIC, PIVOT_TOPIC}
    segs = msgs[TRAJECTORY_TOPIC]
    assert len(segs) == len(doc["segments"])
    for k, ((t_ns, msg), seg) in enumerate(zip(segs, doc["segments"], strict=True)):
        traj = json.loads((out / f"trajectory_{k}.json").read_text())
        assert msg.joint_names == traj["joint_names"] == doc["joint_names"]
        assert t_ns == round(seg["t_start"] * 1e9) and _seconds(msg.header.stamp) == pytest.approx(
            seg["t_start"], abs=1e-9)
        assert len(msg.points) == len(traj["points"]) > 10
        for got, want in zip(msg.points, traj["points"], strict=True):
            for field in ("positions", "velocities", "accelerations"):
                np.testing.assert_array_equal(getattr(got, field), want[field])
            assert 0 <= got.time_from_start.nanosec < 1_000_000_000
            assert _seconds(got.time_from_start) == pytest.approx(want["time_from_start"],
                                                                  abs=1e-9)  # fmt: skip
    # the braking release of exp2's pivot: one finger command, then the pivot's metadata
    (t_g, grip), = msgs[GRIPPER_TOPIC]
    ev, = doc["segments"][0]["gripper_events"]
    assert grip.what == ev["what"] == "release" and grip.finger_distance == ev["finger_distance"]
    assert grip.delay == ev["delay"] and t_g == round((doc["segments"][0]["t_start"]
                                                       + ev["time"]) * 1e9)  # fmt: skip
    (t_p, piv), = msgs[PIVOT_TOPIC]
    want = doc["pivots"][0]
    for field in ("theta0", "theta_d", "theta_f", "d", "d_hold", "omega0", "g_p", "alpha"):
        assert getattr(piv, field) == want[field], field
    np.testing.assert_array_equal(piv.v_star, want["v_star"])
    assert piv.stop_model == "braking" and t_p == round(want["t_stop"] * 1e9)
    assert all(np.all(np.diff([t for t, _ in topic]) >= 0) for topic in msgs.values())


def test_bad_bag_paths_are_refused(planned, tmp_path):
    from jaxpivot.cli.app import main
    from jaxpivot.task.algorithm1 import plan_task

    _, bag = planned
    # an existing folder: refused before any planning, one line, exit 2
    assert main(["plan", "exp1", "--out", str(tmp_path / "o"), "--rosbag", str(bag)]) == 2
    assert not (tmp_path / "o").exists()
    plan = plan_task("exp1", stop_model="paper", method="refine")
    with pytest.raises(OutputPathError, match="exists"):
        write_rosbag(plan, bag)
    with pytest.raises(InvalidInputError, match="start_ns"):
        write_rosbag(plan, tmp_path / "b", start_ns=-1)
    write_rosbag(plan, tmp_path / "c", start_ns=10**18)  # a wall-clock start shifts every stamp
    (t, msg), = _read(tmp_path / "c")[TRAJECTORY_TOPIC]
    assert t == 10**18 and (msg.header.stamp.sec, msg.header.stamp.nanosec) == (10**9, 0)


def test_every_point_carries_its_feed_forward_efforts(planned):
    """Bag, JSON and CSV efforts = Pinocchio's RNEA at the point minus the spring's gravity."""
    import pinocchio as pin

    from jaxpivot.arm.robot import load_robot
    from jaxpivot.timing.trajectory import Trajectory

    out, bag = planned
    robot = load_robot("baxter")             # a private copy: not the planner's
    model = robot.pin_model
    data = model.createData()
    spring = np.asarray(robot.spring_mask, bool)
    assert spring.sum() == 1
    msgs = _read(bag)[TRAJECTORY_TOPIC]
    for k, (_, msg) in enumerate(msgs):
        doc = json.loads((out / f"trajectory_{k}.json").read_text())
        assert doc["effort_unit"] == "N m" and "gravity_compensated" in doc["effort_note"]
        csv = Trajectory.from_csv(out / f"trajectory_{k}.csv")
        assert "N m (effort)" in (out / f"trajectory_{k}.csv").read_text().splitlines()[0]
        for i, (got, want) in enumerate(zip(msg.points, doc["points"], strict=True)):
            q, qd, qdd = (np.asarray(want[f]) for f in ("positions", "velocities",
                                                        "accelerations"))  # fmt: skip
            zero = np.zeros_like(q)
            tau = pin.rnea(model, data, q, qd, qdd).copy()
            tau -= np.where(spring, pin.rnea(model, data, q, zero, zero), 0.0)
            np.testing.assert_allclose(want["effort"], tau, rtol=0, atol=1e-9)
            np.testing.assert_array_equal(got.effort, want["effort"])
            np.testing.assert_array_equal(csv.effort[i], want["effort"])
        # the efforts are torques the motors can give (the plan is timed within the limits)
        efforts = np.array([p["effort"] for p in doc["points"]])
        assert np.all(np.abs(efforts) <= robot.effort_limits * 1.01)
        assert np.abs(efforts).max() > 1.0


def test_gripper_commands_are_sent_the_finger_delay_before_the_fingers_are_there(planned):
    out, bag = planned
    doc = json.loads((out / "plan.json").read_text())
    piv, seg0 = doc["pivots"][0], doc["segments"][0]
    delay = 0.1                                   # Baxter's robot file: finger_delay = "100 ms"
    t_release = seg0["t_start"] + piv["t_release"]   # the fingers at d (plan clock)
    doc0 = json.loads((out / "trajectory_0.json").read_text())
    (event,), (ev,) = doc0["gripper_events"], doc0["gripper_commands"]
    assert event["delay"] == pytest.approx(delay, abs=1e-12)
    assert ev["what"] == event["what"] == "release"
    assert ev["finger_distance"] == event["finger_distance"] == piv["d"]
    assert ev["t_command"] == pytest.approx(t_release - delay, abs=1e-9)
    assert ev["t_done"] == pytest.approx(t_release, abs=1e-9)
    (t_g, grip), = _read(bag)[GRIPPER_TOPIC]
    assert _seconds(grip.stamp) == pytest.approx(t_release - delay, abs=1e-9)
    assert t_g == round(ev["t_command"] * 1e9)


def test_a_plan_without_its_scene_needs_the_robot(planned, tmp_path):
    import dataclasses

    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.task.algorithm1 import plan_task

    plan = dataclasses.replace(plan_task("exp1", stop_model="paper", method="refine"),
                               scene_data=None)  # fmt: skip
    with pytest.raises(InvalidInputError, match="pass robot="):
        write_rosbag(plan, tmp_path / "a")
    assert not (tmp_path / "a").exists()
    write_rosbag(plan, tmp_path / "b", robot=shared_robot("baxter"))
    (_, msg), = _read(tmp_path / "b")[TRAJECTORY_TOPIC]
    assert all(len(p.effort) == 7 for p in msg.points)


def test_the_exported_trajectory_predicts_the_servo_lag_issue_30_measured(planned):
    """exp2's pivot segment, read back from its file, under a gravity-compensated servo without
    feed-forward (Kp 3000 N m/rad, Kd 100 N m s/rad): issue 30 measured a largest tracking
    error of 0.013 rad in an independent MuJoCo set-up."""
    from jaxpivot.arm.controller import Servo
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.timing.tracking import predict_execution
    from jaxpivot.timing.trajectory import Trajectory

    out, _ = planned
    traj = Trajectory.from_json(out / "trajectory_0.json")
    robot = shared_robot("baxter")
    ex = predict_execution(robot, traj, Servo(np.full(7, 3000.0), np.full(7, 100.0)),
                           t_end=traj.duration + 0.3)  # fmt: skip
    assert 0.010 < ex.max_error < 0.017
    ff = predict_execution(robot, traj, Servo(np.full(7, 800.0), np.full(7, 40.0),
                                              feed_forward=True), t_end=traj.duration + 0.3)
    assert ff.max_error < 2e-4


def test_the_executed_braking_moves_the_landing_as_issue_30_measured(planned):
    """exp2's release replayed on the forcing of the trajectory a servo executes (the stop
    model on :func:`executed_trajectory`): issue 30 measured, in MuJoCo, the landing 3.33 deg
    short of the prediction under a gravity-compensated servo at Kp 3000, Kd 100 without
    feed-forward, and within 0.3 deg under computed torque."""
    import math

    from jaxpivot.arm.controller import Servo
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.pivot.stop import stop_swing
    from jaxpivot.task.braking import forcing_table
    from jaxpivot.task.scene import load_scene
    from jaxpivot.timing.tracking import executed_trajectory, predict_execution
    from jaxpivot.timing.trajectory import Trajectory

    out, _ = planned
    piv = json.loads((out / "plan.json").read_text())["pivots"][0]
    traj = Trajectory.from_json(out / "trajectory_0.json")
    robot, params = shared_robot("baxter"), load_scene("exp2").object.params
    t_r = piv["t_release"]

    def landing(ctrl) -> float:
        ex = predict_execution(robot, traj, ctrl, t_end=traj.duration + 0.3)
        forcing = forcing_table(robot, executed_trajectory(ex, traj), t_r - 0.05)
        rest = stop_swing(params, piv["theta0"], piv["d"], forcing, t_r).theta_rest
        return math.degrees(float(rest) - piv["theta_f"])

    def servo(kp, kd, ff):
        return Servo(np.full(7, kp), np.full(7, kd), feed_forward=ff)

    assert abs(landing(None)) < 0.3                           # computed torque: the plan
    assert -4.5 < landing(servo(3000.0, 100.0, False)) < -2.5   # MuJoCo: -3.33 deg
    assert abs(landing(servo(800.0, 40.0, True))) < 0.5         # the efforts restore it
