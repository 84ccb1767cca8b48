"""The flick (jaxpivot.task.flick): one joint's swing back and forth at a rest pose, the fingers
opening during the return's braking; as exp1's first shot and as a re-pivot.

* its joint path is a straight line in joint space that moves only the flicked joints;
* the joints are ranked by how fast they turn the rotation plane;
* a back-off whose time optimum would slip the grip runs slower, and holds;
* on by default (``ActionOptions.flick_angles``; empty: off); exp1 pivots by a flick:
  carry, back-off, return; one clock, exactly back at the stop pose, the attempt recorded, the
  aim at theta_d, likelier than the path's own release;
* an independent engine (MuJoCo, the full arm) lands it where the plan predicts, within the
  effort limits;
* a re-pivot tries flicks beside its lines, and none where ``flick_angles`` is empty.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from plans import default_plan

from jaxpivot.errors import InvalidInputError, TaskInfeasibleError
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.task import flick as F
from jaxpivot.task._context import CandidateFailed
from jaxpivot.task.algorithm1 import context_from_options, plan_task
from jaxpivot.task.options import ActionOptions, PlanOptions
from jaxpivot.task.repivot import plan_repivot, repivot_context
from jaxpivot.task.repivot_turn import timed_gripped


@pytest.fixture(scope="module")
def exp1():
    plan = default_plan("exp1")
    ctx = context_from_options("exp1", PlanOptions())
    return plan, ctx, np.asarray(plan.pivots[0].q_stop, float)


def test_flicks_are_on_by_default_and_an_option(exp1):
    plan, ctx, _ = exp1
    assert ctx.flick_angles == F.FLICK_ANGLES
    assert plan.settings["options"]["action"]["flick_angles_rad"] == list(F.FLICK_ANGLES)
    off = plan_task("exp1", options=PlanOptions(action=ActionOptions(flick_angles=())))
    assert off.pivots[0].segment == 0 and len(off.segments) == 1
    assert not [a for a in off.attempts if a.strategy == "flick"]
    assert ActionOptions(flick_angles=[0.5]).flick_angles == (0.5,)
    for bad in ((0.0,), (4.0,), ("a",), 0.5):
        with pytest.raises(InvalidInputError, match="ActionOptions.flick_angles"):
            ActionOptions(flick_angles=bad)


def test_the_flick_path_moves_only_its_joints_on_a_straight_line(exp1):
    _, ctx, q = exp1
    rb = ctx.robot
    w0, w1 = rb.joint_names.index("right_w0"), rb.joint_names.index("right_w1")
    path = F.flick_path(rb, q, w0, -0.5, rows=11, second=w1, ratio=-0.3)
    assert path.shape == (11, rb.nq)
    np.testing.assert_array_equal(path[0], q)
    step = np.zeros(rb.nq)
    step[w0], step[w1] = -0.5, 0.15
    np.testing.assert_allclose(path[-1], q + step, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.diff(path, axis=0), np.tile(step / 10, (10, 1)), atol=1e-15)
    with pytest.raises(CandidateFailed, match="joint limits"):
        F.flick_path(rb, q, w0, 10.0)


def test_the_joints_are_ranked_by_how_fast_they_turn_the_plane(exp1):
    _, ctx, q = exp1
    rb = ctx.robot
    axes = rb.jacobian(q, point=rb.pivot_point)[3:]
    share = np.abs(rb.plane_frame(q)[:3, 2] @ axes)
    score = share * rb.acceleration_limits
    ranked = F.flick_joints(rb, q, count=rb.nq)
    assert ranked and all(share[j] >= 0.3 for j in ranked)
    assert [score[j] for j in ranked] == sorted((score[j] for j in ranked), reverse=True)
    assert set(ranked) == {j for j in range(rb.nq) if share[j] >= 0.3}
    assert rb.joint_names.index("right_w2") not in ranked  # it spins about the approach axis
    assert F.flick_joints(rb, q) == ranked[:F.FLICK_JOINTS]


def test_a_back_off_that_would_slip_the_grip_runs_slower_and_holds(exp1):
    from jaxpivot.pivot.stop import hold_margin
    from jaxpivot.task._context import timed_path
    from jaxpivot.task.braking import forcing_table

    _, ctx, q = exp1
    rb = ctx.robot
    theta = math.radians(6.0)
    path = F.flick_path(rb, q, rb.joint_names.index("right_w1"), 0.5)
    fastest = timed_path(ctx, path, 0.0, "test")
    margin = float(hold_margin(ctx.params, theta, float(rb.d_hold),
                               forcing_table(rb, fastest, 0.0)))
    assert margin < 0.0  # the time optimum slips the grip (exp1: about 0.047 N m short)
    run = timed_gripped(ctx, path, theta, "back-off", slower=F.SLOWER)
    assert run.duration > fastest.duration * 1.5  # slowed by one of SLOWER
    held = float(hold_margin(ctx.params, theta, float(rb.d_hold),
                             forcing_table(rb, run, 0.0, dt=5e-3)))
    assert held >= 0.0
    slippery = dataclasses.replace(ctx, params=ObjectParams.paper().replace(sigma_k=0.5))
    with pytest.raises(CandidateFailed, match="slips on the back-off even at 0.2"):
        timed_gripped(slippery, path, theta, "back-off", slower=F.SLOWER)  # not even at rest


def test_exp1_pivots_by_a_flick_at_its_stop_pose(exp1):
    plan, ctx, q = exp1
    carry, back, ret = plan.segments
    piv = plan.pivots[0]
    assert piv.segment == 2 and piv.stop is not None
    assert not carry.ends_with_pivot and not back.ends_with_pivot and ret.ends_with_pivot
    assert carry.gripper_events == () and back.gripper_events == ()  # carried at d_hold
    assert [e.what for e in ret.gripper_events] == ["release"]
    for a, b in ((carry, back), (back, ret)):  # one clock, no gap
        assert b.t_start == pytest.approx(a.t_start + a.duration, abs=1e-12)
    np.testing.assert_array_equal(ret.path[-1], carry.path[-1])  # exactly back at the stop
    np.testing.assert_array_equal(piv.q_stop, carry.path[-1])
    np.testing.assert_allclose(back.path[::-1], ret.path, atol=1e-15)
    moved = np.nonzero(np.ptp(back.path, axis=0) > 0)[0]
    assert 1 <= len(moved) <= 2  # one joint, or one with a second's share
    (used,) = [a for a in plan.attempts if a.strategy == "flick"]
    assert used.status == "used"
    p_flick, p_path = (float(x) for x in used.reason.split(": ")[1].split(" against the path's "
                                                                        "release "))
    assert p_flick == pytest.approx(piv.action.success_probability, abs=5e-4)
    assert p_flick > p_path + 0.2  # exp1: 0.93 against 0.50
    assert abs(piv.theta_f - piv.theta_d) <= 0.05 / 4  # the nominal aim, delta / 4
    # released as the return starts, commanded during the back-off; a line waits the delay
    delay = float(ctx.robot.finger_delay)
    assert piv.stop.t_release < delay and ret.gripper_events[0].time < 0.0
    assert ret.t_start + ret.gripper_events[0].time > back.t_start  # within the back-off
    from plans import line_plan

    assert line_plan("exp1").pivots[0].stop.t_release >= delay
    from jaxpivot.cli.plan import format_plan

    assert f"  pivot by a flick at the direct stop pose: {used.reason}" in format_plan(plan)


def test_the_returns_table_holds_the_back_off_before_its_start(exp1):
    """A release drawn before the return's start lets go during the back-off's braking: the
    pivot's forcing table holds that motion's last LEAD_IN s before t = 0 (its first row
    repeated further back), not the return's first row repeated."""
    from jaxpivot.pivot.stop import stop_swing
    from jaxpivot.task.forcing_tables import LEAD_IN, sample_motion

    plan, ctx, _ = exp1
    _, back, ret = plan.segments
    piv = plan.pivots[0]
    f = piv.stop.forcing
    t = f.t0 + f.dt * np.arange(f.size)
    T0 = float(back.duration)
    lead = (t < 0.0) & (t > -LEAD_IN - 1e-9)
    assert np.count_nonzero(lead) == round(LEAD_IN / f.dt) and f.t0 < -LEAD_IN
    want = sample_motion(ctx.robot, back.trajectory, T0 + t[lead])
    np.testing.assert_allclose(f.accel[lead], want.accel, atol=1e-12)
    np.testing.assert_allclose(f.gravity[lead], want.gravity, atol=1e-12)
    a_ret = sample_motion(ctx.robot, ret.trajectory, np.array([0.0])).accel[0]
    a_back = f.accel[np.flatnonzero(lead)[-1]]  # the back-off's last braking
    assert 0.1 < np.dot(a_back, a_ret) / np.dot(a_ret, a_ret) < 0.5  # exp1: a quarter
    first = np.flatnonzero(lead)[0]
    np.testing.assert_array_equal(f.accel[:first], np.broadcast_to(f.accel[first],
                                                                    (first, 2)))  # fmt: skip
    # exp1 at d*: static friction holds the object through that braking, so a release drawn
    # up to 3 sigma of the jitter early lands as one at the return's start (the return's first
    # row repeated instead moved such draws by up to 0.4 deg)
    early_rel = np.array([-0.015, -0.01, -0.005, 0.0])
    res = stop_swing(ctx.params, piv.theta0, piv.d, f, early_rel, host=True)
    assert np.all(np.isfinite(res.theta_f))
    assert np.ptp(res.theta_f) < 1e-6, np.degrees(res.theta_f)


