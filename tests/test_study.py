"""Batch planning (jaxpivot.study): the perturbation file, and a study on 2 workers equal to
the serial one, failures included."""

import csv
import dataclasses
import math

import numpy as np
import pytest

from jaxpivot.study import (
    Perturbation,
    PerturbationFileError,
    Status,
    apply_perturbation,
    load_perturbations,
    plan_one,
    run_study,
)
from jaxpivot.task import Target, load_scene

SCENE = load_scene("exp1")
OPTIONS = dict(stop_model="paper", method="refine")  # cheap: no braking, no Monte Carlo
STUDY = {
    "seed": 11,
    "n": 18,
    "random": {"goal_offset": [0.03, 0.03, 0.02], "theta0_offset_deg": 3.0,
               "obstacle_offset": {"table": [0.0, 0.0, 0.01]}, "object_scale": {"mu": 0.2}},
    "case": [{"name": "into the table", "goal_offset": [0.0, 0.0, -0.25]},
             {"name": "out of reach", "goal_offset": [1.5, 0.0, 0.0]}],
}  # fmt: skip


def table(result, path) -> list[dict]:
    """The CSV rows as text, less the wall-clock column."""
    result.to_csv(path)
    with path.open() as f:
        return [{k: v for k, v in row.items() if k != "plan_s"} for row in csv.DictReader(f)]


def test_random_draws_are_reproducible_and_within_bounds():
    a, b = load_perturbations(STUDY, SCENE), load_perturbations(STUDY, SCENE)
    assert a == b and len(a) == 20 and a[0].name == "into the table"
    assert a[2].name == "random 000"
    goal = np.array([p.goal_offset for p in a[2:]])
    assert (np.abs(goal) <= [0.03, 0.03, 0.02]).all() and goal.std(axis=0).min() > 0.003
    th0 = np.array([p.theta0 for p in a[2:]])
    assert (np.abs(th0 - SCENE.theta0) <= math.radians(3.0) + 1e-15).all()
    mu = np.array([dict(p.object)["mu"] for p in a[2:]])
    assert (np.abs(mu / SCENE.object.params.mu - 1) <= 0.2).all()
    other = load_perturbations(dict(STUDY, seed=12), SCENE)
    assert other[2] != a[2]


def test_a_perturbation_moves_exactly_what_it_says():
    p = Perturbation("x", goal_offset=(0.01, -0.02, 0.03), theta0=0.2,
                     obstacle_offsets=(("table", (0.0, 0.0, -0.1)),), object=(("mu", 0.004),))
    sc = apply_perturbation(SCENE, p, 7)
    assert sc.name == "exp1#0007" and sc.theta0 == 0.2 and sc.theta_d == SCENE.theta_d
    np.testing.assert_allclose(sc.goal.pose[:3, 3] - SCENE.goal.pose[:3, 3], [0.01, -0.02, 0.03],
                               atol=1e-15)  # fmt: skip
    np.testing.assert_array_equal(sc.goal.pose[:3, :3], SCENE.goal.pose[:3, :3])
    np.testing.assert_allclose(sc.obstacles[0].pose[2, 3] - SCENE.obstacles[0].pose[2, 3], -0.1)
    assert sc.object.params.mu == 0.004 and sc.object.params.mass == SCENE.object.params.mass
    assert SCENE.goal.pose[0, 3] == 0.75  # the base scene is untouched


@pytest.mark.parametrize("bad, match", [
    ({"cases": []}, "unknown key 'cases'"),
    ({"n": -1}, "n: expected an integer"),
    ({}, "no scenes"),
    ({"case": [{"goal_offset": [0, 0]}]}, r"goal_offset: expected \[x, y, z\]"),
    ({"case": [{"obstacle_offset": {"shelf": [0, 0, 0]}}]}, "no obstacle 'shelf'"),
    ({"case": [{"object": {"mu": -1.0}}]}, r"object.mu: -1.0 is outside"),
    ({"case": [{"object": {"friction": 1.0}}]}, "unknown key 'friction'"),
    ({"case": [{"theta0_deg": 400.0}]}, "theta0_deg: 400.0 is outside"),
    ({"n": 2, "random": {"object_scale": {"mass": 1.5}}}, "mass: 1.5 is outside"),
])  # fmt: skip
def test_bad_perturbation_files_name_the_key(bad, match):
    with pytest.raises(PerturbationFileError, match=match):
        load_perturbations(bad, SCENE)


