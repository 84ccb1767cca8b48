"""Tests of jaxpivot.arm.robot and the robot file format (robots/baxter/robot.toml)."""

import math
from pathlib import Path

import numpy as np
import pytest

from jaxpivot.arm.robot import load_robot
from jaxpivot.arm.robot_file import read_robot_file
from jaxpivot.errors import InvalidInputError, RobotFileError, UnreachablePoseError
from jaxpivot.resources import robots_dir

BAXTER_TOML = robots_dir() / "baxter" / "robot.toml"


@pytest.fixture(scope="module")
def robot():
    return load_robot("baxter")


def pose(R, p):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def random_qs(robot, n, seed=0, shrink=0.05):
    rng = np.random.default_rng(seed)
    return [rng.uniform(robot.lower + shrink, robot.upper - shrink) for _ in range(n)]


def rot_log(R):
    """World-frame rotation vector of a small rotation R (numpy only)."""
    c = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    a = math.acos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return w / 2 if a < 1e-9 else a / (2 * math.sin(a)) * w


def test_baxter_loads_with_urdf_limits(robot):
    assert robot.joint_names == ("right_s0", "right_s1", "right_e0", "right_e1",
                                 "right_w0", "right_w1", "right_w2")
    assert robot.nq == 7
    np.testing.assert_allclose(robot.velocity_limits, [1.5] * 4 + [4.0] * 3)
    np.testing.assert_allclose(robot.acceleration_limits, [10, 13, 24, 37, 110, 125, 350])
    assert robot.lower[1] == pytest.approx(-2.147) and robot.upper[3] == pytest.approx(2.618)
    for a in (robot.lower, robot.upper, robot.neutral, robot.velocity_limits):
        assert a.dtype == np.float64 and a.shape == (7,)
    assert robot.in_limits(robot.neutral)
    assert not robot.in_limits(robot.upper + 0.01)
    assert robot.in_limits(robot.upper + 0.01, tol=0.02)


def test_left_arm_and_path_loading():
    left = load_robot(BAXTER_TOML, arm="left")
    assert left.joint_names[0] == "left_s0"
    # the left hand mirrors the right one across the base's xz plane
    right = load_robot(str(BAXTER_TOML))
    pl, pr = left.gripper_pose(left.neutral)[:3, 3], right.gripper_pose(right.neutral)[:3, 3]
    np.testing.assert_allclose(pl, pr * [1, -1, 1], atol=1e-9)


def test_robots_env_var(tmp_path, monkeypatch):
    (tmp_path / "mybot").mkdir()
    (tmp_path / "mybot" / "robot.toml").write_text(BAXTER_TOML.read_text())
    monkeypatch.setenv("JAXPIVOT_ROBOTS", str(tmp_path))
    assert read_robot_file("mybot").source == tmp_path / "mybot" / "robot.toml"
    with pytest.raises(RobotFileError, match="unknown robot"):
        read_robot_file("nobot")


def test_gripper_frame_convention(robot):
    """Fingers close along gripper y; the gripper frame sits 0.27125 m along the w2 axis."""
    T = robot.gripper_pose(robot.neutral)
    assert T.shape == (4, 4) and T[3, 3] == 1.0
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    P = robot.plane_frame(robot.neutral)
    np.testing.assert_allclose(P[:3, 2], T[:3, 1], atol=1e-12)       # plane z = closing axis
    np.testing.assert_allclose(P[:3, 0], T[:3, 2], atol=1e-12)       # theta = 0 along approach
    np.testing.assert_allclose(P[:3, 3], T[:3, 3] - 0.015 * T[:3, 2], atol=1e-12)


def test_jacobian_matches_finite_differences(robot):
    h = 1e-6
    for q in random_qs(robot, 5, seed=3):
        for point in (None, robot.pivot_point, np.array([0.03, -0.02, 0.1])):
            J = robot.jacobian(q, point=point)
            assert J.shape == (6, 7)
            off = np.zeros(3) if point is None else point
            for i in range(7):
                dq = np.zeros(7)
                dq[i] = h
                Tp, Tm = robot.gripper_pose(q + dq), robot.gripper_pose(q - dq)
                dp = ((Tp[:3, :3] @ off + Tp[:3, 3]) - (Tm[:3, :3] @ off + Tm[:3, 3])) / (2 * h)
                np.testing.assert_allclose(J[:3, i], dp, atol=1e-7)
                np.testing.assert_allclose(J[3:, i], rot_log(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h),
                                           atol=1e-7)


