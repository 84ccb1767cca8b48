"""The servo's torque reserve (issue 30, "torques stay within the effort limits under every
controller"): a plan made for a robot file whose baxter runs a 3000/100 servo without
feed-forward is timed so that the servo's predicted torques stay within the effort limits with
the arm 3 sigma of ``NoiseModel.paper()``'s speed error (5 %) fast; computed-torque references
are left as they are. One exp2 plan made here for that robot file (module fixture)."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
from servo_robot import servo_plan

from jaxpivot.arm.controller import ComputedTorque
from jaxpivot.errors import TimingInputError
from jaxpivot.timing.servo_reserve import fit_servo_effort, sped_up
from jaxpivot.timing.tracking import predict_execution

FAST = 1.15  # 1 + 3 sigma of paper()'s 5 % speed error


@pytest.fixture(scope="module")
def servo_case(tmp_path_factory):
    """(plan, robot) for exp2 under a robot file whose controller is the 3000/100 servo."""
    return servo_plan(tmp_path_factory, "exp2")


def _pivot_trajectory(plan):
    return plan.segments[plan.pivots[0].segment].trajectory


def _ratio(robot, traj, k: float) -> float:
    """The servo's largest |tau| / effort limit on ``traj`` run k times faster (+0.3 s)."""
    fast = sped_up(traj, k)
    ex = predict_execution(robot, fast, robot.spec.controller, t_end=fast.duration + 0.3)
    return ex.max_effort_ratio(robot.effort_limits)


def test_the_servo_plan_stays_within_the_limits_when_the_arm_runs_fast(servo_case):
    # before the reserve exp2's servo plan asked for 1.63x the limit on joint s1 at 1.15x the
    # speed (0.86 at 1x), and 8-9.5 % of its MuJoCo Monte Carlo replays went over the limits
    plan, robot = servo_case
    traj = _pivot_trajectory(plan)
    assert _ratio(robot, traj, FAST) <= 1.0
    assert _ratio(robot, traj, 1.0) < 0.9


def test_the_reserve_slows_a_reference_whose_servo_torques_exceed_the_limits(servo_case):
    plan, robot = servo_case
    fast = sped_up(_pivot_trajectory(plan), 1.1)   # 10 % faster than the plan: over the limits
    before = _ratio(robot, fast, FAST)
    assert before > 1.05
    fit = fit_servo_effort(robot, fast, 0.05)
    assert fit.ratio_before == pytest.approx(before, rel=1e-9)
    assert fit.slowdown > 1.02
    assert fit.trajectory.duration == pytest.approx(fast.duration * fit.slowdown, rel=1e-9)
    assert fit.ratio == pytest.approx(_ratio(robot, fit.trajectory, FAST), rel=1e-9)
    assert 0.9 < fit.ratio <= 1.0
    # without a speed error the same reference fits as it is (0.96 at 1.1x): the margin is what
    # slows it
    plain = fit_servo_effort(robot, fast, 0.0)
    assert plain.trajectory is fast and plain.slowdown == pytest.approx(1.0)
    assert plain.ratio < 1.0


def test_computed_torque_references_are_left_as_they_are(servo_case):
    plan, robot = servo_case
    ct_file = copy.copy(robot)
    ct_file.spec = dataclasses.replace(robot.spec, controller=ComputedTorque(
        np.full(robot.nq, 1e4), np.full(robot.nq, 200.0)))
    fast = sped_up(_pivot_trajectory(plan), 1.1)
    fit = fit_servo_effort(ct_file, fast, 0.05)
    assert fit.trajectory is fast and fit.slowdown == pytest.approx(1.0)
    assert np.isnan(fit.ratio)


def test_sped_up_is_the_same_motion_on_a_faster_clock(servo_case):
    traj = _pivot_trajectory(servo_case[0])
    k = 1.25
    fast = sped_up(traj, k)
    assert fast.duration == pytest.approx(traj.duration / k, rel=1e-12)
    t = np.linspace(0.0, fast.duration, 37)
    q, qd, qdd = fast.sample(t)
    q0, qd0, qdd0 = traj.sample(k * t)
    np.testing.assert_allclose(q, q0, atol=1e-9)
    np.testing.assert_allclose(qd, k * qd0, atol=1e-7)
    np.testing.assert_allclose(qdd, k * k * qdd0, atol=1e-5)
    with pytest.raises(TimingInputError, match="speed factor"):
        sped_up(traj, 0.0)
    with pytest.raises(TimingInputError, match="speed_sigma"):
        fit_servo_effort(servo_case[1], traj, float("nan"))


