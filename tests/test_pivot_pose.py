"""The split's pivot pose turned so that gravity helps (issue 28 part 2, the paper's sec. VII).

* the scene key ``[integration] pivot_orientation_tolerance_deg``: read into radians, 0 by
  default, refused outside [0, 180] deg, NaN, a string, and misspelt;
* the turns (:func:`jaxpivot.task.pivot_pose.pivot_turns`) against the closed form: after a
  full turn the object's theta_d axis points straight down, so alpha = pi - theta_d (eq. 1's
  stable equilibrium at theta_d) and g_p = |g|; a tolerance below the needed angle turns by the
  tolerance, and leaves the rest of the angle as the hanging error; the pivot point stays put;
* the tilted turns against the closed form: alpha = pi - theta_d, g_p = |g| cos(tilt);
* exp3 as shipped (180 deg) pivots at a turned pose whose equilibrium is theta_d, the likeliest
  of the solved turns (a tilted one, beside a hanging one), with a higher success estimate
  than in the path's orientation; at 0 the plan is the one without
  any turned candidate; the turned tries are in ``Plan.attempts`` and the plan's text;
* a turned pose whose every IK solution puts the held object into an obstacle is refused,
  recorded as a failed ``pivot_pose`` attempt naming the collision.
Angles in rad unless named _deg.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from test_scene import MINIMAL, write

from jaxpivot.errors import SceneFileError
from jaxpivot.task.pivot_pose import TILTS, YAWS, pivot_turns, turned_pose
from jaxpivot.task.scene import load_scene

SCENES = Path(__file__).resolve().parents[1] / "robots" / "baxter" / "scenes"
KEY = "pivot_orientation_tolerance_deg"
G = np.array([0.0, 0.0, -9.81])


def _with(line: str) -> str:
    return MINIMAL.replace("[planner]\n", f"[integration]\n{line}\n[planner]\n", 1)


# -- the scene key -----------------------------------------------------------------------------


def test_the_key_is_read_in_degrees_and_defaults_to_zero(tmp_path):
    s = load_scene(write(tmp_path, _with(f"{KEY} = 45.0")))
    assert s.integration.pivot_orientation_tolerance == pytest.approx(math.radians(45.0))
    assert load_scene(write(tmp_path, MINIMAL)).integration.pivot_orientation_tolerance == 0.0
    # exp2's cup insertion fixes the pose; exp3's placement leaves P_i free
    assert load_scene(SCENES / "exp2.toml").integration.pivot_orientation_tolerance == 0.0
    assert load_scene(SCENES / "exp3.toml").integration.pivot_orientation_tolerance > 0.0


@pytest.mark.parametrize("value, words", [
    ("-5.0", ["[0, 180]", "-5.0"]),
    ("190.0", ["outside", "180"]),
    ("nan", ["finite"]),
    ('"all"', ["must be a number"]),
])  # fmt: skip
def test_the_key_refuses_what_is_not_an_angle_in_range(tmp_path, value, words):
    with pytest.raises(SceneFileError) as e:
        load_scene(write(tmp_path, _with(f"{KEY} = {value}")))
    assert "[integration]" in str(e.value) and KEY in str(e.value)
    for w in words:
        assert w in str(e.value)


def test_an_unknown_or_radian_spelling_of_the_key_is_refused(tmp_path):
    with pytest.raises(SceneFileError, match=f"write '{KEY}'"):
        load_scene(write(tmp_path, _with("pivot_orientation_tolerance = 1.0")))
    with pytest.raises(SceneFileError, match="did you mean"):
        load_scene(write(tmp_path, _with("pivot_orientation_tolerence_deg = 10.0")))


def test_the_key_goes_through_the_plan_files_scene_record(tmp_path):
    from jaxpivot.task.scene_json import scene_from_dict, scene_to_dict

    s = load_scene(write(tmp_path, _with(f"{KEY} = 120.0")))
    d = scene_to_dict(s)
    back = scene_from_dict(d)
    assert back.integration.pivot_orientation_tolerance == pytest.approx(math.radians(120.0))
    del d["integration"]["pivot_orientation_tolerance"]  # a plan file written before the key
    assert scene_from_dict(d).integration.pivot_orientation_tolerance == 0.0


# -- the turns, against the closed form ---------------------------------------------------------


def _frame(rx: float, ry: float, rz: float) -> np.ndarray:
    """A rotation (3, 3) from fixed-axis roll, pitch, yaw (rad): Rz Ry Rx."""
    cx, sx, cy, sy, cz, sz = (f(a) for a in (rx, ry, rz) for f in (math.cos, math.sin))
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@pytest.mark.parametrize("theta_d_deg", [90.0, 0.0, -30.0])
def test_a_full_turn_hangs_the_object_at_theta_d(theta_d_deg):
    """alpha = pi - theta_d and g_p = 9.81 after the hanging turns (every yaw), the axis at
    theta_d straight down; the first turn is the shortest, its angle the angle between that
    axis and down; a yaw keeps the object hanging and costs a larger rotation."""
    from jaxpivot.arm.transmission import gravity_in_plane

    R = _frame(0.3, -1.1, 2.0)
    th = math.radians(theta_d_deg)
    u = R @ np.array([math.cos(th), math.sin(th), 0.0])
    need = math.acos(-u[2])
    turns = pivot_turns(R, th, G, math.pi)
    hang = [t for t in turns if t.label.startswith("hang")]
    assert len(hang) == 1 + len(YAWS) and turns[-1].label == "half"
    assert hang[0].angle == pytest.approx(need, abs=1e-9)
    for t in hang:
        assert t.hang_error < 1e-6
        assert t.g_p == pytest.approx(9.81, abs=1e-9)
        assert math.cos(t.alpha - (math.pi - th)) == pytest.approx(1.0, abs=1e-12)
        assert gravity_in_plane(t.rotation @ R, G) == pytest.approx((t.g_p, t.alpha), abs=1e-12)
        np.testing.assert_allclose(t.rotation @ t.rotation.T, np.eye(3), atol=1e-12)
        assert t.angle >= hang[0].angle - 1e-9
    assert turns[-1].angle == pytest.approx(0.5 * need, abs=1e-9)


@pytest.mark.parametrize("theta_d_deg", [90.0, 0.0, -30.0])
def test_the_tilted_turns_keep_the_equilibrium_at_theta_d_with_weaker_gravity(theta_d_deg):
    """The hanging pose tilted by b about its horizontal in-plane axis across the object:
    alpha = pi - theta_d still (the equilibrium at theta_d), g_p = |g| cos b, the object's
    theta_d axis b from straight down (in the vertical plane through it), the pivot's plane
    normal b from horizontal; family "tilt", tried after the hanging turns, before the half."""
    from jaxpivot.arm.transmission import gravity_in_plane

    R = _frame(0.3, -1.1, 2.0)
    th = math.radians(theta_d_deg)
    turns = pivot_turns(R, th, G, math.pi)
    tilts = [t for t in turns if t.family == "tilt"]
    assert len(TILTS) >= 2 and [t.label for t in tilts] == \
        [f"tilt {math.degrees(b):+.0f} deg" for b in TILTS]  # fmt: skip
    labels = [t.label for t in turns]
    assert labels.index(tilts[0].label) > max(i for i, t in enumerate(turns) if t.family == "hang")
    assert turns[-1].family == "half"
    hang = turns[0].rotation @ R
    for b, t in zip(TILTS, tilts, strict=True):
        assert 0.0 < abs(b) < math.pi / 2
        assert t.g_p == pytest.approx(9.81 * math.cos(b), abs=1e-9)
        assert math.cos(t.alpha - (math.pi - th)) == pytest.approx(1.0, abs=1e-12)
        assert t.hang_error == pytest.approx(abs(b), abs=1e-9)
        assert gravity_in_plane(t.rotation @ R, G) == pytest.approx((t.g_p, t.alpha), abs=1e-12)
        Rt = t.rotation @ R
        assert Rt[:, 2] @ G / 9.81 == pytest.approx(math.sin(abs(b)), abs=1e-9) or \
            -Rt[:, 2] @ G / 9.81 == pytest.approx(math.sin(abs(b)), abs=1e-9)  # fmt: skip
        # the axis across the object stays where the hanging pose had it
        across = np.array([-math.sin(th), math.cos(th), 0.0])
        np.testing.assert_allclose(Rt @ across, hang @ across, atol=1e-12)
        np.testing.assert_allclose(t.rotation @ t.rotation.T, np.eye(3), atol=1e-12)
    # opposite tilts: the same field, the object's axis to either side of the vertical
    assert tilts[0].g_p == pytest.approx(tilts[1].g_p, abs=1e-12)
    u = [t.rotation @ R @ np.array([math.cos(th), math.sin(th), 0.0]) for t in tilts[:2]]
    assert np.linalg.norm(u[0] - u[1]) > 0.5


def test_no_tilts_where_the_tolerance_cannot_hang_the_object():
    R = _frame(0.3, -1.1, 2.0)
    need = math.acos(-(R @ np.array([0.0, 1.0, 0.0]))[2])
    assert not [t for t in pivot_turns(R, math.pi / 2, G, 0.4 * need) if t.family == "tilt"]


def test_a_tolerance_below_the_needed_angle_turns_by_the_tolerance():
    R = _frame(0.3, -1.1, 2.0)
    th = math.radians(90.0)
    need = math.acos(-(R @ np.array([0.0, 1.0, 0.0]))[2])
    tol = 0.4 * need
    turns = pivot_turns(R, th, G, tol)
    assert [t.label for t in turns] == ["toward hanging", "half"]  # no yaws: it cannot hang
    assert turns[0].angle == pytest.approx(tol, abs=1e-9)
    assert turns[0].hang_error == pytest.approx(need - tol, abs=1e-9)
    assert turns[1].angle == pytest.approx(0.5 * tol, abs=1e-9)
    assert all(t.angle <= tol + 1e-9 for t in turns)


def test_no_turn_at_zero_tolerance_or_when_the_object_already_hangs():
    R = _frame(0.3, -1.1, 2.0)
    assert pivot_turns(R, 1.0, G, 0.0) == []
    hanging = np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # plane y = down
    assert pivot_turns(hanging, math.pi / 2, G, math.pi) == []


@pytest.fixture(scope="module")
def exp3():
    from jaxpivot.arm.robot import shared_robot

    scene = load_scene(SCENES / "exp3.toml")
    return scene, shared_robot(scene.robot, scene.arm)


def test_the_turned_pose_keeps_the_pivot_point_and_ik_gives_the_predicted_field(exp3):
    scene, robot = exp3
    q = np.asarray(scene.start.value, float)
    turn = pivot_turns(robot.plane_frame(q)[:3, :3], scene.theta_d, robot.gravity, math.pi)[0]
    q2 = robot.ik(turned_pose(robot, q, turn), q_seed=q)
    np.testing.assert_allclose(robot.plane_frame(q2)[:3, 3], robot.plane_frame(q)[:3, 3],
                               atol=1e-4)  # fmt: skip
    g_p, alpha = robot.gravity_in_plane(q2)
    assert g_p == pytest.approx(9.81, abs=1e-3)
    assert math.degrees(alpha) == pytest.approx(90.0, abs=0.1)  # pi - theta_d


def test_a_turned_pose_whose_object_collides_is_refused(exp3, monkeypatch):
    """A box where the object hangs after the turn at exp3's start: every IK solution puts
    the held object into it, so each hanging try fails before any run-up or action, recorded
    as a failed pivot_pose attempt naming the object's collision; the pose as it is stays
    free. (The run-up planner is replaced by one that records its calls and refuses.)"""
    from jaxpivot.task import algorithm2
    from jaxpivot.task._context import CandidateFailed, PlanningContext
    from jaxpivot.task.scene_records import ObstacleKind, ObstacleSpec

    scene, robot = exp3
    q = np.asarray(scene.start.value, float)
    pose = np.eye(4)
    pose[:3, 3] = robot.plane_frame(q)[:3, 3] + np.array([0.0, 0.0, -0.12])  # below the pivot
    box = ObstacleSpec("block", ObstacleKind.BOX, pose, size=np.array([0.14, 0.14, 0.14]))
    integ = dataclasses.replace(scene.integration, pivot_orientation_tolerance=math.pi)
    sc = dataclasses.replace(scene, obstacles=scene.obstacles + (box,), integration=integ)
    checker = sc.collision_checker(robot)
    assert checker.is_free(q, object_angle=scene.theta0)
    ctx = PlanningContext(sc, robot, checker, sc.object.params, "robust", 1, 0.5,
                          integ.cos_phi_range, integ.h, 100, {})  # fmt: skip
    asked = []

    def refuse(ctx, q_a, q_b, theta, **kw):
        asked.append(np.asarray(q_b, float))
        raise CandidateFailed("no run-up in this test")

    monkeypatch.setattr(algorithm2, "plan_segment_path", refuse)
    reasons: list[str] = []
    found = algorithm2._turned_candidates(ctx, np.vstack([q, q]), [1], reasons)
    assert found == []
    hangs = [a for a in ctx.attempts if "(hang" in a.base]
    assert len(hangs) == 1 + len(YAWS)  # none got through to be solved
    for a in hangs:
        assert a.status == "failed" and a.strategy == "pivot_pose" and a.point == 1
        assert a.success is None and a.g_p == pytest.approx(9.81)
        assert "unreachable" in a.reason or "block-grasped_object" in a.reason, a.reason
    # the shortest hanging turn is reachable here without the box (test above): it collides
    assert hangs[0].base.endswith("(hang)") and "block-grasped_object" in hangs[0].reason
    # only poses that passed the check were given a run-up, each one collision-free
    for q_t in asked:
        assert checker.is_free(q_t, object_angle=scene.theta0)
    assert len(asked) == sum("no run-up" in a.reason for a in ctx.attempts)
    assert all(r.startswith("P_1 turned") for r in reasons)


# -- exp3 planned: the shipped tolerance beside 0 -----------------------------------------------


@pytest.fixture(scope="module")
def exp3_plans(exp3):
    """exp3 planned as shipped (180 deg) and with the tolerance set to 0, same run."""
    from jaxpivot.task.algorithm1 import plan_task

    scene, robot = exp3
    off = dataclasses.replace(scene, integration=dataclasses.replace(
        scene.integration, pivot_orientation_tolerance=0.0))
    return plan_task(scene, robot=robot), plan_task(off, robot=robot)


def test_exp3_turns_its_pivot_pose_so_that_gravity_pulls_toward_theta_d(exp3, exp3_plans):
    """The shipped exp3 pivots at a turned pose with eq. 1's equilibrium at theta_d
    (alpha = pi - theta_d = +90 deg), the split's likeliest candidate among the solved turns:
    a tilted pose (g_p = 9.81 cos 45 deg: its weaker pull needs a tighter grip, further from
    d0); the hanging one (g_p = 9.81) lands only with grips the finger error opens past d0
    and is refused. Its attempt
    holds the pivot's g_p, alpha and success estimate, which beats the estimate in the path's
    orientation (the tolerance-0 plan) and every other solved turn; every turn tried is
    recorded."""
    from jaxpivot.task.pivot_pose import TILTS

    scene, robot = exp3
    turned, flat = exp3_plans
    p = turned.pivots[0]
    assert turned.strategy == "split"
    assert math.degrees(p.alpha) == pytest.approx(180.0 - math.degrees(scene.theta_d), abs=0.1)
    np.testing.assert_allclose(robot.gravity_in_plane(p.q_stop), (p.g_p, p.alpha), atol=1e-9)
    tries = [a for a in turned.attempts if a.strategy == "pivot_pose"]
    used = [a for a in tries if a.status == "used"]
    assert len(used) == 1
    solved = [a for a in tries if a.success is not None]
    assert any("(tilt" in a.base for a in solved)
    # the hanging pose (g_p 9.81) lands the object only with a grip the +-0.5 mm finger error
    # opens past d0: refused, naming the widest grip allowed (d0 - 0.5 mm)
    assert any("(hang)" in a.base and a.success is None and "18.40] mm lands" in a.reason
               for a in tries)  # fmt: skip
    assert used[0].success == pytest.approx(max(a.success for a in solved))
    assert "(tilt" in used[0].base
    assert p.g_p == pytest.approx(9.81 * math.cos(TILTS[0]), abs=0.01)
    assert (used[0].g_p, used[0].alpha) == pytest.approx((p.g_p, p.alpha), abs=1e-3)
    assert used[0].success == pytest.approx(p.success_probability)
    assert 0.0 < used[0].turn_angle <= math.pi
    assert p.success_probability > flat.pivots[0].success_probability + 0.1
    assert all(a.status in ("failed", "not_better", "used") and a.base.startswith("P_")
               for a in tries)  # fmt: skip
    assert all(a.reason for a in tries if a.status != "used")
    # the path's orientation: no turned try, the pivot where gravity opposes (alpha ~ -77 deg)
    assert not [a for a in flat.attempts if a.strategy == "pivot_pose"]
    assert math.degrees(flat.pivots[0].alpha) < -60.0
    # the plan's text names the turned pose
    from jaxpivot.cli.plan import format_plan

    assert f"pivot pose: {used[0].base}" in format_plan(turned)
    assert "pivot pose" not in format_plan(flat)


def test_zero_tolerance_plans_as_without_the_turns(exp3, exp3_plans, monkeypatch):
    """At tolerance 0 the plan is the one the planner makes with no turned candidates at all
    (``pivot_turns`` stubbed out, the shipped 180 deg), in the same run: same attempts,
    pivot, release and segments."""
    from jaxpivot.task import pivot_pose
    from jaxpivot.task.algorithm1 import plan_task

    scene, robot = exp3
    _, flat = exp3_plans
    monkeypatch.setattr(pivot_pose, "pivot_turns", lambda *a, **k: [])
    bare = plan_task(scene, robot=robot)
    assert [dataclasses.astuple(a) for a in bare.attempts] == \
        [dataclasses.astuple(a) for a in flat.attempts]  # fmt: skip
    a, b = bare.pivots[0], flat.pivots[0]
    for k in ("d", "theta_f", "g_p", "alpha", "omega0"):
        assert getattr(a, k) == pytest.approx(getattr(b, k), abs=1e-9), k
    assert a.stop.t_release == pytest.approx(b.stop.t_release, abs=1e-9)
    np.testing.assert_allclose(a.q_stop, b.q_stop, atol=1e-9)
    assert [s.duration for s in bare.segments] == pytest.approx([s.duration for s in flat.segments])


def test_a_finger_error_past_d0_drops_the_object_in_simulate(exp3_plans):
    """The turned exp3 plan releases close to d0 (the object hangs: gravity needs little grip
    at theta_d), but no closer than the planning noise's finger error allows: no draw of the
    paper's +-0.5 mm opens the fingers to d0. A wider error does; simulate counts such a draw
    as a dropped object (NaN angle, NOT_HELD), as the release's Monte Carlo does, instead of
    raising."""
    import jaxpivot as jp
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.pivot.dynamics import Regime

    turned, _ = exp3_plans
    d0 = float(turned.params.d0)
    gap = d0 - turned.pivots[0].d
    assert 0.0005 < gap < 0.001  # just outside the finger error's half-width of d0
    safe = jp.simulate(turned, noise=NoiseModel.paper(), n=400, seed=321)
    assert np.isfinite(safe.theta_f).all() and safe.summary()["not_held_rate"] == 0.0
    res = jp.simulate(turned, noise=NoiseModel.paper().replace(finger_distance=gap + 0.0003),
                      n=400, seed=321)  # fmt: skip
    past = np.asarray(res.record["d"]) >= d0
    assert past.any()
    assert np.isnan(res.theta_f[past]).all() and np.isfinite(res.theta_f[~past]).all()
    assert (np.asarray(res.record["regime"])[past] == int(Regime.NOT_HELD)).all()
    assert res.summary()["not_held_rate"] == pytest.approx(past.mean())
