"""`jaxpivot replay` under the arm's controller (issue 30 parts 2 and 4): computed torque, a
gravity-compensated PD servo with and without the exported feed-forward efforts, a command
latency, a first-order lag; the effort ratio in the report, the pivot speed in the figure.
A plan made here by `jaxpivot plan exp1` (module fixture)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")  # installed by `make test` (the mujoco extra)

from jaxpivot.action.noise import NoiseModel  # noqa: E402
from jaxpivot.arm.controller import ComputedTorque, FirstOrderLag, Servo  # noqa: E402
from jaxpivot.arm.robot import shared_robot  # noqa: E402
from jaxpivot.errors import InvalidInputError  # noqa: E402
from jaxpivot.sim.mujoco_replay import replay  # noqa: E402


def _servo(kp, kd, ff=False, latency=0.0):
    return Servo(np.array([kp]), np.array([kd]), feed_forward=ff, latency=latency)


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    from jaxpivot.cli.app import main

    out = tmp_path_factory.mktemp("replay_ctl") / "exp1"
    assert main(["plan", "exp1", "--out", str(out), "--no-figures", "--no-flick"]) == 0
    return out


@pytest.fixture(scope="module")
def nominal(plan_dir):
    return replay(plan_dir)


@pytest.fixture(scope="module")
def servo3000(plan_dir):
    return replay(plan_dir, controller=_servo(3000.0, 100.0))


def _predicted_shift_deg(plan_dir, ctrl) -> float:
    """The landing under ``ctrl`` predicted by predict_execution + the stop model, minus the
    plan's prediction, deg (benchmarks/controllers.py's landing)."""
    from jaxpivot.pivot.stop import stop_swing
    from jaxpivot.sim._replay_input import read_plan
    from jaxpivot.task.braking import forcing_table
    from jaxpivot.timing.tracking import executed_trajectory, predict_execution

    rp = read_plan(plan_dir)
    pin = rp.pivots[0]
    robot = shared_robot(rp.robot, rp.arm)
    traj = pin.trajectory
    ex = predict_execution(robot, traj, ctrl, t_end=traj.duration + 0.3)
    forcing = forcing_table(robot, executed_trajectory(ex, traj), max(pin.t_release - 0.05, 0.0))
    rest = stop_swing(rp.params, pin.theta0, pin.d, forcing, pin.t_release).theta_rest
    return math.degrees(float(rest) - pin.theta_f)


def test_servo_without_feed_forward_lands_where_the_prediction_says(plan_dir, nominal,
                                                                    servo3000):  # fmt: skip
    # issue 30: the 3000/100 servo lags the braking (tracking error ~6e-3 rad against 1e-5
    # under computed torque) and exp1 lands 0.7 deg short; predict_execution says -0.72 deg.
    shift = math.degrees(servo3000.pivots[0].theta_f - nominal.pivots[0].theta_f)
    predicted = _predicted_shift_deg(plan_dir, _servo(3000.0, 100.0))
    assert shift < -0.4
    assert shift == pytest.approx(predicted, abs=0.2)
    assert servo3000.pivots[0].tracking_error > 100 * nominal.pivots[0].tracking_error
    assert servo3000.pivots[0].tracking_error == pytest.approx(6e-3, rel=0.3)


def test_servo_with_the_exported_efforts_tracks_like_computed_torque(plan_dir, nominal):
    # the exported efforts are the arm's alone (the object's load is the feedback's): 2.5e-3
    # rad of tracking error against 1.9e-2 without them; landing 0.08 deg from computed
    # torque against 0.88 deg without (measured)
    soft = replay(plan_dir, controller=_servo(800.0, 40.0, ff=True)).pivots[0]
    bare = replay(plan_dir, controller=_servo(800.0, 40.0)).pivots[0]
    assert soft.theta_f == pytest.approx(nominal.pivots[0].theta_f, abs=math.radians(0.3))
    assert abs(bare.theta_f - nominal.pivots[0].theta_f) > math.radians(0.6)
    assert soft.tracking_error < 5e-3 and bare.tracking_error > 4 * soft.tracking_error


def late_ctrl(L):
    return ComputedTorque(np.array([1e4]), np.array([200.0]), L)


def test_a_latency_delays_the_executed_motion_against_the_release(plan_dir, nominal):
    # 8 ms of command latency: the arm runs the plan 8 ms late, the fingers open on time
    L = 0.008
    late = replay(plan_dir, controller=late_ctrl(L))
    p, q = late.pivots[0], nominal.pivots[0]
    t = p.speed_t[(p.speed_t > 0.05) & (p.speed_t < p.t_release + 0.05)]
    shifted = np.interp(t - L, q.speed_t, q.speed)
    late_err = np.max(np.abs(np.interp(t, p.speed_t, p.speed) - shifted))
    on_time_err = np.max(np.abs(np.interp(t, q.speed_t, q.speed) - shifted))
    assert on_time_err > 0.02 and late_err < 0.15 * on_time_err  # the delay explains it
    # exp1 releases 100 ms before its braking, the object held still by the grip in the
    # constant-speed phase: the swing starts with the (late) braking, 8 ms later, and lands
    # where predict_execution + the stop model say (a shift of ~0 here)
    def start(r):
        return r.t[np.argmax(np.abs(r.theta - r.theta0) > math.radians(0.5))]

    assert start(p) - start(q) == pytest.approx(L, abs=2e-3)
    shift = math.degrees(p.theta_f - q.theta_f)
    assert shift == pytest.approx(_predicted_shift_deg(plan_dir, late_ctrl(L)), abs=0.1)
    assert "latency 8 ms" in late.controller


def test_first_order_lag_follows_its_prediction(plan_dir, nominal):
    from jaxpivot.sim import _replay_engine as engine
    from jaxpivot.sim._replay_input import read_plan
    from jaxpivot.sim.mujoco_model import build_arm_model
    from jaxpivot.timing.tracking import predict_execution

    lag = FirstOrderLag(np.array([0.02]))
    rp = read_plan(plan_dir)
    pin = rp.pivots[0]
    robot = shared_robot(rp.robot, rp.arm)
    arm = build_arm_model(robot, rp.params)
    ref = engine.pivot_reference(pin, 1e-4, t0=0.0)
    run = engine.run(arm, robot, ref, engine.pivot_grip(pin), pin.theta0, controller=lag,
                     t_swing_max=0.05)  # fmt: skip
    ex = predict_execution(robot, pin.trajectory, lag)
    tr = run.arm
    k = tr.t <= pin.trajectory.duration
    q_pred = np.array([np.interp(tr.t[k], ex.t, c) for c in ex.q.T]).T
    assert np.max(np.abs(tr.q[k] - q_pred)) < 2e-4
    assert np.max(np.abs(tr.q[k] - tr.q_ref[k])) > 5e-3     # the lag is there


def test_report_gives_the_controller_and_the_largest_effort_ratio(servo3000, tmp_path):
    files = servo3000.write(tmp_path)
    doc = json.loads(files[0].read_text())
    assert doc["controller"].startswith("servo Kp 3000 Nm/rad, Kd 100")
    assert doc["max_effort_ratio"] == pytest.approx(float(servo3000.pivots[0].torque_ratio.max()))
    assert "largest motor torque demand 0.4" in servo3000.lines()[0]


def test_figure_draws_the_reference_and_executed_pivot_speed(servo3000, nominal):
    from jaxpivot.sim._replay_plot import plot_pivot

    p = servo3000.pivots[0]
    fig = plot_pivot(p, servo3000.delta, "exp1", servo3000.controller)
    labels = {ln.get_label() for ax in fig.axes for ln in ax.get_lines()}
    assert {"pivot-point speed, reference", "pivot-point speed, executed in MuJoCo"} <= labels
    assert "arm under servo Kp 3000" in fig.axes[0].get_title()
    # under computed torque the executed speed is the reference's; the servo's lags it
    q = nominal.pivots[0]
    assert np.max(np.abs(q.speed - q.speed_ref)) < 2e-3
    assert np.max(np.abs(p.speed - p.speed_ref)) > 5 * np.max(np.abs(q.speed - q.speed_ref))
    assert 0.3 < float(np.max(p.speed_ref)) < 2.0


def test_monte_carlo_under_a_servo_starts_from_the_nominal_runs_tracking_error(plan_dir,
                                                                               servo3000):
    # no noise: the sample (from 50 ms before the release, the arm behind its reference by
    # the nominal run's error there) lands where the nominal replay did
    rep = replay(plan_dir, controller=_servo(3000.0, 100.0), noise=NoiseModel.none(), n=1,
                 release_sigma=0.0, engine="step")  # fmt: skip
    assert rep.monte_carlo.engine == "step"
    assert rep.monte_carlo.theta_f[0] == pytest.approx(servo3000.pivots[0].theta_f, abs=3e-4)


@pytest.mark.parametrize("ff", [False, True])
def test_batched_monte_carlo_under_a_servo_agrees_with_the_per_step_engine(plan_dir, ff):
    # the batch engine, asked for: the servo's gains in the actuators, MuJoCo's gravity
    # compensation on the arm's bodies, the exported efforts as controls; no noise, so it lands
    # near the nominal (per-step) replay: within 0.25 deg (measured 0.11 and 0.17 deg on the
    # default exp1 plan, a gap not yet explained; under computed torque 0.03 deg), which is why
    # the default engine under a servo is the per-step one
    ctrl = _servo(800.0, 40.0, ff=ff)
    assert replay(plan_dir, controller=ctrl, noise=NoiseModel.none(), n=1,
                  release_sigma=0.0).monte_carlo.engine == "step"  # fmt: skip
    rep = replay(plan_dir, controller=ctrl, noise=NoiseModel.none(), n=1, release_sigma=0.0,
                 engine="batch")  # fmt: skip
    assert rep.monte_carlo.engine == "batch" and rep.monte_carlo.stepped == 0
    assert rep.monte_carlo.theta_f[0] == pytest.approx(rep.pivots[0].theta_f,
                                                       abs=math.radians(0.25))  # fmt: skip
    # against the prediction: the exported efforts bring the servo within 0.5 deg (issue 30's
    # goal); without them it lands over 0.5 deg away
    err = abs(math.degrees(rep.pivots[0].prediction_error))
    assert err < 0.5 if ff else err > 0.5


def test_batch_engine_refuses_a_lag(plan_dir):
    with pytest.raises(InvalidInputError, match="batch engine runs computed torque and servos"):
        replay(plan_dir, controller=FirstOrderLag(np.array([0.02])), n=1, engine="batch")
    with pytest.raises(InvalidInputError, match="controller must be"):
        replay(plan_dir, controller="servo")


def test_cli_controller_options(plan_dir, tmp_path, capsys):
    from jaxpivot.cli.app import main

    assert main(["replay", str(plan_dir), "--controller", "servo", "--kp", "3000", "--kd", "100",
                 "--out", str(tmp_path / "a")]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "arm under servo Kp 3000 Nm/rad, Kd 100 Nm s/rad, gravity compensation, no " \
           "feed-forward" in out
    for argv, msg in ((["--controller", "pid"], "invalid choice: 'pid'"),
                      (["--controller", "lag", "--kp", "10"], "--kp/--kd: they set a servo"),
                      (["--kp", "-3"], "--kp")):  # fmt: skip
        assert main(["replay", str(plan_dir), "--out", str(tmp_path / "b"), *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert msg in err and len(err.splitlines()) == 1, err


# -- planning for the controller the arm has (issue 30 part 3) ---------------------------------


def _servo_robot_dir(tmp_path):
    """A robots folder whose baxter runs a 3000/100 servo without feed-forward."""
    import shutil
    from pathlib import Path

    import jaxpivot

    src = Path(jaxpivot.__file__).resolve().parents[1] / "robots" / "baxter"
    dst = tmp_path / "robots" / "baxter"
    shutil.copytree(src, dst)
    toml = dst / "robot.toml"
    text = toml.read_text()
    ct = 'kind = "computed_torque"\nkp = "10000 1/s^2"\nkd = "200 1/s"\n'
    assert ct in text
    toml.write_text(text.replace(ct, 'kind = "servo"\nkp = "3000 Nm/rad"\nkd = "100 Nm*s/rad"\n'
                                     'gravity_compensation = true\nfeed_forward = false\n'))
    return dst.parent


def test_executed_motion_is_the_reference_under_computed_torque(plan_dir):
    from jaxpivot.sim._replay_input import read_plan
    from jaxpivot.task.braking import executed_motion

    rp = read_plan(plan_dir)
    traj = rp.pivots[0].trajectory
    assert executed_motion(shared_robot(rp.robot, rp.arm), traj) is traj


def test_a_plan_for_a_servo_lands_where_it_predicts_under_that_servo(plan_dir, servo3000,
                                                                     tmp_path, monkeypatch):
    # the plan made for the robot file's servo chooses its release on the servo's predicted
    # response: replayed under that servo it lands on its own prediction (the plan made for
    # computed torque lands 0.74 deg off under it, test above)
    import jaxpivot.arm.robot as robot_mod
    from jaxpivot.cli.app import main

    robots = _servo_robot_dir(tmp_path)
    monkeypatch.setenv("JAXPIVOT_ROBOTS", str(robots))
    monkeypatch.setattr(robot_mod, "_SHARED", {})
    out = tmp_path / "servo_plan"
    scene = robots / "baxter" / "scenes" / "exp1.toml"
    assert main(["plan", str(scene), "--out", str(out), "--no-figures", "--no-flick"]) == 0
    rep = replay(out)
    assert rep.controller.startswith("servo Kp 3000")
    assert abs(servo3000.pivots[0].prediction_error) > math.radians(0.5)
    assert abs(rep.pivots[0].prediction_error) < math.radians(0.2)
    assert abs(rep.pivots[0].error) < math.radians(1.0)   # and within 1 deg of theta_d