def test_point_velocities_are_finite_differences_of_the_pose(robot):
    """The batched velocities against central differences of forward kinematics (an
    independent route), for the gripper origin and for the pivot point; and bit-near the
    per-configuration Jacobian's rows."""
    rng = np.random.default_rng(3)
    q = rng.uniform(robot.lower + 0.1, robot.upper - 0.1, (6, robot.nq))
    dq = rng.normal(size=(6, robot.nq))
    h = 1e-6
    for point in (None, robot.pivot_point):
        off = np.zeros(3) if point is None else point

        def pos(x):
            T = robot.gripper_pose(x)
            return T[:3, 3] + T[:3, :3] @ off  # noqa: B023

        v = robot.point_velocities(q, dq, point)
        pairs = list(zip(q, dq, strict=True))
        fd = np.array([(pos(a + h * b) - pos(a - h * b)) / (2 * h) for a, b in pairs])
        np.testing.assert_allclose(v, fd, atol=1e-7)
        rows = np.array([(robot.jacobian(a) if point is None else
                          robot.jacobian(a, point=point))[:3] @ b for a, b in pairs])
        np.testing.assert_allclose(v, rows, rtol=0, atol=1e-13)


@pytest.mark.parametrize("q, dq, point, match", [
    (np.zeros((2, 3)), np.zeros((2, 3)), None, "shape"),
    (np.zeros((2, 7)), np.zeros((3, 7)), None, "shape"),
    (np.full((2, 7), np.nan), np.zeros((2, 7)), None, "finite"),
    (np.zeros((2, 7)), np.zeros((2, 7)), (0.0, np.inf, 0.0), "point must be a finite"),
])  # fmt: skip
def test_point_velocities_refuse_bad_input(robot, q, dq, point, match):
    with pytest.raises(InvalidInputError, match=match):
        robot.point_velocities(q, dq, point)


def test_ik_round_trips(robot):
    for k, q in enumerate(random_qs(robot, 12, seed=4)):
        T = robot.gripper_pose(q)
        q_ik = robot.ik(T, seed=k)
        assert robot.in_limits(q_ik)
        T_ik = robot.gripper_pose(q_ik)
        assert np.linalg.norm(T_ik[:3, 3] - T[:3, 3]) < 1e-4
        assert np.linalg.norm(rot_log(T_ik[:3, :3] @ T[:3, :3].T)) < 1e-3


def test_ik_is_reproducible_and_position_only(robot):
    T = robot.gripper_pose(random_qs(robot, 1, seed=5)[0])
    q_start = robot.neutral + 1.0
    q_start = np.clip(q_start, robot.lower, robot.upper)
    a, b = robot.ik(T, q_seed=q_start, seed=7), robot.ik(T, q_seed=q_start, seed=7)
    np.testing.assert_array_equal(a, b)
    T2 = T.copy()
    T2[:3, :3] = np.eye(3)
    q = robot.ik(T2, position_only=True)
    assert np.linalg.norm(robot.gripper_pose(q)[:3, 3] - T[:3, 3]) < 1e-4


def test_ik_unreachable_raises(robot):
    T = pose(np.eye(3), [3.0, 0.0, 0.0])
    with pytest.raises(UnreachablePoseError, match=r"residual position [12]\.\d+ m") as info:
        robot.ik(T, restarts=3)
    assert "[3.0, 0.0, 0.0]" in str(info.value)