def test_a_servo_that_no_slowdown_brings_within_the_limits_fails_the_candidate(servo_case):
    # motors too weak for the gravity the servo compensates: slower does not help, the planner
    # is told why (CandidateFailed: the next candidate or a clear error)
    from types import SimpleNamespace

    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.errors import TimingError
    from jaxpivot.task._context import CandidateFailed
    from jaxpivot.task.braking import servo_reserve

    plan, robot = servo_case
    weak = copy.copy(robot)
    weak.effort_limits = 0.05 * np.asarray(robot.effort_limits)
    traj = _pivot_trajectory(plan)
    with pytest.raises(TimingError, match="even when the motion is slowed 2 times"):
        fit_servo_effort(weak, traj, 0.05)
    ctx = SimpleNamespace(robot=weak, action_options={"noise": NoiseModel.paper()})
    with pytest.raises(CandidateFailed, match="servo's torques exceed the effort limits"):
        servo_reserve(ctx, traj)
    ctx = SimpleNamespace(robot=robot, action_options={"noise": NoiseModel.none()})
    assert servo_reserve(ctx, traj) is traj   # no speed error: the plan's own timing fits


# --- every segment the plan executes, and the replay's step under a servo ------------------


def _ctx(robot, noise):
    """The pieces of a PlanningContext that ``timed_path`` and the reserve read."""
    from types import SimpleNamespace

    from jaxpivot.task._context import StageReporter, StageTimes
    from jaxpivot.task.options import TimingOptions

    return SimpleNamespace(robot=robot, n_grid=TimingOptions().n_grid, action_options={
        "noise": noise}, timing_options=TimingOptions().law_keywords(robot.effort_limits),
        stages=StageReporter(), timings=StageTimes())  # fmt: skip


def _computed_torque(robot):
    out = copy.copy(robot)
    out.spec = dataclasses.replace(robot.spec, controller=ComputedTorque(
        np.full(robot.nq, 1e4), np.full(robot.nq, 200.0)))
    return out


def test_every_rest_to_rest_timing_of_the_plan_gets_the_servo_reserve(servo_case):
    # the carry, a split's last segment, a run-up's back-off, a re-pivot's back-off and an
    # on-line station are all timed by timed_path (exp3's turned plan: the pivot segment had
    # the reserve, its last segment did not); before, only the pivot's timing family had it
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.task._context import timed_path
    from jaxpivot.timing.law import time_path

    plan, robot = servo_case
    path = plan.segments[plan.pivots[0].segment].path
    ctx = _ctx(robot, NoiseModel.paper())
    raw = time_path(robot, path, 0.0, n_grid=ctx.n_grid, **ctx.timing_options)
    assert _ratio(robot, raw, FAST) > 1.1          # the time optimum: 1.63 at 1.15x
    traj = timed_path(ctx, path, 0.0, "timing")
    assert traj.duration > 1.02 * raw.duration
    assert _ratio(robot, traj, FAST) <= 1.0
    # a timing only measured (a probe, a family's base) is left alone
    kept = timed_path(ctx, path, 0.0, "timing", reserve=False)
    assert kept.duration == pytest.approx(raw.duration, rel=1e-12)
    # under computed torque nothing changes: the same arrays as the timing law's
    ct = _ctx(_computed_torque(robot), NoiseModel.paper())
    same = timed_path(ct, path, 0.0, "timing")
    assert same.duration == pytest.approx(raw.duration, rel=1e-12)
    for a, b in ((same.t, raw.t), (same.q, raw.q), (same.qd, raw.qd), (same.qdd, raw.qdd)):
        np.testing.assert_array_equal(a, b)


def test_the_replay_steps_a_servo_within_its_fastest_mode(servo_case):
    # the per-step engine holds each step's servo torque: its damping is explicit, and where
    # lambda dt > 2 the wrist chattered at the step rate (exp3's turned plan asked for 1.79x
    # w2's limit at dt = 1e-4 s where the servo needs 0.11x); the replay now divides the step
    from jaxpivot.sim._replay_control import SERVO_STEP, servo_step
    from jaxpivot.sim.mujoco_replay import replay
    from jaxpivot.timing.tracking import closed_loop_step

    plan, robot = servo_case
    traj = _pivot_trajectory(plan)
    servo = robot.spec.controller
    lam = 1.0 / closed_loop_step(robot, servo, traj, np.inf)
    for dt, gain in ((5e-4, 1.0), (1e-4, 1.0), (3e-4, 1.3)):
        step = servo_step(robot, servo, [traj], dt, gain)
        k = round(dt / step)
        assert step == pytest.approx(dt / k, rel=1e-12)
        assert gain * lam * step <= SERVO_STEP
        assert k == 1 or gain * lam * dt / (k - 1) > SERVO_STEP
    ct = _computed_torque(robot)
    assert servo_step(ct, ct.spec.controller, [traj], 2e-4) == 2e-4
    # the nominal replay at a coarse step asks for the torques of one at a stable step
    coarse, fine = 5e-4, 1e-4  # exp2's lambda: 6.3e3 1/s (exp3's turned pose: 2.7e4)
    assert lam * fine <= SERVO_STEP and lam * coarse > 2.0
    rep, ref = replay(plan, dt=coarse, robot=robot), replay(plan, dt=fine, robot=robot)
    assert ref.dt == fine and not any("servo's stiffest mode" in n for n in ref.notes)
    assert rep.dt < coarse and any("servo's stiffest mode" in n for n in rep.notes)
    np.testing.assert_allclose(rep.pivots[0].torque_ratio, ref.pivots[0].torque_ratio, atol=0.03)
    assert rep.pivots[0].theta_f == pytest.approx(ref.pivots[0].theta_f, abs=np.radians(0.05))


