"""The MuJoCo replay (jaxpivot.sim.mujoco_replay): the hinge against rest_angle, MuJoCo's frames
and gravity torques against Pinocchio's, the replay engine's pieces, and an end-to-end replay of
a plan made here by `jaxpivot plan exp1` (module fixture, ~6 s)."""

from __future__ import annotations

import json
import math
import shutil
import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")  # installed by `make test` (the mujoco extra)

from swing_cases import random_swings  # noqa: E402

from jaxpivot.action.noise import NoiseModel  # noqa: E402
from jaxpivot.arm.controller import default_controller  # noqa: E402
from jaxpivot.arm.robot import shared_robot  # noqa: E402
from jaxpivot.arm.transmission import gravity_in_plane  # noqa: E402
from jaxpivot.errors import InvalidInputError  # noqa: E402
from jaxpivot.pivot.dynamics import Regime, rest_angle, swing  # noqa: E402
from jaxpivot.pivot.params import ObjectParams  # noqa: E402
from jaxpivot.sim import _replay_engine as engine  # noqa: E402
from jaxpivot.sim import mujoco_model as mm  # noqa: E402
from jaxpivot.sim.mujoco_replay import replay  # noqa: E402
from jaxpivot.timing.trajectory import Trajectory  # noqa: E402

P = ObjectParams.paper()


@pytest.fixture(scope="module")
def robot():
    return shared_robot("baxter", "right")


@pytest.fixture(scope="module")
def arm(robot):
    return mm.build_arm_model(robot, P)


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    from jaxpivot.cli.app import main

    out = tmp_path_factory.mktemp("replay") / "exp1"
    assert main(["plan", "exp1", "--out", str(out), "--no-figures", "--no-flick"]) == 0
    return out


@pytest.fixture(scope="module")
def report(plan_dir):
    return replay(plan_dir, n=3, seed=2)


# -- the hinge alone ---------------------------------------------------------------------------


def _cases(n, seed):
    """Random swings, every fourth with a very weak grip under strong gravity: creep that
    settles within ~3 s (the slow rate is ~4/s when the Coulomb level is far below gravity's)."""
    return random_swings(n, seed, weak_every=4, omega_max=15.0)


def test_hinge_matches_rest_angle_stick_and_creep():
    # 40 sticking and 10 creeping cases; creep cases that take more than 4 s to settle are
    # left out to keep the test short (MuJoCo's RK4 costs ~6 us per 0.1 ms step here)
    pool = _cases(120, seed=3)
    sw = swing(P, *pool)
    regime, t_stop = np.asarray(sw.regime), np.asarray(sw.t_stop)
    stick = np.flatnonzero(regime == Regime.STICK)[:40]
    creep = np.flatnonzero((regime == Regime.CREEP) & (t_stop < 4.0))[:10]
    assert len(stick) == 40 and len(creep) == 10
    cases = tuple(x[np.concatenate([stick, creep])] for x in pool)
    res = mm.hinge_rest_angles(P, *cases)
    assert res.settled.all()
    err = np.abs(res.theta_f - np.asarray(rest_angle(P, *cases)))
    assert err.max() <= 1e-5, err.max()


def test_hinge_stopping_rule_reports_an_unsettled_case():
    c = ([0.0], [2.0], [0.01888], [9.81], [-1.0])
    assert int(swing(P, *c).regime[0]) == Regime.CREEP
    res = mm.hinge_rest_angles(P, *c, t_max=0.05)
    assert not res.settled[0] and res.t_rest[0] == pytest.approx(0.05, abs=1e-3)


def test_hinge_gravity_convention_rests_where_eq1_says():
    # frictionless-like (d near d0), heavy damping: the object hangs at pi - alpha
    p = P.replace(mu=0.02)
    res = mm.hinge_rest_angles(p, 0.3, 0.0, 0.018899, 9.81, -1.2, t_max=20.0)
    assert res.theta_f[0] == pytest.approx(math.pi + 1.2 - 2 * math.pi, abs=2e-3)


# -- the arm: frames and dynamics against Pinocchio --------------------------------------------