def test_a_stalled_ik_try_stops_early_with_the_same_answer(robot, monkeypatch):
    """A try whose step no longer moves the joints (STALL_STEP) ends there: an unreachable
    pose fails after far fewer kinematics calls with the same residuals in its message, and
    reachable poses give bit for bit the joints of the tries run to the end."""
    import pinocchio as pin

    from jaxpivot.arm import robot as robot_module

    calls = {"n": 0}
    fk = pin.framesForwardKinematics

    def counted(*args):
        calls["n"] += 1
        return fk(*args)

    monkeypatch.setattr(pin, "framesForwardKinematics", counted)
    # reachable positions, orientations the wrist cannot take: tries end at a joint limit
    T0, rng = robot.gripper_pose(robot.neutral), np.random.default_rng(0)
    far = []
    for _ in range(8):
        T = T0.copy()
        axis = rng.standard_normal(3)
        T[:3, :3] = pin.exp3(axis / np.linalg.norm(axis) * rng.uniform(1.5, 3.1)) @ T0[:3, :3]
        T[:3, 3] += rng.uniform(-0.3, 0.3, 3)
        far.append(T)
    far = [far[k] for k in (3, 6, 7)]
    poses = [robot.gripper_pose(q) for q in random_qs(robot, 4, seed=9)]

    def run():
        calls["n"], msgs = 0, []
        for T in far:
            with pytest.raises(UnreachablePoseError) as info:
                robot.ik(T, restarts=3)
            msgs.append(str(info.value))
        return msgs, calls["n"], [robot.ik(T, seed=k) for k, T in enumerate(poses)]

    msg, n, qs = run()
    monkeypatch.setattr(robot_module, "STALL_STEP", -1.0)  # never: every try to max_iters
    msg_full, n_full, qs_full = run()
    n_reach = n_full - 3 * 4 * 150  # the reachable poses' calls (the same in both runs)
    assert n - n_reach < 0.9 * (n_full - n_reach), (n, n_full)
    assert msg == msg_full
    assert all(a.tobytes() == b.tobytes() for a, b in zip(qs, qs_full, strict=True))


# fingers parallel to the ground (approach = world x), gripper x up: plane vertical, -y_plane down
R_HORIZONTAL = np.column_stack([[0.0, 0, 1], [0, -1.0, 0], [1.0, 0, 0]])


def rot_about(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


@pytest.mark.parametrize("R, g_p, alpha_deg", [
    (R_HORIZONTAL, 9.81, -90.0),
    # roll 60 deg about the approach axis: the plane tilts, g_p = 9.81 cos 60, alpha unchanged
    (R_HORIZONTAL @ rot_about([0, 0, 1], math.radians(60)), 9.81 * 0.5, -90.0),
    # approach pitched 20 deg down (about the closing axis): gravity at -70 deg, alpha = -110
    (rot_about([0, 1, 0], math.radians(20)) @ R_HORIZONTAL, 9.81, -110.0),
])
def test_gravity_in_plane_at_constructed_poses(robot, R, g_p, alpha_deg):
    q = robot.ik(pose(R, [0.75, -0.45, 0.2]))
    got_g, got_alpha = robot.gravity_in_plane(q)
    assert got_g == pytest.approx(g_p, abs=1e-3)
    assert math.degrees(got_alpha) == pytest.approx(alpha_deg, abs=0.05)


def test_r_perp_and_pivot_velocity_sign(robot):
    """omega0 = v . r_perp / r is positive when the pivot moves along r_perp (eq. 6)."""
    q = robot.ik(pose(R_HORIZONTAL, [0.75, -0.45, 0.2]))
    np.testing.assert_allclose(robot.r_perp(q, 0.0), [0, 0, 1], atol=1e-4)   # theta 0: up
    np.testing.assert_allclose(robot.r_perp(q, math.pi / 2), [-1, 0, 0], atol=1e-4)
    Jp = robot.jacobian(q, point=robot.pivot_point)
    dq = np.linalg.lstsq(Jp[:3], [0.0, 0.0, 0.2], rcond=None)[0]          # pivot moves up
    assert (Jp[:3] @ dq) @ robot.r_perp(q, 0.0) / 0.084 == pytest.approx(0.2 / 0.084, rel=1e-6)


def test_invalid_q(robot):
    with pytest.raises(InvalidInputError, match="finite"):
        robot.gripper_pose(np.full(7, np.nan))
    with pytest.raises(InvalidInputError, match="shape"):
        robot.jacobian(np.zeros(6))
    with pytest.raises(InvalidInputError):
        robot.in_limits([0, 0, 0, 0, 0, 0, float("nan")])


@pytest.mark.parametrize("kw, words", [
    ({"restarts": 10**9}, r"restarts must be an integer in \[0, 1000\], got 1000000000"),
    ({"restarts": -1}, "restarts must be an integer"),
    ({"max_iters": 0}, r"max_iters must be an integer in \[1, 10000\], got 0"),
    ({"pos_tol": float("nan")}, "pos_tol must be finite and > 0, got nan"),
    ({"damping": 0.0}, "damping must be finite and > 0"),
    ({"seed": "a"}, "seed must be an integer >= 0, got 'a'"),
])
def test_ik_settings_are_refused_before_any_try(robot, kw, words):
    """10^9 restarts on a pose out of reach ran for hours; -1 reported "IK failed after 0
    tries" as if the pose were the problem."""
    far = np.eye(4)
    far[:3, 3] = 5.0  # 5 m away: no try converges
    with pytest.raises(InvalidInputError, match=words):
        robot.ik(far, **kw)


def _edited(tmp_path: Path, old: str, new: str) -> Path:
    text = BAXTER_TOML.read_text()
    assert old in text
    path = tmp_path / "robot.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, key", [
    ('default_arm = "right"', 'default_arm = "right"\ncolour = "red"', "colour"),
    ('gripper_frame = "right_gripper"', 'gripper_frame = "right_gripper"\nspeed = 1', "speed"),
    ('acceleration_limits = [10.0, 13.0, 24.0, 37.0, 110.0, 125.0, 350.0]\n', "",
     "arms.right.acceleration_limits"),
    ('acceleration_limits = [10.0, 13.0, 24.0, 37.0, 110.0, 125.0, 350.0]',
     'acceleration_limits = { value = [10.0, 13.0, 24.0, 37.0, 110.0, 125.0, 350.0], '
     'unit = "m/s" }',
     "arms.right.acceleration_limits"),
    ('positions = ["5.7 mm", "-5.7 mm"]', 'positions = ["5.7 deg", "-5.7 mm"]',
     r"arms.right.fingers.positions\[0\]"),
    ('origin = [0.0, 0.0, -0.015]', 'origin = [0.0, 0.0, -15.0]', "arms.right.plane.origin"),
    ('x_axis = [0.0, 0.0, 1.0]', 'x_axis = [0.0, 1.0, 0.0]', "arms.right.plane"),
    ('"right_w2"]', '"right_w9"]', "arms.right.joints"),
    ('urdf = "example-robot-data', 'urdf = "nowhere', "urdf"),
    ('gripper_frame = "right_gripper"', 'gripper_frame = "right_grip"',
     "arms.right.gripper_frame: frame 'right_grip' is not in"),
    ('["right_s0", "right_s1",', '["right_s1", "right_s0",', "arms.right.joints: list the joints "
     "base to tip"),
    ('head_pan = 0.0', 'head_pan = 0.0\nno_such_joint = 0.0', "locked: joint 'no_such_joint'"),
])  # fmt: skip
def test_robot_file_errors_name_the_key(tmp_path, old, new, key):
    with pytest.raises(RobotFileError, match=key):
        load_robot(_edited(tmp_path, old, new))