# --- the release's Monte Carlo under the servo's tracking errors -----------------------------


def _release_args(plan):
    piv, sc = plan.pivots[0], plan.scene_data
    return (sc.object.params, piv.theta0, sc.theta_d, piv.stop.forcing, np.array([piv.d]),
            np.array([piv.stop.t_release]), sc.integration.delta)  # fmt: skip


def test_the_release_monte_carlo_draws_the_servo_tracking_errors(servo_case):
    # before, the release solver's Monte Carlo ignored tracking_gain and latency_jitter: the
    # planned release was judged as if the servo ran the nominal gains on time
    from jaxpivot.action._release_mc import release_rest_angles, success_rates
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.action.tracking_mc import TrackedNoise, tracked_rest_angles
    from jaxpivot.task.braking import forcing_table
    from jaxpivot.task.tracking_tables import tracked_noise

    plan, robot = servo_case
    args, traj = _release_args(plan), _pivot_trajectory(plan)

    def table(tr, t0):
        return forcing_table(robot, tr, t0, bucket=False)

    forcing = plan.pivots[0].stop.forcing
    base = success_rates(*args, NoiseModel.paper(), 512, 1)
    model = NoiseModel.paper_tracking().replace(tracking_gain=0.3)
    np.testing.assert_array_equal(success_rates(*args, model, 512, 1), base)  # no tables: old path
    tn = tracked_noise(robot, traj, forcing, model, table)
    assert isinstance(tn, TrackedNoise) and tn.tables.latency == pytest.approx(0.0)
    np.testing.assert_allclose(tn.tables.factors, np.linspace(0.1, 1.9, 7), atol=1e-12)
    assert len(tn.tables.forcings) == 7
    assert abs(float(success_rates(*args, tn, 512, 1)[0] - base[0])) >= 0.01  # 0.611 vs 0.639
    # each lane swung on the servo's executed motion at its gain: on a node, that node's table;
    # between two, the blend of both
    th0, d, t_r = args[1], float(args[4][0]), float(args[5][0])
    gain = np.array([1.0, 1.3, 1.45, 0.7])
    got = tracked_rest_angles(
        lambda a, b, f, c, k, u: release_rest_angles(args[0], a, b, f, c, speed_scale=k, turn=u),
        tn.tables, gain, th0, d, t_r, 1.0, 0.0)  # fmt: skip
    on = [float(release_rest_angles(args[0], th0, d, tn.tables.forcings[j], t_r))
          for j in (3, 4, 5)]  # fmt: skip
    assert got[0] == pytest.approx(on[0], abs=1e-9) and got[1] == pytest.approx(on[1], abs=1e-9)
    assert got[2] == pytest.approx(0.5 * (on[1] + on[2]), abs=1e-9)
    # latency alone under computed torque: the release's own table, the arm late by the draw
    ct = _computed_torque(robot)
    late = tracked_noise(ct, traj, forcing, NoiseModel.paper().replace(latency_jitter=0.01), table)
    assert late.tables.forcings[0] is forcing and late.tables.factors.tolist() == [1.0]
    assert abs(float(success_rates(*args, late, 512, 1)[0] - base[0])) >= 0.01  # 0.656


def test_the_planner_hands_the_tracking_draws_to_the_full_release_solve(servo_case, monkeypatch):
    from types import SimpleNamespace

    import jaxpivot.action.release as release_mod
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.action.tracking_mc import TrackedNoise
    from jaxpivot.task._context import StageReporter, StageTimes
    from jaxpivot.task.braking import _release

    plan, robot = servo_case
    seen = []

    def fake(*a, noise=None, **k):
        seen.append(noise)
        return SimpleNamespace(feasible=True)

    monkeypatch.setattr(release_mod, "solve_release", fake)
    piv = plan.pivots[0]
    ctx = SimpleNamespace(robot=robot, scene=plan.scene_data, params=plan.params, seed=1,
                          stages=StageReporter(), timings=StageTimes(),
                          action_options={"noise": NoiseModel.paper_tracking().replace(
                              tracking_gain=0.3)})  # fmt: skip  (the test above's gain nodes)
    window = (piv.stop.forcing.t0 + 0.01, piv.stop.t_release)
    traj = _pivot_trajectory(plan)
    _release(ctx, piv.theta0, piv.stop.forcing, window, traj=traj)
    _release(ctx, piv.theta0, piv.stop.forcing, window, screen=True, traj=traj)
    ctx.action_options = {"noise": NoiseModel.paper()}
    _release(ctx, piv.theta0, piv.stop.forcing, window, traj=traj)
    assert isinstance(seen[0], TrackedNoise) and len(seen[0].tables.forcings) == 7
    assert type(seen[1]) is NoiseModel and type(seen[2]) is NoiseModel  # the screen; no source