def _configurations(robot, plan_dir):
    traj = Trajectory.from_json(plan_dir / "trajectory_0.json")
    q_traj = traj.sample(np.linspace(0.0, traj.duration, 15))[0]
    rng = np.random.default_rng(0)
    return np.vstack([q_traj, rng.uniform(robot.lower, robot.upper, (10, robot.nq))])


def test_frames_match_pinocchio_along_a_trajectory(robot, arm, plan_dir):
    assert arm.model.nbody == 60  # 58 robot bodies + the plane frame + the object
    for q in _configurations(robot, plan_dir):
        arm.set_state(q, np.zeros(robot.nq), 0.2)
        T_g, T_p = arm.gripper_pose(), arm.plane_frame()
        assert np.abs(T_g - robot.gripper_pose(q)).max() <= 1e-9
        assert np.abs(T_p - robot.plane_frame(q)).max() <= 1e-9  # pivot point and plane axes
        g_p, alpha = gravity_in_plane(T_p[:3, :3], arm.model.opt.gravity)
        g_ref, a_ref = robot.gravity_in_plane(q)
        assert abs(g_p - g_ref) <= 1e-9 and abs(alpha - a_ref) <= 1e-9


def test_gravity_torques_are_pinocchio_arm_plus_the_object(robot, arm, plan_dir):
    theta = 0.7
    for q in _configurations(robot, plan_dir)[::3]:
        arm.set_state(q, np.zeros(robot.nq), theta)
        mj_g = arm.data.qfrc_bias[arm.dof_adr]
        com = robot.plane_in_gripper @ np.array([P.r * math.cos(theta), P.r * math.sin(theta),
                                                 0.0, 1.0])  # fmt: skip
        J = robot.jacobian(q, point=com[:3])[:3]
        expected = robot.gravity_torque(q) - J.T @ (P.mass * robot.gravity)
        assert np.abs(mj_g - expected).max() <= 1e-9


def test_frozen_joints_sit_at_the_robot_files_values(robot, arm):
    # the left arm is parked at its neutral pose: its gripper in MuJoCo where Pinocchio's full
    # URDF model puts it at that pose
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(robot.spec.urdf))
    data = full.createData()
    q = pin.neutral(full)
    left = robot.spec.other_arms[0]
    for name, v in zip(left.joints, left.neutral, strict=True):
        q[full.joints[full.getJointId(name)].idx_q] = v
    pin.framesForwardKinematics(full, data, q)
    fid = full.getFrameId(left.gripper_frame)
    arm.set_state(robot.neutral, np.zeros(robot.nq), 0.0)
    bid = mujoco.mj_name2id(arm.model, mujoco.mjtObj.mjOBJ_BODY, left.gripper_frame)
    assert np.abs(arm.frame(bid) - data.oMf[fid].homogeneous).max() <= 1e-9


# -- the engine's pieces ------------------------------------------------------------------------


def test_direction_map_turns_the_pivot_velocity_in_the_plane(robot):
    q = robot.neutral + 0.1
    qd = np.linspace(-0.5, 0.5, robot.nq)
    A = engine.direction_map(robot, q, 0.2)
    J = robot.jacobian(q, point=robot.pivot_point)
    v, v2 = J[:3] @ qd, J[:3] @ (qd + A @ qd)
    n = robot.plane_frame(q)[:3, 2]
    assert np.linalg.norm(v2) == pytest.approx(np.linalg.norm(v), rel=1e-9)
    assert n @ v2 == pytest.approx(n @ v, abs=1e-9)  # out-of-plane part kept
    vp, vp2 = v - (n @ v) * n, v2 - (n @ v2) * n
    turn = math.atan2(n @ np.cross(vp, vp2), vp @ vp2)
    assert turn == pytest.approx(0.2, abs=1e-9)
    assert np.abs(J[3:] @ (A @ qd)).max() <= 1e-9  # gripper angular velocity unchanged


