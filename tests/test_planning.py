"""Path planning on Baxter: RRTConnect paths around obstacles, soft waypoints, Cartesian lines,
the dense re-check and the error cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxpivot.arm.collision import Box, ObjectShape
from jaxpivot.arm.robot import load_robot
from jaxpivot.errors import (
    GoalInCollisionError,
    InvalidInputError,
    NoPathFoundError,
    StartInCollisionError,
    UnreachablePoseError,
)
from jaxpivot.path.cartesian import plan_cartesian_line, rotation_log
from jaxpivot.path.check import densify, verify_path
from jaxpivot.path.rrt import check_waypoint, plan_path
from jaxpivot.task.poses import pose_from_xyz_rpy
from jaxpivot.task.scene import load_scene

DOWN = np.radians([180.0, 0.0, 90.0])  # gripper pointing down
# two configurations, gripper pointing down 0.55 m apart in y, separated by a wall
Q_A = np.array([0.286, -0.597, -0.1, 1.019, 0.091, 1.153, 0.978])
Q_B = np.array([1.082, -0.832, -0.078, 1.49, 0.066, 0.916, 1.769])
THETA = 0.3
OBJECT = ObjectShape(0.17, 0.025, 0.018)


@pytest.fixture(scope="module")
def robot():
    return load_robot("baxter")


@pytest.fixture(scope="module")
def walled(robot):
    wall = Box("wall", (0.4, 0.04, 0.5), pose_from_xyz_rpy((0.7, -0.38, 0.0), (0, 0, 0)))
    return robot.collision_checker(obstacles=(wall,), grasped=OBJECT, margin=0.01)


def assert_valid_path(robot, checker, res, q_start, q_goal, theta):
    q = res.q
    np.testing.assert_array_equal(q[0], q_start)
    np.testing.assert_allclose(q[-1], q_goal, atol=1e-12)
    assert np.max(np.abs(np.diff(q, axis=0))) <= 0.01 + 1e-12
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
    # every returned row, and an even denser re-sampling, is collision-free
    assert all(checker.is_free(row, theta) for row in q)
    assert verify_path(robot, checker, densify(q, 0.004), object_angle=theta, max_step=0.004) \
        is None
    assert res.positions.shape == (len(q), 3)
    rows = np.linspace(0, len(q) - 1, 5).astype(int)
    np.testing.assert_allclose(res.positions[rows],
                               [robot.gripper_pose(q[i])[:3, 3] for i in rows])
    np.testing.assert_allclose(res.positions[-1], robot.gripper_pose(q_goal)[:3, 3])


def test_path_around_obstacle(robot, walled):
    direct = densify(np.stack([Q_A, Q_B]), 0.01)
    assert verify_path(robot, walled, direct, object_angle=THETA) is not None  # wall in the way
    res = plan_path(robot, walled, Q_A, Q_B, object_angle=THETA, seed=2)
    assert res.ok and res.status == "ok"
    assert_valid_path(robot, walled, res, Q_A, Q_B, THETA)
    assert 0 < res.collision_time < res.planning_time and res.n_checks > len(res.q)
    assert 0 < res.collision_share < 1


def test_same_seed_same_path(robot, walled):
    a = plan_path(robot, walled, Q_A, Q_B, object_angle=THETA, seed=5)
    b = plan_path(robot, walled, Q_A, Q_B, object_angle=THETA, seed=5)
    np.testing.assert_array_equal(a.q, b.q)
    c = plan_path(robot, walled, Q_A, Q_B, object_angle=THETA, seed=6)
    assert c.ok  # another seed: another (valid) path, usually different
    assert_valid_path(robot, walled, c, Q_A, Q_B, THETA)


def test_pose_goal_and_no_ompl_output(robot, walled, capfd):
    goal = robot.gripper_pose(Q_B)
    res = plan_path(robot, walled, Q_A, goal, object_angle=THETA, seed=1)
    np.testing.assert_allclose(robot.gripper_pose(res.q[-1])[:3, 3], goal[:3, 3], atol=2e-4)
    assert np.linalg.norm(rotation_log(robot.gripper_pose(res.q[-1])[:3, :3] @ goal[:3, :3].T)) \
        < 2e-3
    out = capfd.readouterr()
    assert out.out == "" and out.err == ""


def test_straight_line_when_free(robot):
    checker = robot.collision_checker(grasped=OBJECT)
    res = plan_path(robot, checker, Q_A, Q_B, object_angle=THETA, try_direct=True)
    t = np.linspace(0, 1, len(res.q))[:, None]
    np.testing.assert_allclose(res.q, Q_A + t * (Q_B - Q_A), atol=1e-12)


def test_start_in_collision(robot):
    q = Q_A
    p = robot.gripper_pose(q)[:3, 3]
    block = Box("block", (0.1, 0.1, 0.1), pose_from_xyz_rpy(p, (0, 0, 0)))
    checker = robot.collision_checker(obstacles=(block,), grasped=OBJECT)
    with pytest.raises(StartInCollisionError, match="block"):
        plan_path(robot, checker, q, Q_B, object_angle=THETA)
    with pytest.raises(GoalInCollisionError, match="block"):
        plan_path(robot, checker, Q_B, q, object_angle=THETA)
    with pytest.raises(StartInCollisionError, match="joint limits"):
        plan_path(robot, checker, robot.upper + 0.1, Q_B)


def test_goal_unreachable(robot, walled):
    far = pose_from_xyz_rpy((2.5, -0.5, 0.0), DOWN)
    with pytest.raises(UnreachablePoseError, match="unreachable"):
        plan_path(robot, walled, Q_A, far, object_angle=THETA, n_ik_seeds=2)


def enclosure(centre, h=0.15, t=0.01, hole=0.07):
    """A closed box of half-size h (m) around centre, walls t thick, with a square hole of
    half-size ``hole`` in the top wall (for the forearm)."""
    walls = []
    for axis in range(3):
        for sign in (-1, 1):
            if axis == 2 and sign == 1:
                z = centre[2] + h
                for k, (dx, dy, sx, sy) in enumerate([
                        (-(h + hole) / 2, 0, h - hole, 2 * h), ((h + hole) / 2, 0, h - hole, 2 * h),
                        (0, -(h + hole) / 2, 2 * hole, h - hole),
                        (0, (h + hole) / 2, 2 * hole, h - hole)]):
                    walls.append(Box(f"top{k}", (sx, sy, t), pose_from_xyz_rpy(
                        (centre[0] + dx, centre[1] + dy, z), (0, 0, 0))))
                continue
            size = [2 * h + t] * 3
            size[axis] = t
            c = np.array(centre, dtype=float)
            c[axis] += sign * h
            walls.append(Box(f"wall{axis}{sign}", tuple(size), pose_from_xyz_rpy(c, (0, 0, 0))))
    return tuple(walls)


def test_no_path_within_time_limit(robot):
    # the goal's gripper and object sit in a closed box (a hole for the forearm): free inside,
    # reachable only through a narrow passage, not within 20 ms
    centre = robot.gripper_pose(Q_B)[:3, 3] + np.array([0.0, 0.0, -0.05])
    checker = robot.collision_checker(obstacles=enclosure(centre), grasped=OBJECT)
    assert checker.is_free(Q_B, THETA)
    with pytest.raises(NoPathFoundError, match="time_limit"):
        plan_path(robot, checker, Q_A, Q_B, object_angle=THETA, time_limit=0.02)


def test_bad_arguments(robot, walled):
    with pytest.raises(InvalidInputError, match="seed"):
        plan_path(robot, walled, Q_A, Q_B, seed=0)
    with pytest.raises(InvalidInputError, match="goal"):
        plan_path(robot, walled, Q_A, np.zeros(3))
    with pytest.raises(InvalidInputError, match="on_waypoint_failure"):
        plan_path(robot, walled, Q_A, Q_B, on_waypoint_failure="ignore")


def test_soft_waypoints(robot, walled):
    # a reachable waypoint above the wall is used and the path passes through it
    wp = pose_from_xyz_rpy((0.7, -0.38, 0.45), DOWN)
    ok = check_waypoint(robot, walled, wp, q_seed=Q_A, object_angle=THETA)
    assert ok.status == "used"
    far = pose_from_xyz_rpy((2.5, 0.0, 0.0), DOWN)
    assert check_waypoint(robot, walled, far, object_angle=THETA, n_seeds=2).status == \
        "unreachable"
    inside = robot.gripper_pose(Q_A)
    inside[:3, 3] = (0.7, -0.38, 0.0)  # in the wall
    assert check_waypoint(robot, walled, inside, object_angle=THETA).status == "in_collision"

    res = plan_path(robot, walled, Q_A, Q_B, waypoints=[wp], object_angle=THETA, seed=3)
    assert res.status == "ok" and res.waypoints[0].status == "used"
    (i,) = res.via_indices
    np.testing.assert_array_equal(res.q[i], res.waypoints[0].q)
    np.testing.assert_allclose(res.positions[i], wp[:3, 3], atol=2e-4)
    assert_valid_path(robot, walled, res, Q_A, Q_B, THETA)

    # an unreachable waypoint is reported and skipped ...
    res = plan_path(robot, walled, Q_A, Q_B, waypoints=[far, wp], object_angle=THETA,
                    n_ik_seeds=2)
    assert res.status == "waypoint_skipped" and res.ok
    assert [w.status for w in res.waypoints] == ["unreachable", "used"]
    assert "unreachable" in res.waypoints[0].message
    assert_valid_path(robot, walled, res, Q_A, Q_B, THETA)
    # ... or stops planning
    res = plan_path(robot, walled, Q_A, Q_B, waypoints=[far, wp], object_angle=THETA,
                    n_ik_seeds=2, on_waypoint_failure="return")
    assert res.status == "waypoint_failed" and not res.ok and res.q.shape == (0, 7)
    assert [w.status for w in res.waypoints] == ["unreachable", "not_tried"]


def test_dense_recheck_catches_what_discrete_checks_miss(robot, walled):
    # a path that jumps over the wall in one step: densified and re-checked it fails
    bad = np.stack([Q_A, Q_B])
    assert verify_path(robot, walled, bad, object_angle=THETA, max_step=10.0) is None
    assert verify_path(robot, walled, bad, object_angle=THETA) == 1  # step too large
    assert verify_path(robot, walled, densify(bad, 0.01), object_angle=THETA) is not None
    over = np.stack([Q_A, robot.upper + 0.01])
    assert verify_path(robot, walled, over, object_angle=THETA, max_step=100) == 1


# -- Cartesian lines -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def exp1(robot):
    scene = load_scene("exp1")
    checker = scene.collision_checker(robot)
    q0 = robot.ik(scene.start.pose)
    return scene, checker, q0


def test_cartesian_line_down(robot, exp1):
    scene, checker, q0 = exp1
    T0 = robot.gripper_pose(q0)
    p1 = T0[:3, 3] + np.array([0.0, 0.0, -0.3])
    res = plan_cartesian_line(robot, checker, q0, p1, object_angle=scene.theta0)
    assert res.status == "ok"
    np.testing.assert_array_equal(res.q[0], q0)
    assert np.max(np.abs(np.diff(res.q, axis=0))) <= 0.01 + 1e-12
    for q in res.q:
        T = robot.gripper_pose(q)
        assert np.linalg.norm(rotation_log(T[:3, :3] @ T0[:3, :3].T)) < 1e-3
        assert checker.is_free(q, scene.theta0) and robot.in_limits(q)
    d = res.positions - T0[:3, 3]
    np.testing.assert_allclose(d[:, :2], 0.0, atol=1e-6)  # on the vertical line
    assert np.all(np.diff(d[:, 2]) < 0)  # moving down, monotonically
    np.testing.assert_allclose(res.positions[-1], p1, atol=1e-6)
    g_p, alpha = robot.gravity_in_plane(res.q[-1])
    assert g_p == pytest.approx(9.81, abs=0.02) and alpha == pytest.approx(-math.pi / 2, abs=0.01)
    # with n: at least n rows
    assert len(plan_cartesian_line(robot, checker, q0, p1, n=200).q) >= 200


def test_cartesian_line_goal_pose_and_errors(robot, exp1):
    scene, checker, q0 = exp1
    goal = scene.goal.pose.copy()
    res = plan_cartesian_line(robot, checker, q0, goal, object_angle=scene.theta0)
    np.testing.assert_allclose(res.positions[-1], goal[:3, 3], atol=1e-6)
    tilted = goal.copy()
    tilted[:3, :3] = tilted[:3, :3] @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    with pytest.raises(InvalidInputError, match="orientation"):
        plan_cartesian_line(robot, checker, q0, tilted)
    with pytest.raises(NoPathFoundError, match="table"):  # straight through the table
        plan_cartesian_line(robot, checker, q0, goal[:3, 3] - [0, 0, 0.4],
                            object_angle=scene.theta0)
    with pytest.raises(UnreachablePoseError):
        plan_cartesian_line(robot, checker, q0, goal[:3, 3] + [1.5, 0, 0])


# -- the experiment scenes -------------------------------------------------------------------


@pytest.mark.parametrize("name", ["exp2", "exp3"])
def test_plan_experiment_scene(robot, name):
    scene = load_scene(name)
    checker = scene.collision_checker(robot)
    res = plan_path(robot, checker, scene.start.value, scene.goal.value,
                    object_angle=scene.theta0, seed=scene.planner.seed,
                    time_limit=scene.planner.time_limit)
    assert res.ok
    assert verify_path(robot, checker, res.q, object_angle=scene.theta0) is None
    goal = scene.goal.pose if scene.goal.pose is not None else robot.gripper_pose(scene.goal.q)
    np.testing.assert_allclose(res.positions[-1], goal[:3, 3], atol=2e-4)


def test_status_codes_are_str_enums(robot, walled):
    """Path and waypoint statuses are enum members that read and serialise as their strings."""
    import json

    from jaxpivot.path.records import PathStatus, WaypointStatus

    assert [s.value for s in PathStatus] == ["ok", "waypoint_skipped", "waypoint_failed"]
    assert [s.value for s in WaypointStatus] == [
        "used", "unreachable", "in_collision", "no_path", "not_tried"]
    r = check_waypoint(robot, walled, Q_A, object_angle=THETA)
    assert r.status is WaypointStatus.USED and r.status == "used" and f"{r.status}" == "used"
    assert json.dumps({"status": r.status}) == '{"status": "used"}'


def _track_reference(robot, q, target, lower, upper, *, tol, max_iter, damping):
    """The Newton tracking step written with the robot's public kinematics (the arithmetic
    ``cartesian._track`` runs on Pinocchio directly)."""
    reg = damping**2 * np.eye(6)
    e = np.empty(6)
    for _ in range(max_iter):
        T = robot.gripper_pose(q)
        e[:3] = target[:3, 3] - T[:3, 3]
        e[3:] = rotation_log(target[:3, :3] @ T[:3, :3].T)
        if np.abs(e).max() < tol:
            return q
        J = robot.jacobian(q)
        q = q + J.T @ np.linalg.solve(J @ J.T + reg, e)
        if (q < lower - 1e-9).any() or (q > upper + 1e-9).any():
            return None
    return None


def test_the_tracking_loop_computes_what_the_robots_kinematics_compute(robot):
    """cartesian._track (Pinocchio called directly, the hot loop of every Cartesian motion)
    gives bit for bit the rows of the same loop on robot.gripper_pose and robot.jacobian, for
    steps that converge and for one that leaves the joint limits (None)."""
    from jaxpivot.path.cartesian import _track

    rng = np.random.default_rng(4)
    lo, hi = robot.lower, robot.upper
    opts = dict(tol=1e-7, max_iter=30, damping=1e-4)
    for k in range(6):
        q0 = robot.neutral + 0.3 * rng.uniform(-1, 1, robot.nq)
        target = robot.gripper_pose(q0)
        target[:3, 3] += 0.01 * rng.standard_normal(3)
        got = _track(robot, q0, target, lo, hi, **opts)
        ref = _track_reference(robot, q0.copy(), target, lo, hi, **opts)
        assert got is not None and got.tobytes() == ref.tobytes(), k
    far = robot.gripper_pose(robot.neutral)
    far[:3, 3] += [1.5, 0.0, 0.0]  # out of reach: the steps run into a joint limit
    assert _track(robot, robot.neutral, far, lo, hi, **opts) is None
    assert _track_reference(robot, robot.neutral.copy(), far, lo, hi, **opts) is None