def test_robot_file_units_convert(tmp_path):
    path = _edited(tmp_path, "acceleration_limits = [10.0, 13.0, 24.0, 37.0, 110.0, 125.0, 350.0]",
                   'acceleration_limits = { value = [180, 180, 180, 180, 360, 360, 360], '
                   'unit = "deg/s^2" }')
    spec = read_robot_file(path)
    np.testing.assert_allclose(spec.arm.acceleration_limits, np.radians([180] * 4 + [360] * 3))
    assert spec.arm.finger_positions[0] == pytest.approx(0.0057)


def test_acceleration_limits_are_within_the_effort_limits_joint_by_joint():
    """The robot file's claim: one joint accelerating at its limit from rest never needs more
    than its effort limit (motor torque, s1's gravity carried by the spring), anywhere."""
    robot = load_robot()
    rng = np.random.default_rng(1)
    zero = np.zeros(robot.nq)
    for q in rng.uniform(robot.lower, robot.upper, size=(300, robot.nq)):
        for j in range(robot.nq):
            qdd = zero.copy()
            for sign in (1.0, -1.0):
                qdd[j] = sign * robot.acceleration_limits[j]
                tau = robot.motor_torque(q, zero, qdd)
                assert abs(tau[j]) <= robot.effort_limits[j] * (1 + 1e-9)


@pytest.mark.parametrize("old,new,match", [
    ('d_hold = "12 mm"', 'd_hold = "12 s"', "unit 's' is a time"),
    ('d_hold = "12 mm"', 'd_hold = "-1 mm"', "d_hold"),
    ('finger_delay = "100 ms"', 'finger_delay = "10 s"', "finger_delay"),
    ('gravity_compensated = ["right_s1"]', 'gravity_compensated = ["left_s1"]', "not joints"),
    ('[arms.right.gripper]', '[arms.right.gripper]\nspeed = 1', "unknown key"),
])
def test_robot_file_rejects_bad_gripper_fields(tmp_path, old, new, match):
    with pytest.raises(RobotFileError, match=match):
        read_robot_file(_edited(tmp_path, old, new))
