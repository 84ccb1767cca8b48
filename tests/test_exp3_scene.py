"""exp3 as the paper ran it (sec. VI-B.3, issue 18 part B): the object placed vertically on the
table at the goal, the waypoint of eq. 11 lost to self-collision, the pivot mid-path (eq. 12)
at g_p ~ 9.8, alpha ~ -70 deg, where g_p and alpha differ from the goal's.

One plan of the repository's scene file (not the installed copy), shared by the module.
Angles in rad unless named _deg, lengths in m.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

SCENE = Path(__file__).resolve().parents[1] / "robots" / "baxter" / "scenes" / "exp3.toml"
TABLE_TOP = -0.20  # m: the table box's top face (centre z -0.225, height 0.05)


@pytest.fixture(scope="module")
def scene():
    """The scene as the paper ran it: the gripper at P_i in the path's orientation (the shipped
    file allows it to turn, ``pivot_orientation_tolerance_deg``: tests/test_pivot_pose.py)."""
    import dataclasses

    from jaxpivot.task.scene import load_scene

    s = load_scene(SCENE)
    return dataclasses.replace(s, integration=dataclasses.replace(
        s.integration, pivot_orientation_tolerance=0.0))


@pytest.fixture(scope="module")
def robot(scene):
    from jaxpivot.arm.robot import shared_robot

    return shared_robot(scene.robot, scene.arm)


@pytest.fixture(scope="module")
def plan(scene, robot):
    from jaxpivot.task.algorithm1 import plan_task

    return plan_task(scene, robot=robot)


def _wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def test_split_after_direct_and_waypoint_fail(plan):
    """Algorithm 1's branches in the paper's order of reasons: the straight direction agrees
    with the rotation, the direct path ends in a direction outside |cos phi| in [0.5, 1],
    the waypoint fails, and the split of the direct path is used; then a flick at P_i is
    tried, and none lands there."""
    assert plan.strategy == "split"
    assert [(a.base, a.status) for a in plan.attempts] == [
        ("direct", "failed"), ("waypoint eq11", "failed"), ("waypoint eq11", "failed"),
        ("direct", "used"), ("split stop pose (segment 0)", "failed")]
    assert plan.attempts[-1].reason.startswith("no flick from 70.00 deg")
    assert "final direction has cos(phi)" in plan.attempts[0].reason
    assert len(plan.pivots) == 1 and len(plan.segments) == 2


def test_general_direction_is_suitable(scene, robot):
    """d . r_perp at P_f > 0 for the positive rotation 70 -> 90 deg (the paper: "the general
    direction of motion was suitable"), so the direct path is planned first."""
    from jaxpivot.task.algorithm1 import _context, _task_ends

    ctx = _context(scene, robot, None, None, None, None, None, None, 300, None)
    ends = _task_ends(ctx)
    assert ends.concordant and ends.sign > 0 and 0.1 < ends.along_r_perp < 0.3


def test_waypoint_fails_for_self_collision(plan):
    """Both forms of the eq.-11 waypoint (the joint-space approach and the pose P_w by IK)
    collide with the robot's own torso: the attempt record names the self-collision."""
    (wp,) = plan.waypoints
    assert wp.kind == "eq11" and wp.status == "failed"
    for a in plan.attempts[1:3]:
        assert "collides in self-collision: torso-r_gripper_l_finger" in a.reason
        assert "with the scene" not in a.reason  # no obstacle (the table) involved
    assert "every IK solution from 8 seeds is invalid" in plan.attempts[2].reason


def test_waypoint_is_free_without_the_self_collision_pairs(scene, robot):
    """The waypoint configuration's only collisions are self-collisions: with those pairs
    switched off it is free, and the pose P_w has a free IK solution, so the waypoint fails
    for that reason alone."""
    from jaxpivot.path.check import TimedChecker, resolve_target
    from jaxpivot.task.algorithm1 import _context, _task_ends
    from jaxpivot.task.strategies import _target_sets, _waypoint_directions

    ctx = _context(scene, robot, None, None, None, None, None, None, 300, None)
    ends = _task_ends(ctx)
    (w,) = _waypoint_directions(ctx, ends.qf, ends.sign)
    (q_w,), (pose_w,) = _target_sets(ctx, ends.qf, [w])
    checker = scene.collision_checker(robot)
    assert not checker.is_free(q_w, object_angle=scene.theta0)
    pairs = checker.colliding_pairs(q_w, object_angle=scene.theta0)
    assert ("torso", "r_gripper_l_finger") in pairs
    assert all(checker.is_self_pair(p) for p in pairs)
    for k, names in enumerate(checker._pair_names):  # switch the self pairs off
        if checker.is_self_pair(names):
            checker._geom_data.deactivateCollisionPair(k)
    assert checker.is_free(q_w, object_angle=scene.theta0)
    check = TimedChecker(robot, checker, scene.theta0)  # and the pose P_w has IK solutions
    q = resolve_target(robot, check, pose_w, q_seed=ends.q0, n_seeds=8, seed=ctx.seed)
    assert checker.is_free(q, object_angle=scene.theta0)


def test_collision_reason_names_self_and_scene_pairs_apart(scene, robot):
    """TimedChecker.why labels robot-robot pairs as self-collision and obstacle pairs as the
    scene's (a block placed around the gripper)."""
    from jaxpivot.arm.collision import Box
    from jaxpivot.path.check import TimedChecker

    q = np.asarray(scene.goal.value, float)
    block = np.eye(4)
    block[:3, 3] = robot.gripper_pose(q)[:3, 3]
    checker = robot.collision_checker([Box("block", (0.1, 0.1, 0.1), block)],
                                      grasped=scene.grasped_shape())
    why = TimedChecker(robot, checker, scene.theta_d).why(q)
    assert why.startswith("collides with the scene (margin included): ") and "-block" in why
    assert "self-collision" not in why
    assert checker.is_self_pair(("torso", "grasped_object"))
    assert not checker.is_self_pair(("right_wrist", "block"))


def test_goal_places_the_object_vertically_on_the_table(scene, robot):
    """At the goal the object, at theta_d = 90 deg, hangs straight down and its lower end is
    a few mm above the table top (more than the collision margin, 4 mm)."""
    from jaxpivot.arm.collision import Box

    q = np.asarray(scene.goal.value, float)
    T = robot.plane_frame(q)
    c, s = math.cos(scene.theta_d), math.sin(scene.theta_d)
    axis = T[:3, :3] @ np.array([c, s, 0.0])
    assert axis @ np.array([0.0, 0.0, -1.0]) > 1.0 - 1e-6  # vertical, pointing down
    shape = scene.grasped_shape()
    half_w, half_t = 0.5 * shape.width, 0.5 * shape.thickness
    corners = [T[:3, 3] + T[:3, :3] @ np.array([a * c - b * s, a * s + b * c, t])
               for a in (-shape.back, shape.length - shape.back)
               for b in (-half_w, half_w) for t in (-half_t, half_t)]
    gap = min(p[2] for p in corners) - TABLE_TOP
    assert scene.planner.margin < gap < 0.008
    (table,) = [o for o in scene.collision_obstacles() if isinstance(o, Box)]
    assert table.pose[2, 3] + 0.5 * table.size[2] == pytest.approx(TABLE_TOP)
    assert scene.collision_checker(robot).is_free(q, object_angle=scene.theta_d)


def test_pivot_mid_path_where_gravity_differs_from_the_goal(plan, robot, scene):
    """The pivot at P_i: g_p ~ 9.8 and alpha ~ -70 deg (the paper: "around -70"), recomputed
    there: alpha differs from the goal's (+90 deg, the object hanging) by about 167 deg; both
    planes are vertical (g_p within 0.1 m/s^2 of g)."""
    p = plan.pivot
    g_goal, a_goal = robot.gravity_in_plane(np.asarray(scene.goal.value, float))
    assert abs(p.g_p - 9.81) < 0.1 and abs(g_goal - 9.81) < 0.1
    assert abs(math.degrees(p.alpha) + 70.0) < 8.0
    assert math.degrees(a_goal) == pytest.approx(90.0, abs=0.1)
    assert abs(_wrap_deg(math.degrees(p.alpha - a_goal))) > 150.0
    np.testing.assert_allclose(robot.gravity_in_plane(p.q_stop), (p.g_p, p.alpha), atol=1e-12)
    # mid-path: the pivot pose is neither end of the direct path
    q0, qf = (np.asarray(x, float) for x in (scene.start.value, scene.goal.value))
    assert min(np.abs(p.q_stop - q0).max(), np.abs(p.q_stop - qf).max()) > 0.3


def test_start_is_near_joint_limits(scene, robot):
    """The start (the grasp) has a joint within 5 deg of its limit (right_s0, 1.2 deg)."""
    q = np.asarray(scene.start.value, float)
    room = np.minimum(q - np.asarray(robot.lower), np.asarray(robot.upper) - q)
    assert math.degrees(room.min()) < 5.0


def test_plan_lands_within_delta(plan, scene):
    """The pivot's predicted rest angle (the braking stop model) is within delta of 90 deg,
    and the predicted swing trace ends there."""
    p = plan.pivot
    assert abs(p.theta_f - scene.theta_d) <= scene.integration.delta
    assert p.stop.predicted_theta[-1] == pytest.approx(p.theta_f, abs=1e-6)


class _Slowed:
    """A trajectory run k times as fast (k < 1: slower): q(k t), k q'(k t), k^2 q''(k t)."""

    def __init__(self, traj, k: float):
        self.traj, self.k, self.duration = traj, k, float(traj.duration) / k

    def sample(self, t):
        q, qd, qdd = self.traj.sample(np.asarray(t, float) * self.k)
        return q, qd * self.k, qdd * self.k**2


def test_action_is_not_at_the_speed_cap(plan, robot, scene):
    """The run-up into P_i has speed to spare: the same path run at 97 % of the planned speed
    still has a release that lands within delta (nominal), at 90 % none does."""
    from jaxpivot.action.release import solve_release
    from jaxpivot.task.braking import _release_window, forcing_table

    def lands(k):
        traj = _Slowed(plan.segments[0].trajectory, k)
        lo, hi, _ = _release_window(robot, traj, robot.finger_delay)
        act = solve_release(plan.params, scene.theta0, scene.theta_d,
                            forcing_table(robot, traj, lo), d_set=scene.integration.d_set,
                            window=(lo, hi), delta=scene.integration.delta, noise=None)
        return act.feasible

    assert lands(0.97)
    assert not lands(0.90)


def test_an_undershoot_raises_the_full_strategy(plan, scene, robot):
    """``undershoot`` = 12 deg: the split's release aims short of 90 deg (a planned miss that
    the corrective re-pivot finishes); on the same simulated executions (true angles, the
    paper's noise, re-pivot where the camera reads a miss beyond delta / 2) the full strategy
    succeeds at least 12 points more often than the default plan's, its first shot less.
    That holds with the instantaneous re-pivot (eq. 6 at the stop pose), which this test asks
    for: with the braking re-pivots of such a plan (the default now) a shortfall of about 12
    deg cannot be lifted at exp3's pose and the undershoot lowers the full strategy (measured
    38.2 % against 45.7 %, n = 600, seed 3; see benchmarks/RESULTS.md, corrective re-pivots)."""
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.sim.correction import plan_corrections
    from jaxpivot.sim.execution import simulate
    from jaxpivot.task.algorithm1 import plan_task

    short = plan_task(scene, robot=robot, undershoot=math.radians(12.0))
    info, delta = short.pivot.action.info, scene.integration.delta
    assert short.strategy == "split" and short.settings["undershoot_deg"] == pytest.approx(12.0)
    assert 0 < info["undershoot"] <= math.radians(12.0) + 1e-12
    assert abs(short.pivot.theta_f - info["aim"]) <= delta < scene.theta_d - short.pivot.theta_f
    kw = dict(n=600, seed=3, scene=scene, corrective=True, repivot_threshold=delta / 2)

    def instant(p):
        return plan_corrections(p, scene, params=scene.object.params, instantaneous=True)

    base = simulate(plan, NoiseModel.paper(), corrections=instant(plan), **kw)
    aimed = simulate(short, NoiseModel.paper(), corrections=instant(short), **kw)
    assert aimed.success_rate >= base.success_rate + 0.12
    assert aimed.first_success_rate < base.first_success_rate
