"""The integrated planner (Algorithms 1 and 2) on the paper's three experiments, with the
paper's instantaneous stop (eq. 6; the braking stop model is tested in test_braking.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from plans import default_plan, use_default_plans

from jaxpivot.arm import transmission
from jaxpivot.arm.robot import shared_robot
from jaxpivot.errors import (
    InvalidInputError,
    JaxPivotError,
    TaskInfeasibleError,
    UnreachablePoseError,
)
from jaxpivot.pivot.dynamics import rest_angle
from jaxpivot.task.algorithm1 import plan_task
from jaxpivot.task.scene import load_scene

EXPECTED = {
    # scene: (strategy, g_p, alpha_deg, theta0_deg, theta_d_deg)
    "exp1": ("direct", 9.8, -90.0, 6.0, 0.0),
    "exp2": ("waypoint", 9.7, -169.0, 24.0, 0.0),
    "exp3": ("split", 9.8, -70.0, 70.0, 90.0),
}


@pytest.fixture(scope="module")
def plans():
    return {name: plan_task(_as_the_paper(name), stop_model="paper") for name in EXPECTED}


def _as_the_paper(name):
    """The scene with the gripper at a split's P_i in the path's orientation, as the paper
    pivoted (exp3's file allows a turned pose: tests/test_pivot_pose.py)."""
    import dataclasses

    s = load_scene(name)
    return dataclasses.replace(s, integration=dataclasses.replace(
        s.integration, pivot_orientation_tolerance=0.0))


def _robot(scene):
    return shared_robot(scene.robot, scene.arm)


@pytest.mark.parametrize("name", list(EXPECTED))
def test_scene_plans_with_the_papers_conditions(plans, name):
    plan = plans[name]
    strategy, g_p, alpha_deg, th0, thd = EXPECTED[name]
    assert plan.strategy == strategy
    p = plan.pivot
    assert abs(p.g_p - g_p) <= (0.1 if name != "exp3" else 0.4)  # exp3: "about 9.8", mid-path
    # alpha: exp3's pivot point comes from the randomised path; the paper says "around -70"
    tol = 3.0 if name != "exp3" else 8.0
    assert abs(np.rad2deg(p.alpha) - alpha_deg) <= tol
    assert np.rad2deg(p.theta0) == pytest.approx(th0)
    assert np.rad2deg(p.theta_d) == pytest.approx(thd)


@pytest.mark.parametrize("name", list(EXPECTED))
def test_v_star_gives_omega0_through_eq7(plans, name):
    plan = plans[name]
    scene = load_scene(name)
    robot = _robot(scene)
    p = plan.pivot
    R = robot.plane_frame(p.q_stop)[:3, :3]
    r = scene.object.params.r
    # eq. 6 from the imposed end velocity returns the action's omega0
    assert transmission.omega_from_velocity(p.v_star, R, p.theta0, r) == pytest.approx(
        p.omega0, rel=1e-9
    )
    # the timed trajectory really ends with that pivot-point velocity (same direction, speed)
    seg = plan.segments[p.segment]
    tr = seg.trajectory
    v_end = robot.jacobian(tr.q[-1], point=robot.pivot_point)[:3] @ tr.qd[-1]
    assert np.linalg.norm(v_end - p.v_star) <= 1e-3 * np.linalg.norm(p.v_star)
    # the accepted direction range of sec. VI-A
    assert 0.5 <= abs(p.cos_phi) <= 1.0
    assert np.sign(p.cos_phi) == np.sign(p.theta_d - p.theta0)


@pytest.mark.parametrize("name", list(EXPECTED))
def test_resimulated_swing_lands_within_delta(plans, name):
    scene = load_scene(name)
    p = plans[name].pivot
    theta_f = float(rest_angle(scene.object.params, p.theta0, p.omega0, p.d, p.g_p, p.alpha))
    assert theta_f == pytest.approx(p.theta_f, abs=1e-6)
    assert abs(theta_f - p.theta_d) <= scene.integration.delta


@pytest.mark.parametrize("name", list(EXPECTED))
def test_trajectories_within_limits_and_collision_free(plans, name):
    plan = plans[name]
    scene = load_scene(name)
    robot = _robot(scene)
    checker = scene.collision_checker(robot)
    t_prev = 0.0
    for k, seg in enumerate(plan.segments):
        tr = seg.trajectory
        assert tr.feasible
        assert seg.t_start >= t_prev - 1e-12  # a segment after a pivot waits for the swing
        t_prev = seg.t_start + tr.duration
        assert np.all(np.abs(tr.qd) <= robot.velocity_limits * 1.01)
        assert np.all(np.abs(tr.qdd) <= robot.acceleration_limits * 1.01)
        assert np.all(tr.q >= robot.lower - 1e-9) and np.all(tr.q <= robot.upper + 1e-9)
        assert np.allclose(tr.qd[0], 0.0)  # every segment starts at rest
        for q in tr.q[:: max(1, len(tr.q) // 60)]:
            assert checker.is_free(q, object_angle=seg.object_angle)
        if not seg.ends_with_pivot:
            assert np.allclose(tr.qd[-1], 0.0, atol=1e-9)  # the last segment ends at rest
        else:
            assert k == plan.pivot.segment
    if plan.strategy == "split":
        # the object changed angle at the pivot; the last segment carries it
        assert plan.segments[-1].object_angle == pytest.approx(plan.pivot.theta_f)
        assert plan.pivot.t_stop < plan.duration


def _check_split_timeline(plan, robot):
    """Segment k+1 starts after the pivot's release, once the swing has settled and the
    fingers have closed; Plan.duration reaches the last rest; both as the files say."""
    delay = robot.finger_delay
    assert delay > 0
    for p in plan.pivots:
        seg, nxt = plan.segments[p.segment], plan.segments[p.segment + 1]
        t_release = p.t_stop if p.stop is None else seg.t_start + p.stop.t_release
        swing_end = t_release + (float(p.stop.predicted_t[-1]) - p.stop.t_release
                                 if p.stop is not None else 0.0)
        assert p.t_rest > t_release  # the swing takes time under every stop model
        assert p.t_rest >= swing_end - 1e-12 and p.t_rest >= p.t_stop
        assert nxt.t_start >= p.t_rest + delay - 1e-12
        assert nxt.t_start == pytest.approx(max(p.t_rest, p.t_stop) + delay, abs=1e-12)
        (grip,) = nxt.gripper_events
        assert grip.what == "grip" and nxt.t_start + grip.time == pytest.approx(
            max(p.t_rest, p.t_stop))
    last = plan.segments[-1]
    assert plan.duration == pytest.approx(max(last.t_start + last.duration,
                                              max(p.t_rest for p in plan.pivots)))
    assert plan.duration > sum(s.duration for s in plan.segments)


def test_split_timeline_waits_for_the_swing_and_the_grip(plans, tmp_path):
    """exp3's split (paper stop model): the rest of the path starts after the swing has
    settled and the fingers have closed, Plan.duration includes the waits, and plan.json and
    the trajectory files give the same clock."""
    from jaxpivot.task.output import write_plan

    plan = plans["exp3"]
    robot = _robot(load_scene("exp3"))
    _check_split_timeline(plan, robot)
    write_plan(plan, robot, tmp_path / "out", figures=False)
    doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert doc["duration"] == pytest.approx(plan.duration)
    assert doc["pivots"][0]["t_rest"] == pytest.approx(plan.pivot.t_rest)
    for k, seg in enumerate(plan.segments):
        tj = json.loads((tmp_path / "out" / f"trajectory_{k}.json").read_text())
        assert tj["t_start"] == doc["segments"][k]["t_start"] == pytest.approx(seg.t_start)
        assert tj["t_end"] == pytest.approx(doc["segments"][k]["t_end"])
        assert tj["t_end"] == pytest.approx(seg.t_start + seg.duration)


def test_braking_split_timeline_waits_for_the_swing_and_the_grip():
    """The same timeline under the braking stop model (the swing continues after the arm has
    come to rest: the next segment waits for its predicted end, then for the grip)."""
    plan = default_plan("exp3")
    assert plan.strategy == "split" and plan.pivot.stop is not None
    _check_split_timeline(plan, _robot(load_scene("exp3")))


def test_waypoint_attempts_and_fallbacks_are_recorded(plans):
    exp2 = plans["exp2"]
    assert exp2.waypoints and exp2.waypoints[-1].status == "used"
    assert any("direction check failed" in f for f in exp2.fallbacks)
    exp3 = plans["exp3"]
    assert exp3.waypoints and all(w.status != "used" for w in exp3.waypoints)
    assert any("direct path" in f for f in exp3.fallbacks)
    assert plans["exp1"].fallbacks == ()


def test_plan_summary_is_json(plans):
    text = json.dumps(plans["exp2"].summary())
    back = json.loads(text)
    assert back["strategy"] == "waypoint"
    assert back["pivots"][0]["d"] == pytest.approx(plans["exp2"].pivot.d)


def _variant(tmp_path, name, edit):
    src = load_scene(name).path.read_text()
    path = tmp_path / f"{name}_variant.toml"
    path.write_text(edit(src))
    return path


def test_unreachable_goal_fails_clearly_and_writes_nothing(tmp_path):
    from jaxpivot.cli.app import main

    def far(text):
        return text.replace("position = [0.65, -0.2, 0.10]", "position = [2.5, -0.2, 0.10]")

    bad = _variant(tmp_path, "exp2", far)
    with pytest.raises(UnreachablePoseError):
        plan_task(bad)
    out = tmp_path / "out"
    assert main(["plan", str(bad), "--out", str(out)]) == 1
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".jaxpivot-")]


def test_impossible_rotation_fails_with_the_fallbacks():
    # no finger distance holds the object at 0 deg against gravity with a weak grip set
    weak = load_scene("exp1").object.params.replace(sigma_k=2.0)
    with pytest.raises(TaskInfeasibleError) as err:
        plan_task("exp1", allow_split=False, method="refine", params=weak, stop_model="paper")
    assert "tried" in str(err.value) and "no action" in str(err.value)
    assert isinstance(err.value, JaxPivotError)
    with pytest.raises(TaskInfeasibleError) as err:  # the braking model says it its own way
        plan_task("exp1", allow_split=False, params=weak, finger_distances="paper")
    assert "tried" in str(err.value) and "no release" in str(err.value)
    # a continuous finger distance tight enough to hold 0 deg exists (below 9 mm), but the
    # carrying grip (d_hold 12 mm) cannot hold this object
    with pytest.raises(TaskInfeasibleError) as err:
        plan_task("exp1", allow_split=False, params=weak)
    assert "carrying grip slips" in str(err.value)


def test_cli_plan_writes_files(tmp_path):
    from jaxpivot.cli.app import main

    out = tmp_path / "exp1"
    assert main(["plan", "exp1", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"plan.json", "trajectory_0.json", "trajectory_0.csv", "joints.png", "speed.png",
            "swing.png"} <= names  # fmt: skip
    k = json.loads((out / "plan.json").read_text())["pivots"][0]["segment"]  # exp1: 2, a flick
    data = json.loads((out / f"trajectory_{k}.json").read_text())
    assert data["final_velocity_nonzero"] is False  # the braking stop model ends at rest
    assert data["gripper_events"][0]["what"] == "release"


def test_strategy_is_a_string_enum_written_as_its_value(plans):
    from jaxpivot.task.algorithm1 import Strategy

    for name, (strategy, *_) in EXPECTED.items():
        assert plans[name].strategy is Strategy(strategy)
        assert json.loads(json.dumps(plans[name].summary()))["strategy"] == strategy
    assert [s.value for s in Strategy] == ["direct", "waypoint", "split", "carry"]


class _StageRecorder:
    """Stands in for a progress bar: records each update's note."""

    def __init__(self, total, desc):
        self.total, self.desc, self.notes = total, desc, []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    def update(self, k=1, note=""):
        assert k == 1
        self.notes.append(note)


def _record_stages(monkeypatch, name, **kw):
    import jaxpivot.task.algorithm1 as algorithm1

    bars = []

    def fake_progress(total, desc="", **_):
        bars.append(_StageRecorder(total, desc))
        return bars[-1]

    monkeypatch.setattr(algorithm1, "progress", fake_progress)
    plan = plan_task(name, **kw)
    (bar,) = bars
    assert bar.desc == f"plan {name}"
    return plan, bar.notes


def test_planner_stages_on_the_progress_bar(plans, monkeypatch):
    # exp1: the direct Cartesian line, timed to pivot at P_f (the probe, then v*)
    plan, notes = _record_stages(monkeypatch, "exp1", stop_model="paper")
    assert plan.pivot.omega0 == plans["exp1"].pivot.omega0  # recording changes nothing
    assert notes == ["start and goal (IK)", "direct", "direct: path",
                     "direct: timing (fastest stop)", "direct: action", "direct: timing",
                     "done: direct"]  # fmt: skip
    # the braking stop model: the rest-to-rest timing, the family of release speeds, a
    # screened release on each of its three members, then the chosen one's in full
    # then the flick at the stop pose (its carry, each candidate's back-off and release)
    _, notes = _record_stages(monkeypatch, "exp1")
    assert notes[:9] == ["start and goal (IK)", "direct", "direct: path",
                         "direct: timing (rest to rest)", "direct: timing (release speeds)",
                         *["direct: release (screen)"] * 3, "direct: release"]
    assert notes[9] == "direct: flick carry" and "direct: flick back-off" in notes
    assert notes[-1] == "done: direct"
    # exp3: direct and waypoints fail, then each split candidate P_i and the last segment
    plan, notes = _record_stages(monkeypatch, "exp3", stop_model="paper")
    assert plan.strategy == "split" and plan.pivot.d == plans["exp3"].pivot.d
    assert notes[:3] == ["start and goal (IK)", "direct", "direct: path"]
    assert "split (eq. 12) of the direct path" in notes and notes[-1] == "done: split"
    after = notes[notes.index("split (eq. 12) of the direct path"):]
    candidates = [n for n in after if n.startswith("split candidate P_") and ":" not in n]
    assert candidates and any(n.endswith(": action") for n in after)
    assert any(n.startswith("split P_") and n.endswith("last segment") for n in after)
    for n in notes[1:notes.index("split (eq. 12) of the direct path")]:
        assert n.startswith(("direct", "waypoint eq11", "waypoint up")), n


def test_plan_progress_goes_to_stderr_only_when_enabled(plans, capfd, monkeypatch):
    monkeypatch.setenv("JAXPIVOT_PROGRESS", "1")
    plan_task("exp1")
    out = capfd.readouterr()
    assert "plan exp1" in out.err and "done: direct" in out.err
    assert out.out == ""
    for setting in ("0", None):  # off, and not a terminal (pytest captures stderr)
        if setting is None:
            monkeypatch.delenv("JAXPIVOT_PROGRESS")
        else:
            monkeypatch.setenv("JAXPIVOT_PROGRESS", setting)
        plan_task("exp1")
        out = capfd.readouterr()
        assert out.err == "" and out.out == ""


def test_bad_scene_values_fail_before_planning():
    import dataclasses

    from jaxpivot.errors import InvalidInputError, NotHeldError
    from jaxpivot.task.scene_records import Target

    scene = load_scene("exp2")
    pose = np.array(scene.goal.pose)
    pose[0, 3] = np.nan
    with pytest.raises(InvalidInputError, match="goal"):
        plan_task(dataclasses.replace(scene, goal=Target(pose=pose)))
    with pytest.raises(InvalidInputError, match=r"theta_d must be a finite angle \(rad\), got nan"):
        plan_task(dataclasses.replace(scene, theta_d=float("nan")))
    # a d0 at which the scene's finger distances (0.0171-0.0187 m) no longer hold the object
    loose = scene.object.params.replace(d0=0.018)
    with pytest.raises(NotHeldError, match=r"each must be < d0 = 0.018 m") as err:
        plan_task(scene, params=loose)
    assert "0.0183" in str(err.value) and "0.0179" not in str(err.value)
    # the call's own values: one-line errors, not int()'s ValueError or an attribute error
    for kw, words in (({"seed": "x"}, "seed must be an integer >= 1, got 'x'"),
                      ({"seed": 0}, "seed must be an integer >= 1, got 0"),
                      ({"time_limit": float("nan")}, "time_limit must be a finite time > 0 s"),
                      ({"time_limit": "5"}, "time_limit must be a finite time"),
                      ({"params": {"mu": 1.0}}, "params must be ObjectParams or None"),
                      ({"robot": "baxter"}, "robot must be a loaded Robot .* got str")):
        with pytest.raises(InvalidInputError, match=words):
            plan_task(scene, **kw)


# ---------------------------------------------------------------------------------------------
# the plan and demo commands: bad options and output folders fail at once, in one line


@pytest.fixture
def no_planning(monkeypatch):
    """Replace the planner: the list of its calls (a bad command must make none)."""
    import jaxpivot.task.algorithm1 as algorithm1

    calls = []

    def planner(*args, **kwargs):
        calls.append(args)
        raise AssertionError("the planner ran")

    monkeypatch.setattr(algorithm1, "plan_task", planner)
    return calls


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_cli_existing_file_as_out_fails_before_planning(tmp_path, capsys, no_planning):
    from jaxpivot.cli.app import main

    f = tmp_path / "taken"
    f.write_text("not a folder")
    assert main(["plan", "exp1", "--out", str(f)]) == 2
    assert "existing file" in _one_line(capsys)
    assert main(["demo", "--out", str(f), "--no-sim"]) == 2
    assert "existing file" in _one_line(capsys)
    assert no_planning == [] and f.read_text() == "not a folder"


@pytest.mark.parametrize("argv, words", [
    (["plan", "exp1", "--out", "x", "--seed", "0"], "--seed"),
    (["plan", "exp1", "--out", "x", "--seed", "-3"], ">= 1"),
    (["plan", "exp1", "--out", "x", "--seed", "one"], "--seed"),
    (["plan", "exp1", "--out", "x", "--method", "best"], "--method"),
    (["plan", "exp1", "--out", "x", "--strategy-order", "theirs"], "--strategy-order"),
    (["plan", "exp1", "--out", "x", "--split-rule", "best"], "--split-rule"),
    (["plan", "exp1", "--out", "x", "--waypoint-retry", "both"], "--waypoint-retry"),
    (["plan", "exp1", "--out", "x", "--replans", "11"], "in [0, 10]"),
    (["plan", "exp1"], "--out"),
    (["demo", "--n", "0"], "--n"),
    (["demo", "--seed", "-1"], ">= 0"),
    (["demo", "--n", "many"], "--n"),
])  # fmt: skip
def test_cli_bad_options_one_line_exit_2(argv, words, capsys, no_planning):
    from jaxpivot.cli.app import main

    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's exit (a main that returns the code is fine too)
        code = stop.code
    assert code == 2
    line = _one_line(capsys)
    assert line.startswith(f"jaxpivot {argv[0]}: error:") and words in line
    assert no_planning == []


def test_cli_plan_passes_the_choices_on(tmp_path, monkeypatch):
    import jaxpivot.task.algorithm1 as algorithm1
    from jaxpivot.cli.app import main

    seen = {}

    def planner(scene, **kw):
        seen.update(kw)
        raise TaskInfeasibleError("stop here")

    monkeypatch.setattr(algorithm1, "plan_task", planner)
    main(["plan", "exp1", "--out", str(tmp_path / "o"), "--strategy-order", "paper",
          "--waypoint-retry", "union", "--split-rule", "eq12", "--replans", "0"])
    st = seen["options"].strategy  # the flags become a PlanOptions (tests/test_options.py)
    assert (st.strategy_order, st.waypoint_retry, st.split_rule, st.replans) == (
        "paper", "union", "eq12", 0)


@pytest.mark.parametrize("scenes, words", [("", "at least one"), ("exp1,exp1", "twice"),
                                           ("exp1,no_such_scene", "no_such_scene")])
def test_cli_demo_bad_scenes_fail_before_planning(tmp_path, scenes, words, capsys, no_planning):
    from jaxpivot.cli.app import main

    out = tmp_path / "demo"
    assert main(["demo", "--scenes", scenes, "--out", str(out), "--no-sim"]) == 2
    assert words in _one_line(capsys)
    assert no_planning == [] and not out.exists()


def test_cli_plan_refuses_a_full_folder_unless_forced(tmp_path, capsys, monkeypatch):
    import jaxpivot.task.algorithm1 as algorithm1
    from jaxpivot.cli.app import main

    out = tmp_path / "exp1"
    (out).mkdir()
    (out / "trajectory_7.csv").write_text("stale")  # of an earlier plan
    (out / "notes.txt").write_text("mine")
    calls = []
    real = algorithm1.plan_task
    monkeypatch.setattr(algorithm1, "plan_task", lambda *a, **k: calls.append(a) or real(*a, **k))
    assert main(["plan", "exp1", "--out", str(out)]) == 2
    assert "--force" in _one_line(capsys) and calls == []
    assert main(["plan", "exp1", "--out", str(out), "--force"]) == 0 and len(calls) == 1
    names = {p.name for p in out.iterdir()}
    assert "trajectory_7.csv" not in names and (out / "notes.txt").read_text() == "mine"
    assert {"plan.json", "trajectory_0.json", "joints.png"} <= names
    assert "-0.00 " not in capsys.readouterr().out


def test_printed_numbers_have_no_negative_zero_or_nan():
    from jaxpivot.cli._common import fmt
    from jaxpivot.cli.demo import SIM_HEAD, SIM_SPECS, _sim_cells, _table

    assert fmt(-0.00001, ".4f") == "0.0000" and fmt(-0.00001, "+.3f") == "0.000"
    assert fmt(-0.5, "+.3f") == "-0.500" and fmt(0.5, "+.3f") == "+0.500"
    assert fmt(float("nan")) == fmt(None) == fmt(float("inf")) == "none"
    row = dict(scene="exp1", policy="full", method="robust", success_rate=0.93,
               perceived_success_rate=0.99, within_5deg=1.0, repivot_rate=0.0,
               median_error_deg=-1e-9, d=0.0171, omega0=float("nan"))  # fmt: skip
    text = _table(SIM_HEAD, [_sim_cells(row)], SIM_SPECS)
    assert "-0" not in text and "nan" not in text.lower()
    head, _, values = text.splitlines()
    for unit in ("success [%]", "median error [deg]", "d [mm]", "omega0 [rad/s]"):
        assert unit in head
    assert values.split()[3:] == ["93.0", "99.0", "100.0", "0.0", "0.00", "17.1", "none"]


def test_cli_demo_writes_one_folder_and_replaces_it_only_with_force(tmp_path, capsys,
                                                                   monkeypatch):  # fmt: skip
    from jaxpivot.cli.app import main

    planned = use_default_plans(monkeypatch)  # the subject is the folder, not the planning
    out = tmp_path / "demo"
    assert main(["demo", "--scenes", "exp1", "--no-sim", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"exp1", "demo.json"}
    assert (out / "exp1" / "plan.json").exists()
    rows = json.loads((out / "demo.json").read_text())["plans"]
    assert [r["scene"] for r in rows] == ["exp1"]
    assert "d* [mm]" in capsys.readouterr().out
    (out / "exp9").mkdir()
    (out / "exp9" / "plan.json").write_text("{}")  # an earlier demo's scene: stale
    (out / "mine.txt").write_text("kept")
    assert main(["demo", "--scenes", "exp1", "--no-sim", "--out", str(out)]) == 2
    assert "not empty" in _one_line(capsys)
    assert main(["demo", "--scenes", "exp1", "--no-sim", "--out", str(out), "--force"]) == 0
    assert {p.name for p in out.iterdir()} == {"exp1", "demo.json", "mine.txt"}
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".jaxpivot-")]
    assert planned == ["exp1", "exp1"]  # the refused run planned nothing


def test_a_bad_method_is_refused_with_every_stop_model():
    for stop_model in ("braking", "impulse", "paper"):
        with pytest.raises(InvalidInputError, match="method must be one of"):
            plan_task("exp1", method="nope", stop_model=stop_model)
