"""Corrective re-pivots under the braking stop model (issue 28, part 4): a real motion (grip,
back-off, return with a release during its braking), planned with the first shot's machinery,
executed in ``simulate`` with the first shot's errors, and exported like any other segment."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from segment_checks import rest_to_rest_within_limits

from jaxpivot.action.noise import NoiseModel
from jaxpivot.arm.robot import shared_robot
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.stop import stop_swing
from jaxpivot.sim.braking_correction import BrakingCorrections, execute_release
from jaxpivot.sim.correction import plan_corrections
from jaxpivot.sim.execution import _braking_pivot, simulate
from jaxpivot.task.algorithm1 import plan_task
from jaxpivot.task.choices import FingerDistances
from jaxpivot.task.options import PlanOptions
from jaxpivot.task.repivot import (
    LENGTHS,
    REPIVOT_SHARES,
    extend_plan,
    plan_repivot,
    repivot_context,
)
from jaxpivot.timing.release_family import DEFAULT_BRAKES, DEFAULT_SHARES

MISS = math.radians(6.0)  # exp2's object read 6 deg off theta_d = 0 after the first shot


@pytest.fixture(scope="module")
def exp2():
    plan = plan_task("exp2")
    ctx = repivot_context(plan)
    return plan, ctx, plan_repivot(ctx, plan.pivots[-1].q_stop, MISS)


def _recorded(plan, options: PlanOptions):
    """``plan`` as ``plan_task(..., options=options)`` records it: ``settings["options"]``
    whole, beside the choices it also names (the plan's motions kept)."""
    settings = {**plan.settings, "options": options.to_dict(),
                "finger_distances": str(options.action.finger_distances),
                "undershoot_deg": math.degrees(options.action.undershoot)}  # fmt: skip
    return dataclasses.replace(plan, settings=settings)


def _torque_ratio(robot, segment) -> float:
    """Largest |motor torque| / effort limit along ``segment``'s trajectory."""
    tr = segment.trajectory
    q, qd, qdd = tr.sample(np.linspace(0.0, tr.duration, 400))
    tau = np.array([robot.motor_torque(*x) for x in zip(q, qd, qdd, strict=True)])
    return float(np.max(np.abs(tau) / robot.effort_limits))


def test_a_repivot_is_planned_with_its_plans_own_options(exp2):
    """A plan made with other options (a paper finger-distance set, the time optimum alone,
    40 % of the effort limits) re-pivots with them: the context takes them from
    ``plan.settings["options"]``, and the planned re-pivot keeps them."""
    plan, default_ctx, default_rp = exp2
    base = PlanOptions.from_settings(plan.settings)
    own = dataclasses.replace(base, action=base.action.replace(
        finger_distances="paper", speed_shares=(1.0,), brake_shares=(1.0, 0.6), n_samples=96,
        noise=NoiseModel.paper().replace(finger_distance=3e-4), undershoot=math.radians(1.0),
        run_up=(0.1,)), timing=base.timing.replace(n_grid=200, torque_reserve=0.4))
    ctx = repivot_context(_recorded(plan, own))
    assert ctx.finger_distances == FingerDistances.PAPER and "d_range" not in ctx.action_options
    assert ctx.speed_shares == (1.0,) and ctx.brake_shares == (1.0, 0.6) and ctx.n_grid == 200
    np.testing.assert_allclose(ctx.timing_options["torque_limits"],
                               0.4 * ctx.robot.effort_limits, rtol=1e-12)  # fmt: skip
    assert ctx.action_options["n_samples"] == 96
    assert ctx.action_options["noise"] == own.action.noise
    # where a re-pivot differs on purpose: it aims at theta_d, its back-off is its run-up,
    # its timing is the time optimum alone
    assert ctx.action_options["short_weight"] == 0.0 and "undershoot" not in ctx.action_options
    assert ctx.run_ups == () and default_ctx.speed_shares == REPIVOT_SHARES == (1.0,)
    # a noise model given for the re-pivots replaces the plan's
    assert repivot_context(_recorded(plan, own), noise=NoiseModel.none()).action_options[
        "noise"] == NoiseModel.none()  # fmt: skip
    # the default plan's context differs in each of these
    assert default_ctx.finger_distances == FingerDistances.CONTINUOUS
    assert default_ctx.brake_shares != (1.0, 0.6) and default_ctx.n_grid == 300
    # the planned re-pivot: a finger distance of the paper's set, the optimum's speed, and
    # every motion within 40 % of the effort limits (the default plan's re-pivot uses more)
    quick = dataclasses.replace(own, action=own.action.replace(brake_shares=(1.0,)))
    ctx = repivot_context(_recorded(plan, quick))
    rp = plan_repivot(ctx, plan.pivots[-1].q_stop, MISS)
    assert min(abs(rp.pivot.d - d) for d in plan.scene_data.integration.d_set) < 1e-12
    assert rp.pivot.action.info["speed_share"] == 1.0
    assert {share for share, _ in rp.pivot.action.info["family"]} == {1.0}
    assert max(_torque_ratio(ctx.robot, seg) for seg in rp.segments) <= 0.4 + 1e-6
    assert _torque_ratio(ctx.robot, default_rp.segments[1]) > 0.45
    assert abs(rp.pivot.theta_f - plan.pivots[-1].theta_d) <= plan.delta


def test_a_plan_without_recorded_options_repivots_at_the_defaults(exp2):
    """An older plan (no ``settings["options"]``) re-pivots with the defaults and the choices
    its settings name (here the paper's finger distances); one with no settings at all with
    the defaults alone (the scene's finger distances: continuous for Baxter)."""
    plan, default_ctx, _ = exp2
    old = {k: v for k, v in plan.settings.items() if k != "options"}
    bare = repivot_context(dataclasses.replace(plan, settings=None))
    ctx = repivot_context(dataclasses.replace(plan, settings={**old,
                                                              "finger_distances": "paper"}))
    for c in (bare, ctx):
        assert c.speed_shares == default_ctx.speed_shares == REPIVOT_SHARES != DEFAULT_SHARES
        assert c.brake_shares == DEFAULT_BRAKES and c.run_ups == () and c.n_grid == 300
        np.testing.assert_allclose(c.timing_options["torque_limits"],
                                   default_ctx.timing_options["torque_limits"], rtol=1e-12)
        assert c.action_options.get("short_weight") == 0.0 and "noise" not in c.action_options
    assert bare.finger_distances == FingerDistances.CONTINUOUS
    assert bare.action_options == default_ctx.action_options
    assert ctx.finger_distances == FingerDistances.PAPER
    rp = plan_repivot(ctx, plan.pivots[-1].q_stop, MISS, lengths=LENGTHS[:1])
    assert min(abs(rp.pivot.d - d) for d in plan.scene_data.integration.d_set) < 1e-12
    assert abs(rp.pivot.theta_f - plan.pivots[-1].theta_d) <= plan.delta


def test_the_repivot_is_rest_to_rest_within_the_limits_and_collision_free(exp2):
    plan, ctx, rp = exp2
    robot, q_stop = ctx.robot, plan.pivots[-1].q_stop
    back, ret = rp.segments
    assert not back.ends_with_pivot and ret.ends_with_pivot
    (grip,) = back.gripper_events
    assert grip.what == "grip" and grip.finger_distance == pytest.approx(robot.d_hold)
    (release,) = ret.gripper_events
    assert release.what == "release" and release.finger_distance == pytest.approx(rp.pivot.d)
    np.testing.assert_allclose(back.path[0], q_stop, atol=1e-9)  # leaves the stop pose
    np.testing.assert_allclose(ret.path[-1], q_stop, atol=1e-12)  # and comes back to it
    assert ret.t_start == pytest.approx(back.t_start + back.duration)
    for seg in (back, ret):
        q = rest_to_rest_within_limits(robot, seg, 0.002)
        # the object, held at the reading's angle, touches nothing along the way
        assert all(ctx.checker.is_free(qi, object_angle=MISS) for qi in q[::10])
    # the arm moves the object toward theta_d: along +-r_perp, turned at most 55 deg
    assert abs(rp.rotation) <= math.radians(55.0) + 1e-12
    assert math.copysign(1.0, math.cos(rp.pivot.phi)) == -1.0  # theta must decrease
    assert rp.pivot.stop.hold_margin > 0
    assert abs(rp.pivot.theta_f - plan.pivots[-1].theta_d) <= plan.delta


def test_its_stop_prediction_is_the_first_shots_machinery(exp2):
    plan, ctx, rp = exp2
    piv = rp.pivot
    # the prediction is the stop model's rest angle of that release on the return's table
    pred = float(stop_swing(ctx.params, MISS, piv.d, rp.forcing, piv.stop.t_release).theta_f)
    assert pred == pytest.approx(piv.theta_f, abs=1e-9)
    assert piv.stop.predicted_theta[-1] == pytest.approx(piv.theta_f, abs=1e-6)
    # the re-pivot's executor and simulate's first-shot executor agree draw by draw on an
    # identical situation (the same pivot, object, errors)
    first = plan.pivots[0]
    e = NoiseModel.paper().sample(64, np.random.default_rng(5))
    theta_true = first.theta0 - e.theta0
    ours, _ = execute_release(ctx.params, theta_true, first.d, first.stop.forcing,
                              first.stop.t_release, e)  # fmt: skip
    theirs, _ = _braking_pivot(ctx.params, first, theta_true, first.d + e.d, e)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)
    # the appended pivot, simulated without noise as a planned pivot, lands where predicted
    ext = extend_plan(plan, MISS, ctx=ctx, repivot=rp)
    last_only = dataclasses.replace(ext, pivots=ext.pivots[-1:])
    res = simulate(last_only, NoiseModel.none(), n=4, seed=0)
    np.testing.assert_allclose(res.theta_f, piv.theta_f, atol=1e-6)