def test_braking_ramp_and_time_scaling(plan_dir):
    # the ramp starts at 80 % of the trajectory, where the arm moves (old and new plans alike)
    traj = Trajectory.from_json(plan_dir / "trajectory_0.json")
    T, brake, dt = traj.duration, 0.02, 1e-4
    tb = 0.8 * T
    ref = engine.reference(traj, t0=tb - 0.01, t1=tb + 0.05, dt=dt, t_r=tb, brake=brake,
                           t_brake=tb)  # fmt: skip
    q_b, v_b, _ = traj.sample(np.array([tb]))
    assert np.abs(v_b).max() > 0.1
    i = int(round(0.01 / dt))
    assert np.abs(ref.qd[i] - v_b[0]).max() <= 1e-9  # continuous at the ramp's start
    assert np.abs(ref.q[-1] - (q_b[0] + 0.5 * brake * v_b[0])).max() <= 1e-9
    assert np.abs(ref.qd[-1]).max() == 0.0 and ref.t_end == pytest.approx(tb + brake)
    assert np.abs(ref.qdd[i + 5] + v_b[0] / brake).max() <= 1e-9  # constant deceleration
    fast = engine.reference(traj, t0=tb - 0.01, t1=tb + 0.05, dt=dt, t_r=tb, brake=brake,
                            t_brake=tb, speed=1.1)  # fmt: skip
    assert np.abs(fast.qd[i] - 1.1 * v_b[0]).max() <= 1e-9
    assert fast.t_end == pytest.approx(tb + brake / 1.1)


def test_handoff_to_the_hinge_alone_changes_nothing(robot, arm, plan_dir):
    # a weak release grip: the object still slides long after the arm is at rest; both runs
    # stop 0.4 s after the reference's end, the handoff one on the hinge alone from ~0.9 s
    traj = Trajectory.from_json(plan_dir / "trajectory_0.json")
    T = traj.duration
    ref = engine.reference(traj, t0=T - 0.05, t1=T + 0.06, dt=1e-4, t_r=T, brake=0.05)
    grip = engine.Grip(T, None, 0.0188)
    runs = [engine.run(arm, robot, ref, grip, 0.1, t_swing_max=0.4, handoff=h)
            for h in (False, True)]  # fmt: skip
    assert math.isnan(runs[0].t_handoff) and T + 0.05 < runs[1].t_handoff < T + 0.4
    assert not runs[0].settled and runs[0].steps == runs[1].steps
    assert abs(runs[0].theta_f - runs[1].theta_f) <= 1e-5


# -- end to end -----------------------------------------------------------------------------------


def test_replay_report_fields_are_finite(report, robot):
    (p,) = report.pivots
    for name in ("theta_f", "error", "prediction_error", "t_rest", "tracking_error", "slip",
                 "saturated", "wall_time"):  # fmt: skip
        assert math.isfinite(getattr(p, name)), name
    assert p.settled and p.torque_ratio.shape == (robot.nq,)
    assert np.all(np.isfinite(p.torque_ratio)) and np.all(np.isfinite(p.reference_torque_ratio))
    assert np.all(np.isfinite(p.theta)) and p.t[0] == 0.0 and p.t[-1] == pytest.approx(p.t_rest)
    assert p.error == pytest.approx(p.theta_f - p.theta_d)
    assert p.tracking_error < 1e-3 and p.slip < 1e-5  # locked carry of an old-style plan
    assert abs(p.theta[0] - p.theta0) < 1e-12 and abs(p.theta[-1] - p.theta_f) < 1e-12
    mc = report.monte_carlo
    assert mc.n == 3 and mc.theta_f.shape == (3,) and np.all(np.isfinite(mc.theta_f))
    assert 0.0 <= mc.success_rate <= 1.0 and set(mc.record) >= {"release_error", "d_error"}
    assert len(report.lines()) == 3 and "jaxpivot predicted" in report.lines()[1]
    assert "arm under computed torque" in report.lines()[0]