def test_goal_offsets_need_a_goal_position(tmp_path):
    q_goal = dataclasses.replace(SCENE, goal=Target(q=np.zeros(7)))
    with pytest.raises(PerturbationFileError, match="joint vector"):
        load_perturbations({"case": [{"goal_offset": [0.0, 0.0, 0.1]}]}, q_goal)
    (tmp_path / "p.toml").write_text("n = [1")
    with pytest.raises(PerturbationFileError, match="not valid TOML"):
        load_perturbations(tmp_path / "p.toml", SCENE)


@pytest.fixture(scope="module")
def serial():
    return run_study(SCENE, load_perturbations(STUDY, SCENE), workers=1, plan_options=OPTIONS)


def test_serial_study_keeps_failures_with_their_reason(serial):
    rows = serial.rows
    assert [r.index for r in rows] == list(range(20))
    assert rows[0].status == Status.FAILED and rows[0].reason.startswith("GoalInCollisionError")
    assert rows[1].status == Status.FAILED and "UnreachablePoseError" in rows[1].reason
    assert serial.count(Status.OK) == 18 and serial.count(Status.ERROR) == 0
    for r in rows[2:]:
        # the plan's predicted rest angle is within the scene's tolerance of theta_d
        assert r.success and abs(math.radians(r.theta_f_deg)) <= SCENE.integration.delta
        assert r.strategy == "direct" and r.duration_s > 0 and r.d in SCENE.integration.d_set


def test_two_workers_give_the_serial_table(serial, tmp_path):
    two = run_study(SCENE, load_perturbations(STUDY, SCENE), workers=2, plan_options=OPTIONS)
    assert two.workers == 2
    assert table(two, tmp_path / "two.csv") == table(serial, tmp_path / "one.csv")


def test_a_defect_is_kept_as_an_error_row():
    p = Perturbation("as is")
    row = plan_one(SCENE, p, 0, {"no_such_option": 1})  # a TypeError inside plan_task
    assert row.status == Status.ERROR and row.reason.startswith("TypeError")
    row = plan_one(SCENE, p, 0, dict(OPTIONS, method="nope"))  # refused by the library
    assert row.status == Status.FAILED and "nope" in row.reason
    with pytest.raises(ValueError, match="workers"):
        run_study(SCENE, [p], workers=0)


def test_cli_study_writes_the_table(tmp_path, capsys):
    from jaxpivot.cli.app import main

    (tmp_path / "p.toml").write_text('[[case]]\nname = "as is"\n[[case]]\nname = "low"\n'
                                     "goal_offset = [0.0, 0.0, -0.25]\n")  # fmt: skip
    out = tmp_path / "t" / "study.csv"
    rc = main(["study", "exp1", "--perturb", str(tmp_path / "p.toml"), "--stop-model", "paper",
               "--method", "refine", "--out", str(out)])  # fmt: skip
    assert rc == 0
    rows = list(csv.DictReader(out.open()))
    assert [r["status"] for r in rows] == ["ok", "failed"] and rows[0]["strategy"] == "direct"
    assert "1 planned" in capsys.readouterr().out
    assert main(["study", "exp1", "--perturb", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_a_carry_plan_counts_as_a_success():
    # theta0 = theta_d: the planner carries the object without a pivot; the study's row says
    # it arrived at the wanted angle (it used to say success=False for want of a pivot event)
    import math
    import types

    from jaxpivot.study.batch import _plan_fields
    from jaxpivot.task.scene import load_scene

    scene = load_scene("exp1")
    carry = types.SimpleNamespace(pivots=(), strategy="carry", duration=1.5)
    same = dataclasses.replace(scene, theta0=scene.theta_d)
    row = _plan_fields(carry, same)
    assert row["success"] is True and row["n_pivots"] == 0
    assert row["theta_f_deg"] == pytest.approx(math.degrees(scene.theta_d), abs=1e-12)
