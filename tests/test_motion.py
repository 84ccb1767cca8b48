"""The gripper's motion along a trajectory (jaxpivot.arm.motion) against finite differences of
the forward kinematics, and the robot's dynamics helpers (RNEA, the s1 spring)."""

import math

import numpy as np
import pytest

from jaxpivot.arm.motion import gripper_motion, plane_channels
from jaxpivot.arm.robot import load_robot
from jaxpivot.errors import InvalidInputError

A = np.array([0.3, 0.2, -0.4, 0.3, 0.5, -0.3, 0.6])
W = np.array([1.0, 2.0, 1.5, 0.7, 2.5, 1.2, 3.0])


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _traj(robot, t):
    t = np.asarray(t, float)[..., None]
    return (robot.neutral + A * np.sin(W * t), A * W * np.cos(W * t), -A * W * W * np.sin(W * t))


def _plane(robot, t):
    return robot.plane_frame(_traj(robot, t)[0])


def _omega(Rdot, R):
    S = Rdot @ R.T
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


@pytest.mark.parametrize("t", [0.0, 0.37, 0.81])
def test_motion_matches_finite_differences(robot, t):
    h = 1e-4
    mo = gripper_motion(robot, *_traj(robot, [t]))
    P = {k: _plane(robot, t + k * h) for k in (-2, -1, 0, 1, 2)}
    v = (P[1][:3, 3] - P[-1][:3, 3]) / (2 * h)
    a = (P[1][:3, 3] - 2 * P[0][:3, 3] + P[-1][:3, 3]) / h**2
    w = _omega((P[1][:3, :3] - P[-1][:3, :3]) / (2 * h), P[0][:3, :3])
    w_p = _omega((P[2][:3, :3] - P[0][:3, :3]) / (2 * h), P[1][:3, :3])
    w_m = _omega((P[0][:3, :3] - P[-2][:3, :3]) / (2 * h), P[-1][:3, :3])
    np.testing.assert_allclose(mo.position[0], P[0][:3, 3], atol=1e-12)
    np.testing.assert_allclose(mo.R[0], P[0][:3, :3], atol=1e-12)
    np.testing.assert_allclose(mo.velocity[0], v, atol=1e-7)
    np.testing.assert_allclose(mo.accel[0], a, atol=1e-6)
    np.testing.assert_allclose(mo.omega[0], w, atol=1e-6)
    np.testing.assert_allclose(mo.omega_dot[0], (w_p - w_m) / (2 * h), atol=1e-5)


def test_plane_channels_give_the_planes_gravity(robot):
    t = np.array([0.0, 0.5])
    ch = plane_channels(gripper_motion(robot, *_traj(robot, t)), robot.gravity)
    for i, ti in enumerate(t):
        g_p, alpha = robot.gravity_in_plane(_traj(robot, ti)[0])
        gx, gy = ch.gravity[i]
        assert math.hypot(gx, gy) == pytest.approx(g_p, abs=1e-12)
        assert math.remainder(math.pi - math.atan2(gy, gx) - alpha, 2 * math.pi) == \
            pytest.approx(0.0, abs=1e-12)
    # at rest nothing moves
    q = robot.neutral[None]
    rest = plane_channels(gripper_motion(robot, q, 0 * q, 0 * q), robot.gravity)
    assert np.abs(rest.accel).max() == 0 and np.abs(rest.omega).max() == 0


def test_motion_rejects_bad_samples(robot):
    q = robot.neutral[None]
    with pytest.raises(InvalidInputError, match="shape"):
        gripper_motion(robot, q, q[:, :3], q)
    with pytest.raises(InvalidInputError, match="finite"):
        gripper_motion(robot, q * np.nan, q, q)
    with pytest.raises(InvalidInputError, match="gravity"):
        plane_channels(gripper_motion(robot, q, 0 * q, 0 * q), [0, 0])


def test_inverse_dynamics_and_the_spring(robot):
    q, qd, qdd = (x[0] for x in _traj(robot, [0.3]))
    tau = robot.inverse_dynamics(q, qd, qdd)
    # linear in qdd with the mass matrix: tau(qdd + e_j) - tau(qdd) = M[:, j], M symmetric > 0
    M = np.column_stack([robot.inverse_dynamics(q, qd, qdd + e) - tau for e in np.eye(7)])
    np.testing.assert_allclose(M, M.T, atol=1e-10)
    assert np.linalg.eigvalsh(M).min() > 0
    g = robot.gravity_torque(q)
    motor = robot.motor_torque(q, qd, qdd)
    s1 = robot.joint_names.index("right_s1")
    assert robot.gravity_compensated == ("right_s1",)
    assert motor[s1] == pytest.approx(tau[s1] - g[s1], abs=1e-12)
    others = np.arange(7) != s1
    np.testing.assert_array_equal(motor[others], tau[others])
    # the reason for the spring: gravity alone at neutral exceeds s1's effort limit
    assert abs(robot.gravity_torque(robot.neutral)[s1]) > robot.effort_limits[s1]
    np.testing.assert_array_equal(robot.effort_limits, [50, 50, 50, 50, 15, 15, 15])
    assert robot.d_hold == pytest.approx(0.012) and robot.finger_delay == pytest.approx(0.1)