@pytest.mark.parametrize(("engine_name", "tol"), [("step", 1e-4), ("batch", 5e-4)])
def test_monte_carlo_without_noise_reproduces_the_nominal_replay(plan_dir, engine_name, tol):
    # a sample starts 50 ms before the release from the nominal run's state, the arm exactly
    # on the reference: with no error it lands where the full replay did, up to what the
    # full replay's tracking error (~7e-5 rad, measured 1e-6 to 3e-5 rad on the rest angle)
    # changes. A 50 ms stop keeps the torques well inside the limits (at the 20 ms default
    # exp1 needs 0.99x, where clipping may or may not set in). The batched engine's other
    # controller (a diagonal servo) and integrator (implicitfast) add 1e-4 rad (measured).
    rep = replay(plan_dir, brake_ms=50.0, noise=NoiseModel.none(), n=1, release_sigma=0.0,
                 engine=engine_name)  # fmt: skip
    assert rep.pivots[0].torque_ratio.max() < 0.8
    assert rep.monte_carlo.theta_f[0] == pytest.approx(rep.pivots[0].theta_f, abs=tol)


def test_torque_check_flags_an_artificially_short_stop(plan_dir, report):
    short = replay(plan_dir, brake_ms=1.0).pivots[0]
    assert not short.torque_ok and short.saturated > 0
    assert short.reference_torque_ratio.max() > 3.0 * report.pivots[0].reference_torque_ratio.max()
    assert short.brake == pytest.approx(1e-3)


def test_stop_model_fields_are_read(plan_dir, tmp_path):
    new = tmp_path / "plan"
    shutil.copytree(plan_dir, new)
    doc = json.loads((new / "plan.json").read_text())
    T = doc["segments"][0]["duration"]
    piv = doc["pivots"][0]
    piv.update(stop_model="braking", d_hold=0.0175, t_release=T - 0.1,
               predicted={"t": [T - 0.1, T], "theta": [piv["theta0"], piv["theta_f"]]})
    (new / "plan.json").write_text(json.dumps(doc))
    tj = json.loads((new / "trajectory_0.json").read_text())
    tj["gripper_events"] = [{"time": T - 0.3, "finger_distance": piv["d"], "delay": 0.1}]
    (new / "trajectory_0.json").write_text(json.dumps(tj))
    rep = replay(new)
    p = rep.pivots[0]
    assert p.d_hold == 0.0175 and p.t_release == pytest.approx(T - 0.1)
    assert p.stop_model == "braking" and list(p.predicted_t) == [T - 0.1, T]
    assert any("differs from the gripper events" in s for s in rep.notes)
    # a weak carrying grip (sigma_k (d0 - d_hold) = 0.017 N m) slips while the arm accelerates
    assert p.slip > 1e-3
    # the same pivot as a PivotEvent whose `stop` record holds the fields, the events on the
    # segment (as jaxpivot.task.records has them)
    from types import SimpleNamespace

    stop = SimpleNamespace(t_release=T - 0.1, d_hold=0.0175, braking=[T, T],
                           predicted_t=np.array([T - 0.1, T]),
                           predicted_theta=np.array([piv["theta0"], piv["theta_f"]]))
    event = SimpleNamespace(time=T - 0.3, finger_distance=piv["d"], delay=0.1, what="release")
    pivot = SimpleNamespace(**{k: v for k, v in piv.items() if k not in ("t_release", "d_hold",
                                                                       "braking", "predicted")},
                            stop=stop)  # fmt: skip
    plan = SimpleNamespace(scene="exp1", pivots=[pivot], scene_data=None, params=P,
                           segments=[SimpleNamespace(trajectory=Trajectory.from_json(
                               new / "trajectory_0.json"), gripper_events=(event,))])
    q = replay(plan).pivots[0]
    assert (q.d_hold, q.t_release, q.theta_f) == (p.d_hold, p.t_release, p.theta_f)


def test_a_plan_object_replays_like_its_folder(plan_dir, report):
    # an in-memory Plan (duck-typed here from the folder's files) gives the same replay; with
    # no scene data the scene is found by its name
    from types import SimpleNamespace

    doc = json.loads((plan_dir / "plan.json").read_text())
    traj = Trajectory.from_json(plan_dir / "trajectory_0.json")
    plan = SimpleNamespace(scene="exp1", pivots=[SimpleNamespace(**doc["pivots"][0])],
                           segments=[SimpleNamespace(trajectory=traj)],
                           params=ObjectParams(**doc["object_params"]), scene_data=None)
    rep = replay(plan)
    assert rep.source is None and rep.delta == pytest.approx(math.radians(2.86))
    assert rep.pivots[0].theta_f == pytest.approx(report.pivots[0].theta_f, abs=1e-12)