def test_draws_of_a_bin_share_the_motion_and_land_from_their_own_angle(exp2):
    plan, ctx, _ = exp2
    cp = plan_corrections(plan, plan.scene_data, params=plan.params, noise=NoiseModel.paper())
    assert isinstance(cp, BrakingCorrections) and cp is plan_corrections(
        plan, plan.scene_data, params=plan.params, noise=NoiseModel.paper())  # cached
    w = math.degrees(cp.bin_width)
    k = int(6.5 // w) + 1  # the bin holding 6.5 deg: (k - 1) w to k w
    low = (k - 1) * w
    theta = np.radians([low + 0.1 * w, low + 0.45 * w, low + 0.9 * w, 0.2, -4.5])
    act = cp.solve(theta, [True, True, True, False, True])
    assert act.key[0] == act.key[1] == act.key[2] == k and act.key[3] == 0 and act.key[4] < 0
    assert len({b for b in cp.motions if b > 0}) == 1  # one motion for the three draws
    t = act.t_release[:3]
    # a larger turn releases earlier in the same braking (down to the window's first grid
    # point, where the turn left over is taken short)
    assert t[0] >= t[1] >= t[2] and t[0] > t[2]
    rp = cp.motion(k)
    lo, hi = rp.window  # the release solver's window: from before the braking to the end
    assert ctx.robot.finger_delay - 1e-12 <= lo <= rp.pivot.stop.t_release <= hi
    assert lo <= rp.pivot.stop.braking[0] and hi == pytest.approx(rp.segments[1].duration)
    assert np.all((t >= lo) & (t <= hi))
    # each draw's release lands on theta_d from its own reading, nominally
    # (exactly where the release lies inside the grid; within delta/2 where it is at the
    # grid's first point: that motion cannot turn those readings further)
    land = np.asarray(stop_swing(ctx.params, theta[:3], act.d[:3], rp.forcing, t).theta_f)
    inside = t > t.min() + 1e-9
    np.testing.assert_allclose(land[inside], plan.pivots[-1].theta_d, atol=1e-4)
    assert inside[0] and np.all(np.abs(land - plan.pivots[-1].theta_d) <= plan.delta / 2)
    assert act.feasible[[0, 1, 2, 4]].all() and not act.feasible[3]


def test_simulated_full_strategy_repivots_under_the_braking_model(exp2):
    plan, _, _ = exp2
    noise, n = NoiseModel.paper(), 200
    single = simulate(plan, noise, n=n, seed=0)
    full = simulate(plan, noise, n=n, seed=0, corrective=True, max_repivots=2,
                    repivot_threshold=plan.delta / 2)  # fmt: skip
    rec = full.record
    assert full.first_success_rate == single.success_rate
    done = ~np.isnan(rec["repivot1_t_release"])
    assert done.any() and np.array_equal(done, rec["repivot1_bin"] != 0)
    assert np.all(np.isnan(rec["repivot1_omega0"]))  # no impulse: a braking release
    assert np.all(np.abs(rec["theta_f_perceived_first"][done] - plan.pivots[-1].theta_d)
                  > plan.delta / 2)  # fmt: skip
    # the re-pivots recover at least a third of the first shot's misses
    assert full.success_rate >= single.success_rate + (1.0 - single.success_rate) / 3
    # a second round starts from the first round's outcome, wherever the object lies
    again = ~np.isnan(rec["repivot2_t_release"])
    assert again.any() and not np.any(again & ~np.isfinite(rec["theta_f_perceived"]))


def test_the_extended_plan_is_written_and_read_back(exp2, tmp_path):
    from jaxpivot.sim._replay_input import read_plan
    from jaxpivot.task.output import write_plan

    plan, ctx, rp = exp2
    ext = extend_plan(plan, MISS, ctx=ctx, repivot=rp)
    k = len(plan.segments)
    assert len(ext.segments) == k + 2 and len(ext.pivots) == len(plan.pivots) + 1
    assert ext.pivots[-1].segment == k + 1 and ext.settings["repivots"] == 1
    assert ext.segments[k].t_start >= plan.duration + ctx.robot.finger_delay - 1e-12
    assert ext.pivots[-1].t_stop == pytest.approx(ext.segments[-1].t_start
                                                  + ext.segments[-1].duration)  # fmt: skip
    files = write_plan(ext, shared_robot("baxter", "right"), tmp_path / "p", figures=False)
    assert tmp_path / "p" / f"trajectory_{k + 1}.json" in files
    doc = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert len(doc["pivots"]) == len(ext.pivots)
    seg_events = [json.loads((tmp_path / "p" / f"trajectory_{j}.json").read_text())
                  ["gripper_events"] for j in (k, k + 1)]  # fmt: skip
    assert [e["what"] for e in seg_events[0]] == ["grip"]
    assert [e["what"] for e in seg_events[1]] == ["release"]
    back = read_plan(tmp_path / "p")
    last = back.pivots[-1]
    assert last.segment == k + 1 and last.theta0 == pytest.approx(MISS)
    assert last.t_release == pytest.approx(rp.pivot.stop.t_release)
    assert last.d == pytest.approx(rp.pivot.d) and last.stop_model == "braking"
    np.testing.assert_allclose(last.trajectory.q[-1], plan.pivots[-1].q_stop, atol=1e-6)


def test_bad_input_is_refused(exp2):
    plan, ctx, _ = exp2
    with pytest.raises(InvalidInputError, match="finite object angle"):
        plan_repivot(ctx, plan.pivots[-1].q_stop, math.nan)
    no_stop = dataclasses.replace(plan, pivots=(dataclasses.replace(plan.pivots[-1],
                                                                    stop=None),))  # fmt: skip
    with pytest.raises(InvalidInputError, match="no braking pivot"):
        extend_plan(no_stop, MISS, ctx=ctx)
    bare = dataclasses.replace(plan, scene_data=None)
    with pytest.raises(InvalidInputError, match="carries no scene"):
        plan_corrections(bare)
    from jaxpivot.sim.executor import replan

    with pytest.raises(InvalidInputError, match="max_pivots must be an integer"):
        replan(plan, MISS, max_pivots=0, ctx=ctx)


def test_the_instantaneous_correction_stays_available_for_comparison(exp2):
    from jaxpivot.sim.correction import CorrectionPlan

    plan, _, _ = exp2
    old = plan_corrections(plan, plan.scene_data, instantaneous=True)
    assert isinstance(old, CorrectionPlan) and old.lines[1].status == "ok"
    assert isinstance(plan_corrections(plan, plan.scene_data), BrakingCorrections)


def test_the_executor_replans_from_the_objects_state_up_to_max_pivots(exp2):
    from jaxpivot.sim.executor import replan

    plan, ctx, rp = exp2
    # the first miss's re-pivot is the fixture's (replan's own appending of it: extend_plan)
    once = extend_plan(plan, MISS, ctx=ctx, repivot=rp)
    twice = replan(once, math.radians(-4.0), ctx=ctx)  # the second miss, on the other side
    assert [len(p.pivots) for p in (once, twice)] == [2, 3]
    second = twice.pivots[-1]
    assert second.theta0 == pytest.approx(math.radians(-4.0))
    assert math.cos(second.phi) > 0  # now theta must increase
    assert abs(second.theta_f - plan.pivots[-1].theta_d) <= plan.delta
    assert twice.segments[second.segment].ends_with_pivot
    assert second.segment > len(once.segments)  # in the second re-pivot's segments
    # which start after the first re-pivot settled
    assert twice.segments[len(once.segments)].t_start > once.duration
    with pytest.raises(InvalidInputError, match="max_pivots = 3 allows no re-pivot"):
        replan(twice, MISS, ctx=ctx)
    with pytest.raises(InvalidInputError, match="finite angle"):
        replan(plan, math.inf, ctx=ctx)


@pytest.fixture(scope="module")
def exp3():
    """exp3 with the gripper at P_i in the path's orientation (the paper's situation: theta_d
    past gravity's balance point; the shipped file allows a turned pose where it is not)."""
    import dataclasses

    from jaxpivot.task.scene import load_scene

    s = load_scene("exp3")
    s = dataclasses.replace(s, integration=dataclasses.replace(
        s.integration, pivot_orientation_tolerance=0.0))
    plan = plan_task(s)
    return plan, repivot_context(plan)


def test_past_the_balance_point_the_replan_is_tried_and_explained(exp3):
    """exp3: theta_d = 90 deg lies past gravity's balance point (77.3 deg at the goal); a
    first shot that slides on falls to about 245 deg. The executor re-plans from there like
    from any angle; at the stop pose no back-off line brings the object back up (gravity turns
    it back toward its rest at 257 deg), which the reason says, candidate by candidate. A
    short miss on the same plan is re-planned and lands."""
    from jaxpivot.errors import TaskInfeasibleError
    from jaxpivot.sim.executor import replan

    plan, ctx = exp3
    with pytest.raises(TaskInfeasibleError, match=r"no re-pivot from 245\.00 deg: 0\.08 m "
                                                  r"at \+0 deg: no release"):  # fmt: skip
        replan(plan, math.radians(245.0), ctx=ctx)
    ext = replan(plan, math.radians(85.0), ctx=ctx)
    assert abs(ext.pivots[-1].theta_f - plan.pivots[-1].theta_d) <= plan.delta
    # simulate's draws that fell past the balance point are planned for, and left alone
    cp = plan_corrections(plan, plan.scene_data, params=plan.params, noise=NoiseModel.paper())
    act = cp.solve(np.radians([245.3, 85.5]), [True, True])
    assert act.key[0] == 0 and not act.feasible[0] and act.feasible[1]
    assert isinstance(cp.motions[int(cp.bin_of(np.radians([245.3]))[0])], str)


def test_the_extended_plan_goes_into_the_ros_bag(exp2, tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from jaxpivot.task.rosbag import GRIPPER_TOPIC, PIVOT_TOPIC, TRAJECTORY_TOPIC, write_rosbag

    plan, ctx, rp = exp2
    ext = extend_plan(plan, MISS, ctx=ctx, repivot=rp)
    bag = write_rosbag(ext, tmp_path / "bag")
    got: dict[str, list] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        for conn, _, raw in reader.messages():
            got.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    k = len(plan.segments)
    assert len(got[TRAJECTORY_TOPIC]) == k + 2
    tail = [(m.segment, m.what) for m in got[GRIPPER_TOPIC] if m.segment >= k]
    assert tail == [(k, "grip"), (k + 1, "release")]
    last = got[PIVOT_TOPIC][-1]
    assert last.segment == k + 1 and last.stop_model == "braking"
    assert last.theta0 == pytest.approx(MISS) and last.d == pytest.approx(rp.pivot.d)