def test_a_lead_in_shorter_than_the_window_starts_at_rest(exp1, monkeypatch):
    """A preceding motion shorter than LEAD_IN: the table's rows before it hold the arm at
    rest at its first pose (sample_motion before a trajectory's start), its own rows its
    motion."""
    from jaxpivot.task import forcing_tables
    from jaxpivot.task.forcing_tables import forcing_table, sample_motion

    plan, ctx, _ = exp1
    _, back, ret = plan.segments
    short = back.trajectory
    T0 = float(short.duration)
    got = sample_motion(ctx.robot, short, np.array([-0.05, -1e-3, 0.0, 0.5 * T0]))
    rest = sample_motion(ctx.robot, short, np.array([0.0]))
    assert np.all(got.accel[:2] == 0.0) and np.all(got.omega[:2] == 0.0)
    np.testing.assert_array_equal(got.gravity[:2], np.repeat(rest.gravity, 2, axis=0))
    assert np.any(got.accel[3] != 0.0)  # moving half-way
    # a table whose lead-in window reaches before the preceding motion starts
    monkeypatch.setattr(forcing_tables, "LEAD_IN", 2.0 * T0)
    f = forcing_table(ctx.robot, ret.trajectory, 0.0, before=short)
    t = f.t0 + f.dt * np.arange(f.size)
    before_start = (t < -T0 - 1e-9) & (t > -2.0 * T0)
    assert np.count_nonzero(before_start) > 10 and np.all(f.accel[before_start] == 0.0)
    moving = (t < -1e-9) & (t > -T0 + 1e-9)
    assert np.all(np.any(f.accel[moving] != 0.0, axis=1))