def test_write_and_cli(plan_dir, report, tmp_path, capsys):
    from jaxpivot.cli.app import main

    files = report.write(tmp_path / "a")
    assert [f.name for f in files] == ["replay.json", "replay_pivot0.png"]
    doc = json.loads(files[0].read_text())
    assert doc["pivots"][0]["theta_f"] == pytest.approx(report.pivots[0].theta_f)
    assert main(["replay", str(plan_dir), "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "exp1: pivot 0 in MuJoCo (" in out and "jaxpivot predicted" in out
    assert "right_s1" in out and "note: " in out
    assert (tmp_path / "b" / "replay_pivot0.png").stat().st_size > 10_000


def test_cli_replay_redraws_the_plans_page(plan_dir, tmp_path):
    # a replay into the plan's own folder rebuilds its replay.html with the replayed object
    import shutil

    from jaxpivot.cli.app import main

    folder = tmp_path / "plan"
    shutil.copytree(plan_dir, folder)
    assert '"replay": [null' in (folder / "replay.html").read_text()  # no replayed angles yet
    assert main(["replay", str(folder)]) == 0
    assert '"replay": [6.0' in (folder / "replay.html").read_text()  # theta0 = 6 deg, replayed


def test_bad_input(plan_dir, tmp_path):
    with pytest.raises(InvalidInputError, match="no plan.json"):
        replay(tmp_path)
    with pytest.raises(InvalidInputError, match="brake_ms"):
        replay(plan_dir, brake_ms=0.0)
    with pytest.raises(InvalidInputError, match="n >= 1"):
        replay(plan_dir, noise=NoiseModel.paper())
    with pytest.raises(InvalidInputError, match="dt"):
        mm.build_hinge_model(P, 9.81, 0.0, dt=0.5)


@pytest.mark.parametrize("kw, words", [
    ({"n": -1}, r"n \(number of samples\) must be an integer in \[0, 1000000\], got -1"),
    ({"n": 10**9}, "got 1000000000"),
    ({"n": 2, "seed": "a"}, "seed must be an integer >= 0, got 'a'"),
    ({"t_swing_max": 0.0}, r"t_swing_max must be in \(0, 600\] s, got 0.0"),
    ({"t_swing_max": 900.0}, r"t_swing_max must be in \(0, 600\] s, got 900.0"),
    ({"lead": "soon"}, "lead must be finite and >= 0, got 'soon'"),
    ({"n": 2, "release_sigma": -0.005}, "release_sigma must be finite and >= 0"),
])
def test_the_replays_settings_are_checked_before_any_replay(plan_dir, kw, words, monkeypatch):
    """A bad run count, seed or time came after the nominal replays (seconds of per-step
    MuJoCo) or not at all (int('a'), a swing cut off at t = 0)."""
    import jaxpivot.sim.mujoco_replay as mujoco_replay

    def refused(*a, **k):
        raise AssertionError("the plan was read before the settings were checked")

    monkeypatch.setattr(mujoco_replay, "read_plan", refused)
    with pytest.raises(InvalidInputError, match=words):
        replay(plan_dir, **kw)


def test_missing_mujoco_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(mm.MujocoMissingError, match=r"jaxpivot\[mujoco\]"):
        mm.mujoco_module()
    with pytest.raises(ImportError):
        mm.build_hinge_model(P, 9.81, 0.0)


# -- the batched engine -------------------------------------------------------------------------


def test_batched_monte_carlo_agrees_with_the_per_step_engine(plan_dir):
    # the same draws on both engines: the arm on its own feed-forward + servo actuators in
    # mujoco.rollout against computed torque from Python at every step (measured: <= 0.007 deg
    # on exp1, 16 samples)
    kw = {"n": 4, "seed": 5, "noise": NoiseModel.paper()}
    batch, step = (replay(plan_dir, engine=e, **kw).monte_carlo for e in ("batch", "step"))
    assert (batch.engine, step.engine, batch.stepped) == ("batch", "step", 0)
    assert np.abs(batch.theta_f - step.theta_f).max() <= math.radians(0.05)
    assert np.abs(step.theta_f - step.theta_f[0]).max() > math.radians(0.5)  # the draws differ
    assert batch.torque_ok_rate == step.torque_ok_rate and batch.settled_rate == 1.0
    for k in ("d_error", "release_error"):
        assert np.array_equal(batch.record[k], step.record[k])


def _weak_carry(plan_dir, tmp_path):
    """The plan with a carrying grip too weak for the carry (d_hold 18.5 mm: 0.005 N m)."""
    new = tmp_path / "weak"
    shutil.copytree(plan_dir, new)
    doc = json.loads((new / "plan.json").read_text())
    doc["pivots"][0]["d_hold"] = 0.0185
    (new / "plan.json").write_text(json.dumps(doc))
    return new


def test_a_slipping_carry_is_replayed_per_step(plan_dir, tmp_path):
    # the batched engine locks the object until the release, which is exact only where the
    # grip holds it: a sample whose carry needs more than the carrying grip gives goes to the
    # per-step engine, and lands where that engine puts it
    weak = _weak_carry(plan_dir, tmp_path)
    kw = {"n": 2, "seed": 1, "noise": NoiseModel.paper()}
    batch, step = (replay(weak, engine=e, **kw).monte_carlo for e in ("batch", "step"))
    assert batch.stepped == 2
    assert np.abs(batch.theta_f - step.theta_f).max() <= 1e-12


def test_batch_case_reports_a_grip_that_does_not_hold(robot, plan_dir, tmp_path):
    from jaxpivot.sim import _replay_batch as rb
    from jaxpivot.sim._replay_input import read_plan
    from jaxpivot.sim._replay_servo import build_servo_arm

    pin = read_plan(_weak_carry(plan_dir, tmp_path)).pivots[0]
    sa = build_servo_arm(robot, P)
    sa.set_servo(rb.servo_for(sa, pin, default_controller(7)))
    ref = engine.pivot_reference(pin, 1e-4, t0=pin.t_release - 0.05)
    K = ref.q.shape[0]
    ff = (np.full(K, pin.theta0), np.zeros(K))
    cases = [rb.Case(ref, engine.pivot_grip(pin), pin.theta0, 0.0, P, ff),
             rb.Case(ref, engine.Grip(pin.t_release, 0.012, pin.d), pin.theta0, 0.0, P, ff)]
    res = rb.run_batch(sa, cases, nthread=1, t_swing_max=0.05)
    assert list(res.held) == [False, True]
    assert math.isnan(res.theta_f[0]) and math.isfinite(res.theta_f[1])


def test_monte_carlo_progress_bar(plan_dir, monkeypatch, capsys):
    monkeypatch.setenv("JAXPIVOT_PROGRESS", "1")
    replay(plan_dir, n=2, seed=0, noise=NoiseModel.none(), release_sigma=0.0)
    err = capsys.readouterr().err
    assert "MuJoCo Monte Carlo" in err and "2/2" in err


def test_engine_option_is_checked(plan_dir):
    with pytest.raises(InvalidInputError, match="engine must be one of batch, step"):
        replay(plan_dir, n=1, engine="fast")


# -- bad plan files and --out -------------------------------------------------------------------


def _cli(argv, capsys):
    from jaxpivot.cli.app import main

    rc = main(argv)
    return rc, capsys.readouterr().err.strip().splitlines()


def test_truncated_or_non_number_plan_is_one_line(plan_dir, tmp_path, capsys):
    bad = tmp_path / "bad"
    shutil.copytree(plan_dir, bad)
    text = (bad / "plan.json").read_text()
    (bad / "plan.json").write_text(text[: len(text) // 2])
    rc, err = _cli(["replay", str(bad)], capsys)
    assert rc == 2 and len(err) == 1 and "is not readable JSON" in err[0]
    doc = json.loads(text)
    doc["pivots"][0]["theta0"] = "abc"
    (bad / "plan.json").write_text(json.dumps(doc))
    for cmd in ("replay", "view"):
        rc, err = _cli([cmd, str(bad)], capsys)
        assert rc == 2 and len(err) == 1, (cmd, err)
        assert "pivot 0: theta0 must be a finite number (rad), got 'abc'" in err[0]


def test_replay_out_is_refused_before_the_replay(plan_dir, tmp_path, capsys, monkeypatch):
    from jaxpivot.sim import mujoco_replay

    keep = tmp_path / "keep.npz"
    keep.write_bytes(b"user data")
    real = mujoco_replay.replay

    def no_replay(*a, **k):
        raise AssertionError("the replay ran before --out was checked")

    monkeypatch.setattr(mujoco_replay, "replay", no_replay)
    rc, err = _cli(["replay", str(plan_dir), "--out", str(keep)], capsys)
    assert rc == 2 and len(err) == 1 and "is an existing file" in err[0]
    assert keep.read_bytes() == b"user data"
    done = tmp_path / "done"
    done.mkdir()
    (done / "replay.json").write_text("{}")
    rc, err = _cli(["replay", str(plan_dir), "--out", str(done)], capsys)
    assert rc == 2 and "already holds a replay.json" in err[0]
    monkeypatch.setattr(mujoco_replay, "replay", real)
    rc, _ = _cli(["replay", str(plan_dir), "--out", str(keep), "--force"], capsys)
    assert rc == 0 and (keep / "replay.json").is_file()


def test_batch_hands_a_sliding_object_to_the_hinge_alone(robot, arm, plan_dir):
    # a weak release grip (as in the per-step handoff test): the object still slides when
    # the arm is at rest; the batched run goes on on the hinge alone too, and both engines
    # stop at the same step (t_swing_max) at the same angle
    from jaxpivot.sim import _replay_batch as rb
    from jaxpivot.sim._replay_servo import build_servo_arm

    traj = Trajectory.from_json(plan_dir / "trajectory_0.json")
    T = traj.duration
    ref = engine.reference(traj, t0=T - 0.05, t1=T + 0.06, dt=1e-4, t_r=T, brake=0.05)
    grip = engine.Grip(T, None, 0.0188)
    step = engine.run(arm, robot, ref, grip, 0.1, t_swing_max=0.4)
    sa = build_servo_arm(robot, P)
    q_r = traj.sample(np.array([T]))[0][0]
    M = rb._Probe(sa).at(q_r, np.zeros(robot.nq), 0.1, 0.0)[0]
    sa.set_servo(rb.Servo.critical(np.diag(M), 100.0))
    K = ref.q.shape[0]
    case = rb.Case(ref, grip, 0.1, 0.0, P, (np.full(K, 0.1), np.zeros(K)))
    res = rb.run_batch(sa, [case], nthread=1, t_swing_max=0.4)
    assert res.handed[0] and not res.settled[0] and res.steps[0] == step.steps
    assert abs(res.theta_f[0] - step.theta_f) <= math.radians(0.05)


def test_the_replay_reads_the_scene_the_plan_carries():
    # plan.json's scene_record, not a scene file re-read by its name, gives the replay its
    # tolerance, robot and arm: a record whose delta differs from the named scene's wins
    import dataclasses

    from jaxpivot.sim._replay_input import _scene_info, _scene_record
    from jaxpivot.task.scene import load_scene
    from jaxpivot.task.scene_json import scene_to_dict

    scene = load_scene("exp2")
    wide = dataclasses.replace(scene, integration=dataclasses.replace(
        scene.integration, delta=2.0 * scene.integration.delta))
    notes: list[str] = []
    record = _scene_record({"scene": "exp2", "scene_record": scene_to_dict(wide)})
    delta, robot, arm = _scene_info(record, None, "exp2", notes)
    assert delta == pytest.approx(2.0 * scene.integration.delta, rel=1e-12)
    assert (robot, arm) == (scene.robot, scene.arm) and notes == []
    assert _scene_record({"scene": "exp2"}) is None  # a plan written before: by name, as before
    with pytest.raises(InvalidInputError, match="scene record"):
        _scene_record({"scene_record": {"version": -1}})
