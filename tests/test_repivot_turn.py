"""Re-pivots at a turned pose (jaxpivot.task.repivot_turn): where the stop pose's gravity cannot
swing the object back to theta_d (exp1: held level, an overshoot hangs below it), the gripper
turns about the pivot point until the object at theta_d would hang, re-pivots there, and
turns back. References: the pivot point stays where it is along the turn (forward
kinematics), the turned pose's in-plane gravity puts eq. 1's equilibrium at theta_d
(alpha = pi - theta_d), the limits by RNEA along every segment, and the stop pose's own
re-pivots, which cannot land such a miss at all."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plans import line_plan
from segment_checks import rest_to_rest_within_limits

from jaxpivot.action.noise import NoiseModel
from jaxpivot.errors import TaskInfeasibleError
from jaxpivot.sim.execution import simulate
from jaxpivot.task.repivot import extend_plan, plan_repivot, repivot_context
from jaxpivot.task.repivot_turn import stop_pose_turns

OVER = math.radians(-4.0)  # exp1's object read 4 deg past theta_d = 0 (below the level)


@pytest.fixture(scope="module")
def exp1():
    plan = line_plan("exp1")  # and its re-pivots: lines only (a flick lifts it at the stop)
    ctx = repivot_context(plan)
    q = np.asarray(plan.pivots[-1].q_stop, float)
    return plan, ctx, q, plan_repivot(ctx, q, OVER, turns=stop_pose_turns(ctx, q))


def test_the_stop_pose_cannot_lift_an_overshoot_but_a_turned_pose_can(exp1):
    plan, ctx, q, rp = exp1
    with pytest.raises(TaskInfeasibleError, match="no release .* lands"):
        plan_repivot(ctx, q, OVER)  # the stop pose's own lines: gravity holds it down
    assert rp.turn is not None and len(rp.segments) == 4 and rp.release_index == 2
    assert rp.success_probability > 0.6
    assert abs(rp.pivot.theta_f - plan.pivots[-1].theta_d) <= plan.delta / 4
    # the re-pivot's own stop lies at the turned pose, where the object at theta_d hangs
    g_p, alpha = ctx.robot.gravity_in_plane(rp.pivot.q_stop)
    assert g_p > 6.0
    assert math.cos(alpha + plan.pivots[-1].theta_d - math.pi) == pytest.approx(1.0, abs=1e-6)


def test_the_turn_keeps_the_pivot_point_and_comes_back_to_the_stop_pose(exp1):
    plan, ctx, q, rp = exp1
    turn, back, ret, out = rp.segments
    rb = ctx.robot
    p0 = rb.plane_frame(q)[:3, 3]
    for row in turn.path[:: max(1, len(turn.path) // 25)]:
        np.testing.assert_allclose(rb.plane_frame(row)[:3, 3], p0, atol=1e-5)
    np.testing.assert_allclose(turn.path[0], q, atol=1e-12)
    np.testing.assert_allclose(out.path[-1], q, atol=1e-12)  # back where it started
    for a, b in ((turn, back), (back, ret), (ret, out)):  # the motions join up
        np.testing.assert_allclose(a.path[-1], b.path[0], atol=1e-9)
    # the object: at the reading on the way there, at theta_d on the way back
    assert turn.object_angle == pytest.approx(OVER) and back.object_angle == pytest.approx(OVER)
    assert out.object_angle == pytest.approx(plan.pivots[-1].theta_d)


def test_the_turned_repivot_is_rest_to_rest_within_the_limits_with_its_finger_commands(exp1):
    plan, ctx, q, rp = exp1
    rb = ctx.robot
    turn, back, ret, out = rp.segments
    assert [e.what for e in turn.gripper_events] == ["grip"] and back.gripper_events == ()
    assert [e.what for e in ret.gripper_events] == ["release"]
    assert [e.what for e in out.gripper_events] == ["grip"]  # closes again before turning back
    assert back.t_start == pytest.approx(turn.t_start + turn.duration)
    assert ret.t_start == pytest.approx(back.t_start + back.duration)
    assert out.t_start >= rp.pivot.t_rest + rb.finger_delay - 1e-12  # the swing has settled
    for seg in rp.segments:
        qs = rest_to_rest_within_limits(rb, seg, 0.004)
        assert all(ctx.checker.is_free(qi, object_angle=seg.object_angle) for qi in qs[::15])


def test_the_extended_plan_carries_the_turned_repivot(exp1):
    plan, ctx, q, rp = exp1
    ext = extend_plan(plan, OVER, ctx=ctx, repivot=rp)
    k = len(plan.segments)
    assert len(ext.segments) == k + 4 and ext.pivots[-1].segment == k + 2
    assert ext.segments[k + 2].ends_with_pivot
    # a second re-pivot starts where the arm is: the stop pose, not the turned one
    again = extend_plan(ext, plan.pivots[-1].theta_d + math.radians(3.0), ctx=ctx)
    np.testing.assert_allclose(again.segments[len(ext.segments)].path[0], q, atol=1e-9)


def test_the_full_strategy_recovers_exp1s_overshoots():
    """At the defaults exp1's misses past theta_d are corrected now (they were not at all:
    66.6 % in all): most of the runs that miss in one shot land after at most two re-pivots."""
    plan = line_plan("exp1")  # the line release, whose overshoots these are
    res = simulate(plan, NoiseModel.paper(), n=400, seed=7, corrective=True)
    rec = res.record
    over = (rec["theta_f_first"] - plan.pivots[-1].theta_d) < -plan.delta
    assert over.mean() > 0.15
    fixed = over & (np.abs(res.errors) <= res.delta)
    assert fixed.sum() >= 0.6 * over.sum()
    assert res.success_rate >= 0.85


def test_a_bin_tries_the_other_turns_where_the_winning_one_fails(exp1):
    """Bins planned after a turn won one try that turn alone, and the others only where nothing
    plans with it: here the remembered turn is the plain hanging one, which exp1's arm cannot
    follow from its stop pose (a joint limit), so the bin's re-pivot comes from another."""
    from jaxpivot.sim.braking_correction import BrakingCorrections

    plan, ctx, q, _ = exp1
    bc = BrakingCorrections(plan, ctx, float(plan.pivots[-1].theta_d), float(plan.delta), q)
    bc.turns = stop_pose_turns(ctx, q)
    assert bc.turns[0].label == "hang"
    key = int(bc.bin_of(np.array([bc.theta_d - math.radians(3.0)]))[0])  # 3 deg below
    with pytest.raises(TaskInfeasibleError, match="the turn cannot be followed"):
        plan_repivot(ctx, q, bc.centre(key), turns=bc.turns[:1])
    bc.won = "hang"
    rp = bc.motion(key)
    assert rp is not None and rp.turn is not None and rp.turn[0] != "hang"
    assert bc.won == "hang"  # the first winner stays the one tried first


def test_a_larger_miss_gets_a_longer_run_up_where_the_short_ones_land_nothing(exp1):
    """From 24 deg below theta_d at the turned pose neither 0.08 nor 0.15 m of back-off gives
    the object enough to come back; the re-pivot then tries the LONGER back-offs, and lands."""
    from jaxpivot.task.repivot import LONGER

    plan, ctx, q, rp = exp1
    turn = [t for t in stop_pose_turns(ctx, q) if t.label == rp.turn[0]]
    far = math.radians(-24.0)
    with pytest.raises(TaskInfeasibleError, match="no release"):
        plan_repivot(ctx, q, far, turns=turn, longer=())
    got = plan_repivot(ctx, q, far, turns=turn)
    assert got.turn is not None and got.length in LONGER and got.success_probability > 0.3
    assert abs(got.pivot.theta_f - plan.pivots[-1].theta_d) <= plan.delta