def test_mujoco_lands_the_flick_where_the_plan_predicts(exp1):
    pytest.importorskip("mujoco")
    from jaxpivot.sim.mujoco_replay import replay

    plan, _, _ = exp1
    (p,) = replay(plan).pivots
    assert abs(p.theta_f - p.theta_f_predicted) <= math.radians(0.3)
    assert abs(p.theta_f - plan.pivots[0].theta_d) <= math.radians(1.0)
    assert p.slip <= math.radians(0.05)  # the carry and the back-off hold it
    assert max(p.torque_ratio) <= 1.0


def test_a_repivot_tries_flicks_beside_its_lines(exp1):
    plan, _, q = exp1
    ctx = repivot_context(plan)
    theta = math.radians(3.0)
    best = plan_repivot(ctx, q, theta)
    lines = plan_repivot(ctx, q, theta, flick_angles=())
    assert lines.flick is None and lines.length > 0
    flicks = F.plan_flick(ctx, q, theta, pairs=False)  # a re-pivot tries single joints
    assert flicks.flick is not None and flicks.length == 0.0
    assert best.success_probability == pytest.approx(
        max(lines.success_probability, flicks.success_probability), abs=1e-12)
    back, ret = flicks.segments
    assert [e.what for e in back.gripper_events] == ["grip"]  # the fingers were open
    pair = F.plan_flick(ctx, q, theta)  # with the second joints' shares: no less likely
    assert pair.success_probability >= flicks.success_probability
    with pytest.raises(TaskInfeasibleError, match="no flick"):
        F.plan_flick(ctx, q, theta, angles=(20.0,))  # every one leaves the joint limits


