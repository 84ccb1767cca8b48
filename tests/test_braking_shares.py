"""Gentler braking (``brake_share`` of the timing law, ``brake_shares`` of the release family):
rest to rest within every limit, the braking within its share of the limits' room, longer and
softer than the time optimum's; the object released during it comes to rest where the stop
model predicts (against the independent world-frame integration of tests/reference.py); the
options are validated."""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference import PAPER, _skew, reference_stop
from sweep_path import sampled_motion, shoulder_elbow_sweep

from jaxpivot.arm.robot import shared_robot
from jaxpivot.errors import InvalidInputError, TimingInputError
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.pivot.stop import stop_swing
from jaxpivot.task.algorithm1 import plan_task
from jaxpivot.task.braking import forcing_table
from jaxpivot.task.scene import load_scene
from jaxpivot.timing.law import time_path
from jaxpivot.timing.release_family import check_brakes, peak_speed, timing_family

K = 0.5  # the gentler braking's share


@pytest.fixture(scope="module")
def robot():
    scene = load_scene("exp2")
    return shared_robot(scene.robot, scene.arm)


@pytest.fixture(scope="module")
def sweep(robot):
    """A 0.9 rad sweep of the shoulder and elbow from the neutral pose, timed with the
    time-optimal braking and with a braking at K of the limits' room (95 % of the efforts)."""
    path, tau = shoulder_elbow_sweep(robot)
    fast = time_path(robot, path, 0.0, n_grid=200, torque_limits=tau)
    soft = time_path(robot, path, 0.0, n_grid=200, torque_limits=tau, brake_share=K)
    return path, tau, fast, soft


def _dense(robot, tr):
    t, q, qd, qdd, motor = sampled_motion(robot, tr)
    gravity = np.array([robot.motor_torque(x, 0 * x, 0 * x) for x in q])
    return t, q, qd, qdd, motor, gravity


def test_gentler_braking_runs_rest_to_rest_within_its_share_of_the_limits(robot, sweep):
    """Every limit holds all along; after the peak speed the motor torques stay within
    g + K (+-tau - g) and the joint accelerations within K of their limits (1 % + the dense
    check's tolerance); the braking lasts longer and its peak deceleration is lower."""
    _, tau, fast, soft = sweep
    assert fast.feasible and soft.feasible, soft.message
    t, q, qd, qdd, motor, grav = _dense(robot, soft)
    assert np.allclose(qd[0], 0.0, atol=1e-9) and np.allclose(qd[-1], 0.0, atol=1e-9)
    assert np.all(np.abs(qd) <= robot.velocity_limits * 1.01)
    assert np.all(np.abs(qdd) <= robot.acceleration_limits * 1.01)
    assert np.all(np.abs(motor) <= tau * 1.01)
    ts, speed = peak_speed(robot, soft)
    after = t > ts[int(np.argmax(speed))] + 0.01
    room = np.where(motor[after] >= grav[after], tau - grav[after], tau + grav[after])
    assert np.all(np.abs(motor[after] - grav[after]) <= K * room + 0.02 * tau)
    assert np.all(np.abs(qdd[after]) <= K * robot.acceleration_limits * 1.02)
    # the full limits' braking does use more than that room somewhere
    tf, qf, _, qddf, motf, gravf = _dense(robot, fast)
    tsf, spf = peak_speed(robot, fast)
    late = tf > tsf[int(np.argmax(spf))] + 0.01
    used = np.max(np.abs(motf[late] - gravf[late]) / (tau + np.abs(gravf[late])))
    used_acc = np.max(np.abs(qddf[late]) / robot.acceleration_limits)
    assert max(used, used_acc) > K + 0.2
    brake_soft = soft.duration - ts[int(np.argmax(speed))]
    brake_fast = fast.duration - tsf[int(np.argmax(spf))]
    assert brake_soft > 1.4 * brake_fast and soft.duration > fast.duration
    dec = lambda tt, v: -np.min(np.gradient(v, tt))  # noqa: E731
    assert dec(ts, speed) < 0.75 * dec(tsf, spf)


def test_the_family_times_every_cruise_with_every_brake_share(robot, sweep):
    path, tau, fast, _ = sweep
    fam = timing_family(robot, path, (1.0, 0.8), brakes=(0.6, 1.0), optimum=fast, n_grid=200,
                        torque_limits=tau)  # fmt: skip
    assert [(m.share, m.brake) for m in fam] == [(1.0, 1.0), (1.0, 0.6), (0.8, 1.0), (0.8, 0.6)]
    assert all(m.trajectory.feasible for m in fam)
    assert math.isinf(fam[1].speed_cap) and fam[1].trajectory.duration > fast.duration
    assert fam[3].trajectory.duration > fam[2].trajectory.duration


