"""The longer run-up of the braking pivot (jaxpivot.task.runup): a back-off along the approach
line, collision-checked (shortened or refused where it would collide), timed rest to rest; a
run-up that is used is a segment of its own before the pivot segment; the option is validated."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from plans import default_plan

from jaxpivot.errors import InvalidInputError
from jaxpivot.path.check import verify_path
from jaxpivot.task import braking
from jaxpivot.task._context import CandidateFailed
from jaxpivot.task.algorithm1 import _context, _release_choices, plan_task
from jaxpivot.task.runup import MAX_RUN_UP, approach_direction, check_run_ups, run_up
from jaxpivot.task.scene_records import ObstacleKind, ObstacleSpec


@pytest.fixture()
def ctx():
    return _context("exp2", None, None, None, None, None, None, None, 300, None, "braking")


@pytest.fixture()
def sweep(ctx):
    """A 0.9 rad sweep of the shoulder and elbow from the neutral pose (free in exp2)."""
    q0 = ctx.robot.neutral.copy()
    return np.linspace(q0, q0 + np.array([0.5, 0.3, 0.0, -0.5, 0.0, 0.2, 0.0]), 12)


def _with_box(ctx, path, behind: float):
    """``ctx`` whose scene has a 4 cm box ``behind`` m back along the approach line."""
    p0 = ctx.robot.gripper_pose(path[0])[:3, 3]
    pose = np.eye(4)
    pose[:3, 3] = p0 - behind * approach_direction(ctx, path)
    box = ObstacleSpec("wall", ObstacleKind.BOX, pose, size=np.array([0.04, 0.04, 0.04]))
    scene = dataclasses.replace(ctx.scene, obstacles=tuple(ctx.scene.obstacles) + (box,))
    return dataclasses.replace(ctx, scene=scene, checker=scene.collision_checker(ctx.robot))


def _assert_valid(ctx, run, path, theta0):
    rows = run.back_path
    assert np.allclose(rows[0], path[0]) and run.back.feasible
    assert verify_path(ctx.robot, ctx.checker, rows, object_angle=theta0) is None
    _, qd, _ = run.back.sample([0.0, run.back.duration])
    assert np.allclose(qd, 0.0, atol=1e-9)
    assert braking._carry_hold(ctx, run.back, theta0) >= 0.0  # the grip holds all along
    assert np.allclose(run.pivot_path[0], rows[-1]) and np.allclose(run.pivot_path[-1], path[-1])
    assert any(np.allclose(q, path[0]) for q in run.pivot_path)  # it runs through the start


def test_a_free_back_off_runs_its_whole_length_along_the_approach_line(ctx, sweep):
    run = run_up(ctx, sweep, 0.0, 0.1)
    _assert_valid(ctx, run, sweep, 0.0)
    assert run.distance == pytest.approx(0.1, abs=1e-3) and run.shortened == ""
    p = np.array([ctx.robot.gripper_pose(q)[:3, 3] for q in run.back_path])
    u = approach_direction(ctx, sweep)
    first = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
    assert first @ -u > 0.999  # it starts straight back along the approach line ...
    off_line = (p - p[0]) - np.outer((p - p[0]) @ -u, -u)
    assert np.abs(off_line).max() < 0.01  # ... and stays near it (6 mm measured)
    # the joined path keeps its joint tangent at the start: no corner to slow down at
    k = len(run.back_path) - 1
    before, after = run.pivot_path[k] - run.pivot_path[k - 1], sweep[1] - sweep[0]
    assert before @ after / np.linalg.norm(before) / np.linalg.norm(after) > 0.99


def test_a_back_off_that_would_collide_is_shortened_or_refused(ctx, sweep):
    near = _with_box(ctx, sweep, 0.16)  # the full 10 cm would hit it: halved, and free
    run = run_up(near, sweep, 0.0, 0.1)
    assert run.distance == pytest.approx(0.05, abs=1e-3) and "collides" in run.shortened
    _assert_valid(near, run, sweep, 0.0)
    nearer = _with_box(ctx, sweep, 0.09)  # even a quarter of it collides
    with pytest.raises(CandidateFailed, match=r"run-up of 100 mm refused: .*collides"):
        run_up(nearer, sweep, 0.0, 0.1)


def test_bad_run_ups_are_refused():
    assert check_run_ups((0.1, 0.05, 0.1)) == (0.05, 0.1) and check_run_ups(()) == ()
    for bad in ((0.0,), (-0.1,), (MAX_RUN_UP + 0.1,), ("far",), (np.nan,)):
        with pytest.raises(InvalidInputError, match=r"run_up must be back-off lengths in \(0, "):
            check_run_ups(bad)
    with pytest.raises(InvalidInputError, match="run_up must be back-off lengths"):
        plan_task("exp2", action_options={"run_up": (-0.1,)})


@pytest.mark.slow
def test_a_used_run_up_is_a_segment_before_the_pivot_segment(monkeypatch):
    """exp2's pivot path, timed at the optimum alone, with a 5 cm run-up preferred (the real
    choice keeps it only where its release is likelier): the back-off is segment 0 (rest to
    rest, no pivot), the pivot segment starts where and when it ends and runs through the
    planned start; the release, its prediction and the attempt record follow it."""
    plan = default_plan("exp2")
    path, theta0 = plan.segments[plan.pivot.segment].path, plan.pivot.theta0
    ctx = _context("exp2", None, None, None, None, None, None, None, 300, None, "braking")
    _release_choices(ctx, None)
    # the optimum alone, and joint speeds free enough that a run-up can add speed (at the
    # robot's own velocity limits exp2's optimum reaches them: no run-up is tried there)
    ctx.speed_shares, ctx.run_ups = (1.0,), (0.05,)
    ctx.timing_options["vel_limits"] = 2.0 * np.asarray(ctx.robot.velocity_limits, float)
    real = braking._options

    def run_up_first(*a):
        out = real(*a)
        assert len(out) == 2 and sum(o.run is None for o in out) == 1
        return sorted(out, key=lambda o: o.run is None)

    monkeypatch.setattr(braking, "_options", run_up_first)
    segs, (piv,) = braking.pivot_with_braking(ctx, path, theta0, 1.0, segment=2)
    back, seg = segs
    assert not back.ends_with_pivot and back.t_start == 1.0 and not back.gripper_events
    assert seg.ends_with_pivot and piv.segment == 3
    assert seg.t_start == pytest.approx(1.0 + back.duration)
    assert np.allclose(seg.path[0], back.path[-1]) and np.allclose(seg.path[-1], path[-1])
    assert piv.t_stop == pytest.approx(seg.t_start + seg.duration)
    assert piv.action.info["run_up"] == pytest.approx(0.05, abs=1e-3)
    assert braking._carry_hold(ctx, back.trajectory, theta0) >= 0.0
    assert piv.stop.predicted_t[0] == pytest.approx(piv.stop.t_release)
    assert abs(piv.theta_f - piv.theta_d) <= ctx.scene.integration.delta
    (att,) = [a for a in ctx.attempts if a.strategy == "run-up"]
    assert att.base == "back-off 50 mm" and att.status == "used"


def test_a_back_off_the_carrying_grip_cannot_hold_is_refused(ctx, sweep):
    """The same back-off with an object whose friction is a twentieth of the paper's: the grip
    check along it fires (the run-up is then not used)."""
    from jaxpivot.pivot._param_values import PAPER_VALUES
    from jaxpivot.pivot.params import ObjectParams

    run = run_up(ctx, sweep, 0.0, 0.1)
    slippery = dataclasses.replace(ctx, params=ObjectParams(
        **{**PAPER_VALUES, "sigma_k": PAPER_VALUES["sigma_k"] / 20}))
    with pytest.raises(CandidateFailed, match="the grip slips on the back-off"):
        braking._carry_hold(slippery, run.back, 0.0)