def _split_outcome(ctx):
    """exp1's line plan made a split: its pivot, then a gripped motion back along its path
    (the P_i -> P_f of a split), starting when the swing has settled."""
    from plans import line_plan

    from jaxpivot.task.records import GripperEvent, Segment
    from jaxpivot.task.strategies import Outcome, Strategy

    line = line_plan("exp1")
    (seg,), (piv,) = line.segments, line.pivots
    back = seg.path[::-1].copy()
    traj = timed_gripped(ctx, back, piv.theta_f, "after")
    delay = float(ctx.robot.finger_delay)
    grip = GripperEvent(-delay, float(ctx.robot.d_hold), delay, "grip")
    after = Segment(traj, piv.theta_f, back, False, max(piv.t_rest, piv.t_stop) + delay,
                    gripper_events=(grip,))  # fmt: skip
    return Outcome(Strategy.SPLIT, [seg, after], [piv])


def test_a_flick_at_a_mid_path_pivot_moves_the_rest_of_the_path_after_its_swing(exp1):
    _, ctx, q = exp1
    outcome = _split_outcome(ctx)
    after, old = outcome.segments[1], outcome.pivots[0]
    ctx.attempts.clear()
    got = F.first_shot_flick(ctx, outcome)
    (tried,) = [a for a in ctx.attempts if a.strategy == "flick"]
    assert tried.status == "used" and "(segment 0)" in tried.base
    carry, back, ret, moved = got.segments
    (piv,) = got.pivots
    assert piv.segment == 2 and ret.ends_with_pivot and not carry.ends_with_pivot
    np.testing.assert_array_equal(piv.q_stop, q)
    settled = max(piv.t_rest, piv.t_stop)
    assert settled > max(old.t_rest, old.t_stop)  # the carry and the flick take longer
    assert moved.t_start - settled == pytest.approx(after.t_start - max(old.t_rest, old.t_stop),
                                                    abs=1e-12)  # fmt: skip
    assert moved.object_angle == piv.theta_f != after.object_angle  # at the flick's rest angle
    assert moved.trajectory is after.trajectory and moved.gripper_events == after.gripper_events
    np.testing.assert_array_equal(moved.path, after.path)


def test_a_flick_whose_later_motion_collides_is_not_used(exp1, monkeypatch):
    from jaxpivot.path import check

    _, ctx, _ = exp1
    outcome = _split_outcome(ctx)
    later = outcome.segments[1].path
    real = check.verify_path

    def collides_after(robot, checker, path, **kw):  # the later motion, at any other angle
        return 5 if path is later else real(robot, checker, path, **kw)

    monkeypatch.setattr(check, "verify_path", collides_after)
    ctx.attempts.clear()
    assert F.first_shot_flick(ctx, outcome) is outcome
    (tried,) = [a for a in ctx.attempts if a.strategy == "flick"]
    assert tried.status == "failed"
    assert "the motion after the pivot collides at the flick's" in tried.reason


def test_a_screened_flick_that_fails_in_full_gives_way_to_the_next(exp1, monkeypatch):
    from jaxpivot.task.family_release import SCREEN

    plan, _, q = exp1
    ctx = repivot_context(plan)
    theta = math.radians(3.0)
    first = F.plan_flick(ctx, q, theta, pairs=False, solve=1)
    real = F._candidate

    def fails_in_full(c, q_stop, th, *args):  # the screen's likeliest, solved in full
        full = c.action_options.get("n_samples") != SCREEN["n_samples"]
        if full and F._label(c.robot, args[0], args[1], *args[2:]) == first.flick[0] \
                and args[1] == first.flick[1]:  # fmt: skip
            raise CandidateFailed("made to fail")
        return real(c, q_stop, th, *args)

    monkeypatch.setattr(F, "_candidate", fails_in_full)
    other = F.plan_flick(ctx, q, theta, pairs=False, solve=2)
    assert other.flick != first.flick
    assert f"flick {first.flick[0]} {first.flick[1]:+.2f} rad (solved in full): made to fail" \
        in other.tried  # fmt: skip
    with pytest.raises(TaskInfeasibleError, match="solved in full"):
        F.plan_flick(ctx, q, theta, pairs=False, solve=1)


def test_a_flick_that_cannot_win_is_left_screened():
    """exp2's likeliest flick screens more than MARGINS[0] below its path's own release: it
    is not solved in full, and its attempt says the estimate is the screen's."""
    plan = default_plan("exp2")
    (tried,) = [a for a in plan.attempts if a.strategy == "flick"]
    assert tried.status == "not_better" and "(screened) against the path's release" in tried.reason
    p_flick, p_path = (float(x) for x in tried.reason.split(": ")[1].replace(" (screened)", "")
                       .split(" against the path's release "))  # fmt: skip
    assert p_flick < p_path - F.MARGINS[0]
    assert p_path == pytest.approx(plan.pivots[0].action.success_probability, abs=5e-4)
