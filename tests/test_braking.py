"""Plans under the braking stop model (the default): the arm brakes to rest within its limits,
the fingers open during the braking and the object swings in the decelerating gripper."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from plans import default_plan

from jaxpivot.action.noise import NoiseModel
from jaxpivot.arm.motion import gripper_motion, plane_channels
from jaxpivot.arm.robot import shared_robot
from jaxpivot.errors import InvalidInputError, TaskInfeasibleError
from jaxpivot.pivot.stop import stop_swing
from jaxpivot.sim.execution import simulate
from jaxpivot.task.algorithm1 import plan_task
from jaxpivot.task.output import write_plan
from jaxpivot.task.scene import load_scene

SCENES = ("exp1", "exp2", "exp3")


@pytest.fixture(scope="module")
def plans():
    return {name: default_plan(name) for name in SCENES}


def _robot(name):
    scene = load_scene(name)
    return shared_robot(scene.robot, scene.arm)


@pytest.mark.parametrize("name", SCENES)
def test_every_segment_ends_at_rest_within_every_limit(plans, name):
    """Dense check (2 ms) of velocity, acceleration and the motors' torques (RNEA, s1's
    gravity carried by its spring) on every segment; each ends at rest."""
    plan, robot = plans[name], _robot(name)
    t_prev = 0.0
    for seg in plan.segments:
        tr = seg.trajectory
        assert tr.feasible and not tr.final_velocity_nonzero
        assert seg.t_start >= t_prev - 1e-12
        t_prev = seg.t_start + tr.duration
        t = np.linspace(0.0, tr.duration, int(tr.duration / 0.002) + 2)
        q, qd, qdd = tr.sample(t)
        assert np.allclose(qd[-1], 0.0, atol=1e-9)
        assert np.all(np.abs(qd) <= robot.velocity_limits * 1.01)
        assert np.all(np.abs(qdd) <= robot.acceleration_limits * 1.01)
        tau = np.array([robot.motor_torque(*x) for x in zip(q, qd, qdd, strict=True)])
        assert np.all(np.abs(tau) <= robot.effort_limits * 1.01)


@pytest.mark.parametrize("name", SCENES)
def test_release_during_the_braking_lands_within_delta(plans, name):
    plan, robot = plans[name], _robot(name)
    p = plan.pivot
    seg = plan.segments[p.segment]
    T = seg.trajectory.duration
    assert p.stop_model == "braking" and p.stop is not None
    assert abs(p.theta_f - p.theta_d) <= plan.delta
    assert 0.0 < p.stop.t_release <= T and p.stop.braking[1] == pytest.approx(T)
    (event,) = seg.gripper_events
    assert event.what == "release" and event.finger_distance == p.d
    assert event.time == pytest.approx(p.stop.t_release - robot.finger_delay)
    # the predicted swing starts held at theta0 at the release and ends at theta_f
    assert p.stop.predicted_t[0] == pytest.approx(p.stop.t_release)
    assert p.stop.predicted_theta[0] == pytest.approx(p.theta0)
    assert p.stop.predicted_theta[-1] == pytest.approx(p.theta_f, abs=1e-6)
    assert p.stop.hold_margin > 0 and p.gripper_end_speed == 0.0


@pytest.mark.parametrize("name", SCENES)
def test_forcing_table_is_the_gripper_motion_and_gives_the_prediction(plans, name):
    plan, robot = plans[name], _robot(name)
    p = plan.pivot
    f, tr = p.stop.forcing, plan.segments[p.segment].trajectory
    times = float(f.t0) + float(f.dt) * np.arange(f.size)
    inside = np.flatnonzero(times >= 0.0)[:: max(1, f.size // 7)]
    ch = plane_channels(gripper_motion(robot, *tr.sample(times[inside])), robot.gravity)
    np.testing.assert_allclose(np.asarray(f.gravity)[inside], ch.gravity, atol=1e-12)
    np.testing.assert_allclose(np.asarray(f.accel)[inside], ch.accel, atol=1e-9)
    np.testing.assert_allclose(np.asarray(f.omega)[inside], ch.omega[:, :2], atol=1e-12)
    res = stop_swing(plan.params, p.theta0, p.d, f, p.stop.t_release)
    assert float(res.theta_f) == pytest.approx(p.theta_f, abs=1e-9)
    # the gripper at rest at the end: the last row's field is the stop pose's gravity
    g_p, alpha = robot.gravity_in_plane(p.q_stop)
    assert tuple(map(float, f.final_field())) == pytest.approx((g_p, alpha), abs=1e-9)


@pytest.mark.parametrize("name", SCENES)
def test_no_finger_error_of_the_planning_noise_drops_the_object(plans, name):
    """The planned grip keeps every draw of the paper's +-0.5 mm finger error closed on the
    object (d + 0.5 mm < d0): a draw that opens to d0 drops it, a miss no re-pivot undoes.
    exp3's turned pose puts theta_d on gravity's balance line, where friction need hold almost
    nothing; its release used to open to 18.62 mm of d0 = 18.9 and drop 22 % of the runs."""
    plan = plans[name]
    d0 = float(np.min(np.asarray(plan.params.d0)))
    assert plan.pivot.d + NoiseModel.paper().finger_distance < d0
    res = simulate(plan, NoiseModel.paper(), n=200, seed=5, scene=name)
    assert np.all(res.record["d"] < d0) and np.all(np.isfinite(res.theta_f))


def test_zero_noise_simulation_reproduces_the_braking_plan(plans):
    plan = plans["exp2"]
    res = simulate(plan, NoiseModel.none(), n=16, scene="exp2")
    np.testing.assert_allclose(res.theta_f, plan.pivot.theta_f, atol=1e-9)
    noisy = simulate(plan, NoiseModel.paper(), n=256, seed=3, scene="exp2")
    assert 0.0 < noisy.success_rate < 1.0 and np.isnan(noisy.record["omega0"]).all()


def test_outputs_carry_the_release(plans, tmp_path):
    plan = plans["exp3"]
    write_plan(plan, _robot("exp3"), tmp_path, figures=False)
    doc = json.loads((tmp_path / "plan.json").read_text())
    piv = doc["pivots"][0]
    assert piv["stop_model"] == "braking" and piv["d_hold"] == pytest.approx(0.012)
    assert set(piv["predicted"]) == {"t", "theta"} and len(piv["predicted"]["t"]) > 10
    assert piv["t_release"] <= piv["braking"][1]
    for k, seg in enumerate(doc["segments"]):
        traj = json.loads((tmp_path / f"trajectory_{k}.json").read_text())
        assert traj["final_velocity_nonzero"] is False
        assert traj["gripper_events"] == seg["gripper_events"]
    # the split's last segment grips the object again before it moves on
    assert doc["segments"][-1]["gripper_events"][0]["what"] == "grip"


def test_a_weak_carrying_grip_is_refused():
    robot = copy.copy(_robot("exp1"))
    robot.d_hold = 0.0188  # 0.1 mm of squeeze: gravity alone beats it
    with pytest.raises(TaskInfeasibleError, match="carrying grip slips"):
        plan_task("exp1", robot=robot, allow_split=False)


def test_impulse_model_conserves_angular_momentum():
    plan = plan_task("exp2", stop_model="impulse")
    p, robot = plan.pivot, _robot("exp2")
    assert p.stop is None and p.stop_model == "impulse"
    tr = plan.segments[p.segment].trajectory
    R = robot.plane_frame(tr.q[-1])[:3, :3]
    v = robot.jacobian(tr.q[-1], point=robot.pivot_point)[:3] @ tr.qd[-1]
    omega_g = float((robot.jacobian(tr.q[-1])[3:] @ tr.qd[-1]) @ R[:, 2])
    par = plan.params
    J = par.inertia + par.mass * par.r**2
    r_perp = robot.r_perp(tr.q[-1], p.theta0)
    expect = omega_g + par.mass * par.r**2 / J * float(v @ r_perp) / par.r
    assert p.omega0 == pytest.approx(expect, rel=2e-3)
    assert abs(omega_g) > 0.1  # exp2's waypoint leaves the gripper turning: eq. 6 misses it


def test_unknown_stop_model_is_refused():
    with pytest.raises(InvalidInputError, match="stop_model"):
        plan_task("exp1", stop_model="magic")


@pytest.mark.parametrize("name", SCENES)
def test_the_nominal_plan_aims_at_theta_d(plans, name):
    """Issue 28.3: robustness comes from the choice of action, not from an off-centre aim:
    at the defaults the predicted rest angle lies within delta / 4 (0.72 deg) of theta_d
    (before: 2.67, 2.61 and 87.65 deg for theta_d 0, 0 and 90 deg)."""
    p = plans[name].pivot
    delta = load_scene(name).integration.delta
    assert abs(p.theta_f - p.theta_d) <= delta / 4
    assert float(p.stop.predicted_theta[-1]) == pytest.approx(p.theta_f, abs=1e-3)
