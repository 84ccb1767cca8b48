"""Tests of jaxpivot.arm.collision with the Baxter right arm."""

import gc
import math

import numpy as np
import pytest

from jaxpivot.arm.collision import Box, Cylinder, ObjectShape
from jaxpivot.arm.robot import load_robot
from jaxpivot.errors import InvalidInputError

OBJECT = ObjectShape(length=0.2, width=0.03, thickness=0.018, back=0.02)


@pytest.fixture(scope="module")
def robot():
    return load_robot("baxter")


def at(p, R=None):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.eye(3) if R is None else R, p
    return T


def tip(robot, q):
    return robot.gripper_pose(q)[:3, 3]


def table_below(robot, q, depth):
    """A 0.6 x 0.6 x 0.1 m table whose top is ``depth`` m below the gripper frame origin."""
    p = tip(robot, q)
    return Box("table", (0.6, 0.6, 0.1), at([p[0], p[1], p[2] - depth - 0.05]))


def test_neutral_is_self_collision_free(robot):
    checker = robot.collision_checker()
    assert checker.is_free(robot.neutral)
    assert checker.colliding_pairs(robot.neutral) == []
    assert checker.min_distance(robot.neutral) > 0
    assert load_robot("baxter", arm="left").collision_checker().is_free(robot.neutral)


def test_object_inside_table_collides_arm_clear_is_free(robot):
    q = robot.neutral                    # gripper points down; the object hangs along -z at 0
    checker = robot.collision_checker([table_below(robot, q, 0.10)], grasped=OBJECT)
    assert checker.is_free(q)                                    # no object: arm 10 cm above
    assert not checker.is_free(q, object_angle=0.0)              # object 16.5 cm below the pivot
    assert ("table", "grasped_object") in checker.colliding_pairs(q, 0.0)
    assert checker.is_free(q, object_angle=math.pi / 2)          # swung sideways: clear
    assert checker.is_free(q)                                    # object disabled again


def test_arm_into_box_collides(robot):
    q = robot.neutral
    checker = robot.collision_checker([table_below(robot, q, -0.05)])
    assert not checker.is_free(q)
    links = {a for a, b in checker.colliding_pairs(q)} | {b for a, b in checker.colliding_pairs(q)}
    assert "table" in links and any(n.startswith("r_gripper") for n in links)


def test_cylinder_obstacle(robot):
    q = robot.neutral
    p = tip(robot, q)
    post = Cylinder("post", radius=0.03, length=0.4, pose=at(p))
    assert not robot.collision_checker([post]).is_free(q)
    post_far = Cylinder("post", radius=0.03, length=0.4, pose=at(p + [0.3, 0.0, 0.0]))
    assert robot.collision_checker([post_far]).is_free(q)


def test_margin_is_a_distance(robot):
    q = robot.neutral
    box = table_below(robot, q, 0.05)
    d = robot.collision_checker([box], margin=0.0).min_distance(q)
    assert 0.0 < d < 0.05
    assert robot.collision_checker([box], margin=0.5 * d).is_free(q)
    assert not robot.collision_checker([box], margin=d + 0.005).is_free(q)


def test_object_collides_with_own_wrist_not_with_fingers(robot):
    checker = robot.collision_checker(grasped=OBJECT)
    q = robot.neutral
    assert checker.is_free(q, 0.0)                      # between the fingers: allowed contact
    pairs = checker.colliding_pairs(q, math.pi)         # pointing back into the wrist
    assert pairs and all(b == "grasped_object" for _, b in pairs)
    assert not any("finger" in a for a, _ in pairs)


def test_broad_phase_agrees_with_pairwise(robot):
    rng = np.random.default_rng(0)
    box = Box("wall", (0.05, 1.0, 1.0), at([0.7, -0.6, 0.2]))
    checker = robot.collision_checker([box], grasped=OBJECT)
    verdicts = []
    for _ in range(60):
        q, theta = rng.uniform(robot.lower, robot.upper), rng.uniform(-math.pi, math.pi)
        free = checker.is_free(q, theta)
        assert free == (checker.colliding_pairs(q, theta) == [])
        verdicts.append(free)
    assert any(verdicts) and not all(verdicts)


def _make_checker():
    robot = load_robot("baxter")
    return robot.collision_checker([Box("box", (0.2, 0.2, 0.2), at([0.6, -0.8, 0.0]))],
                                   grasped=OBJECT)


def test_checker_survives_gc():
    checker = _make_checker()           # the robot and every Pinocchio object: only via checker
    q = checker.robot.neutral
    expected = checker.is_free(q, 0.3)
    for i in range(4):  # each value of the angle twice, each after a full collection
        gc.collect()
        assert checker.is_free(q, 0.3 + 1e-3 * (i % 2)) == expected
        checker.colliding_pairs(q)


def test_invalid_inputs(robot):
    checker = robot.collision_checker()
    with pytest.raises(InvalidInputError, match="no grasped object"):
        checker.is_free(robot.neutral, object_angle=0.0)
    with pytest.raises(InvalidInputError):
        checker.is_free(np.full(7, np.nan))
    with pytest.raises(InvalidInputError):
        Box("b", (0.1, -0.1, 0.1))
    with pytest.raises(InvalidInputError):
        ObjectShape(0.1, 0.02, 0.01, back=0.2)
    with pytest.raises(InvalidInputError, match="already used"):
        robot.collision_checker([Box("right_wrist", (0.1, 0.1, 0.1))])