class _TrajectoryMotion:
    """A timed arm motion as tests/reference.py's world-frame motion: the rotation plane's
    frame (``robot.plane_frame``: the pivot point and the plane's axes) differentiated by
    central differences (step ``h``) of the sampled joint motion on a ``step`` s grid, linear
    in between; at rest after the end."""

    def __init__(self, robot, traj, t_from, step=1e-4, h=2e-5):
        self.t_brake = T = float(traj.duration)
        self.g_world = np.asarray(robot.gravity, float)
        self.t = np.append(np.arange(t_from, T, step), T)
        offsets = np.array([-2, -1, 0, 1, 2]) * h
        tt = np.clip(np.clip(self.t, t_from + 2 * h, T - 2 * h)[:, None] + offsets, 0.0, T)
        q = traj.sample(tt.ravel())[0]
        F = np.array([robot.plane_frame(x) for x in q]).reshape(len(self.t), 5, 4, 4)
        R, p = F[:, :, :3, :3], F[:, :, :3, 3]
        self.R = R[:, 2]
        self.a = (p[:, 1] - 2 * p[:, 2] + p[:, 3]) / h**2

        def omega(k):  # the world angular velocity at the k-th offset
            W = np.einsum("nij,nkj->nik", (R[:, k + 1] - R[:, k - 1]) / (2 * h), R[:, k])
            return np.stack([W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0],
                             W[:, 1, 0] - W[:, 0, 1]], axis=1) / 2  # fmt: skip

        self.W, self.Wd = omega(2), (omega(3) - omega(1)) / (2 * h)

    def state(self, t):
        if t >= self.t_brake:
            return self.R[-1], np.zeros(3), np.zeros(3), np.zeros(3)
        i = int(np.clip(np.searchsorted(self.t, t) - 1, 0, len(self.t) - 2))
        u = (t - self.t[i]) / (self.t[i + 1] - self.t[i])
        lin = lambda x: (1 - u) * x[i] + u * x[i + 1]  # noqa: E731
        R = lin(self.R)
        U, _, Vt = np.linalg.svd(R)  # back onto the rotations
        return U @ Vt, lin(self.a), lin(self.W), lin(self.Wd)


def test_a_release_during_the_gentler_braking_lands_where_the_stop_model_predicts(robot, sweep):
    """The stop model on the planner's forcing table (1 ms rows) against the independent
    world-frame integration of the same arm motion (solve_ivp, events; tests/reference.py):
    the rest angle within 0.01 deg (0.003 deg measured)."""
    _, _, _, soft = sweep
    assert _skew is not None  # the reference's own helpers, imported with it
    params = ObjectParams(**PAPER)
    ts, speed = peak_speed(robot, soft, point=robot.pivot_point)
    t_release = float(ts[int(np.argmax(speed))])
    f = forcing_table(robot, soft, t_release - 0.05)
    motion = _TrajectoryMotion(robot, soft, t_release)
    for theta0, d in ((0.3, 0.0186), (-1.2, 0.0183)):
        ours = float(stop_swing(params, theta0, d, f, t_release).theta_f)
        ref, info = reference_stop(PAPER, motion, theta0=theta0, d=d, t_release=t_release,
                                   rtol=1e-9, atol=1e-11)  # fmt: skip
        assert abs(ours - theta0) > math.radians(2.0), "the case must swing"
        assert abs(ours - ref) <= math.radians(0.01), (math.degrees(ours), math.degrees(ref))


def test_bad_brake_shares_are_refused(robot, sweep):
    path = sweep[0]
    assert check_brakes((0.5, 0.7, 0.5)) == (1.0, 0.7, 0.5)
    for bad in ((), (0.0,), (1.5,), ("soft",), (math.nan,)):
        with pytest.raises(TimingInputError, match=r"brake shares .* in \(0, 1\]"):
            check_brakes(bad)
    for bad in (0.0, -0.2, 1.01, math.nan, "soft", None):
        with pytest.raises(TimingInputError, match=r"brake_share must be a number in \(0, 1\]"):
            time_path(robot, path, 0.0, n_grid=50, brake_share=bad)
    with pytest.raises(TimingInputError, match="rest-to-rest"):
        time_path(robot, path, 0.2, n_grid=50, brake_share=0.5)
    with pytest.raises(TimingInputError, match="solver='passes'"):
        time_path(robot, path, 0.0, n_grid=50, brake_share=0.5, solver="casadi")
    with pytest.raises(InvalidInputError, match=r"brake_shares must be numbers in \(0, 1\]"):
        plan_task("exp2", action_options={"brake_shares": (1.2,)})
