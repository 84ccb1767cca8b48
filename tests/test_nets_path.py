"""Safety nets of the arm side: the path planner's dense re-check and retries, waypoint
segments that fail it, IK seeds, and the timing law's dense torque check.

Part of issue 21's safety-net tests (tests/test_nets_*.py): each test makes one fallback,
re-check or retry happen on purpose and asserts what the user gets. Each docstring names the
mutation the test guards against (the net disabled, its verdict ignored, ``<=`` made ``<``,
...); each mutation was applied by hand and seen to fail the test. The tests are targeted (a
stand-in that rejects the first answer, a tiny scene, the exact boundary numbers), so they stay
fast.
"""

from __future__ import annotations

import numpy as np
import pytest

from jaxpivot.arm.collision import Box, ObjectShape
from jaxpivot.arm.robot import load_robot
from jaxpivot.errors import PlanningError
from jaxpivot.path import rrt
from jaxpivot.path.check import densify, verify_path
from jaxpivot.task.poses import pose_from_xyz_rpy

# two configurations, gripper pointing down 0.55 m apart in y, separated by a wall (as in
# test_planning): the straight joint line between them goes through the wall
Q_A = np.array([0.286, -0.597, -0.1, 1.019, 0.091, 1.153, 0.978])
Q_B = np.array([1.082, -0.832, -0.078, 1.49, 0.066, 0.916, 1.769])
THETA = 0.3


@pytest.fixture(scope="module")
def robot():
    return load_robot("baxter")


@pytest.fixture(scope="module")
def walled(robot):
    wall = Box("wall", (0.4, 0.04, 0.5), pose_from_xyz_rpy((0.7, -0.38, 0.0), (0, 0, 0)))
    return robot.collision_checker(obstacles=(wall,), grasped=ObjectShape(0.17, 0.025, 0.018),
                                   margin=0.01)


def _assert_free_dense(robot, checker, q, q_start, q_goal):
    """The path runs q_start -> q_goal in joint steps <= 0.01 rad, every row (and a 4x denser
    re-sampling) free and within limits."""
    np.testing.assert_array_equal(q[0], q_start)
    np.testing.assert_allclose(q[-1], q_goal, atol=1e-12)
    assert np.max(np.abs(np.diff(q, axis=0))) <= 0.01 + 1e-12
    assert verify_path(robot, checker, densify(q, 0.0025), object_angle=THETA,
                       max_step=0.0025) is None


class _Jumping:
    """Stands in for RRTConnect: answers the straight line q_a -> q_b (through the wall between
    its two sparse rows) ``bad`` times, then runs the real planner; records each call."""

    def __init__(self, bad: int):
        self.bad, self.calls = bad, []
        self.real = rrt._ompl_segment

    def __call__(self, robot, check, q_a, q_b, **kw):
        self.calls.append(kw["motion_resolution"])
        if len(self.calls) <= self.bad:
            return np.stack([q_a, q_b]), "Exact solution"
        return self.real(robot, check, q_a, q_b, **kw)


# -- the planner's dense re-check ------------------------------------------------------------


def test_a_path_failing_the_dense_recheck_is_replanned(robot, walled, monkeypatch):
    """RRTConnect's first answer jumps through the wall between two sparse rows; the dense
    re-check rejects it, the segment is re-planned with motion checks twice as fine, and the
    returned path is collision-free on dense rows.

    Guards against: the re-check's verdict discarded (the first answer returned as is), the
    re-plan branch replaced by a ``raise``, the re-plan count or the finer motion checks lost.
    """
    fake = _Jumping(bad=1)
    monkeypatch.setattr(rrt, "_ompl_segment", fake)
    res = rrt.plan_path(robot, walled, Q_A, Q_B, object_angle=THETA, seed=2)
    assert res.status == "ok" and res.replans == 1
    assert fake.calls == [0.1, 0.05]
    _assert_free_dense(robot, walled, res.q, Q_A, Q_B)


def test_planning_error_after_the_last_retry(robot, walled, monkeypatch):
    """Every answer fails the dense re-check: PlanningError after exactly ``retries + 1``
    attempts, each with motion checks twice as fine as the one before.

    Guards against: the last failed answer returned instead of the error, an off-by-one in the
    retry loop (``range(retries)``), retrying forever, the resolution not refined.
    """
    fake = _Jumping(bad=10**6)
    monkeypatch.setattr(rrt, "_ompl_segment", fake)
    with pytest.raises(PlanningError, match=r"failed the dense re-check \(3 attempts"):
        rrt.plan_path(robot, walled, Q_A, Q_B, object_angle=THETA, retries=2)
    assert fake.calls == [0.1, 0.05, 0.025]
    fake.calls.clear()
    with pytest.raises(PlanningError, match=r"\(1 attempts"):
        rrt.plan_path(robot, walled, Q_A, Q_B, object_angle=THETA, retries=0)
    assert fake.calls == [0.1]


def test_a_waypoint_whose_segment_keeps_failing_the_recheck_is_skipped(robot, walled,
                                                                      monkeypatch):
    """Every path to the waypoint fails the dense re-check (a checker that rejects any path
    ending there): the waypoint is reported as ``no_path`` with the PlanningError's message and
    skipped (the path goes straight to the goal, collision-free), or planning stops at once with
    ``on_waypoint_failure="return"``.

    Guards against: PlanningError not caught per waypoint (it would end the whole plan), the
    failing waypoint used anyway, the skip not reported in the status.
    """
    wp = Q_A + np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # free, next to the start
    real = rrt.verify_path

    def rejects_paths_to_wp(robot_, check, q, **kw):
        return 0 if np.array_equal(q[-1], wp) else real(robot_, check, q, **kw)

    monkeypatch.setattr(rrt, "verify_path", rejects_paths_to_wp)
    res = rrt.plan_path(robot, walled, Q_A, Q_B, waypoints=[wp], object_angle=THETA, retries=1)
    assert res.status == "waypoint_skipped" and res.ok
    (w,) = res.waypoints
    assert w.status == "no_path" and "dense re-check" in w.message
    assert res.via_indices == () and res.replans == 2  # both attempts to reach wp re-planned
    assert not np.any(np.all(res.q == wp, axis=1))
    _assert_free_dense(robot, walled, res.q, Q_A, Q_B)

    stop = rrt.plan_path(robot, walled, Q_A, Q_B, waypoints=[wp], object_angle=THETA, retries=1,
                         on_waypoint_failure="return")
    assert stop.status == "waypoint_failed" and stop.q.shape == (0, 7)
    assert [x.status for x in stop.waypoints] == ["no_path"]


# -- IK targets ----------------------------------------------------------------------------------


def test_ik_moves_on_to_the_next_seed_when_a_solution_collides(robot):
    """A pose target whose first IK solution collides: the next seeds are tried and the first
    valid solution is returned; when every solution collides the error says so and names the
    collision of the last one.

    Guards against: a colliding IK solution returned, the search stopping at the first seed,
    the 'every solution invalid' error replaced by 'unreachable'.
    """
    from jaxpivot.errors import GoalInCollisionError
    from jaxpivot.path.check import TimedChecker, resolve_target

    bad, good = Q_A.copy(), Q_B.copy()

    class Checker:
        def __init__(self, free):
            self.free = free

        def is_free(self, q, object_angle=None):
            return self.free(q)

        def colliding_pairs(self, q, object_angle=None):
            return [] if self.free(q) else [("arm", "block")]

    class TwoSolutions:
        """robot.ik answers ``bad`` from its first seed, ``good`` from the others."""

        def __init__(self):
            self.seeds = []

        def __getattr__(self, name):
            return getattr(robot, name)

        def ik(self, pose, q_seed, seed, restarts):
            self.seeds.append(seed)
            return bad if len(self.seeds) == 1 else good

    arm = TwoSolutions()
    pose = robot.gripper_pose(good)
    not_bad = Checker(lambda q: not np.array_equal(q, bad))
    q = resolve_target(arm, TimedChecker(arm, not_bad), pose, n_seeds=4, seed=7)
    np.testing.assert_array_equal(q, good)
    assert arm.seeds == [7, 8]
    arm = TwoSolutions()
    with pytest.raises(GoalInCollisionError, match=r"every IK solution from 4 seeds is invalid; "
                                                   r"last one collides .*arm-block"):
        resolve_target(arm, TimedChecker(arm, Checker(lambda q: False)), pose, n_seeds=4)
    assert len(arm.seeds) == 4


# -- the timing law's dense torque check -----------------------------------------------------


def test_dense_torque_check_catches_and_repairs_an_overshoot_between_grid_points(robot):
    """On 8 grid points a sharp corner makes the motors' torque overshoot between them by
    ~140 %: without repairs the result is infeasible (limits_violated, naming the torque) and
    the reported excess matches an independent RNEA check along the trajectory; with the
    default repairs the grid is refined locally and the independent check is within 1 %.

    Guards against: the dense torque check computed but left out of the verdict (e.g. its
    excess replaced by -1), the torque overshoot not repaired.
    """
    from test_timing_torque import _binding_limits, rnea_dense, sharp_path

    from jaxpivot.timing.law import time_path

    path = sharp_path(robot)
    tau = _binding_limits(robot, path, np.array([4.0, 4.0, 3.0, 3.0, 15.0, 15.0, 15.0]))
    raw = time_path(robot, path, 0.0, torque_limits=tau, n_grid=8, refine=0, accuracy=None)
    assert (raw.feasible, raw.reason) == (False, "limits_violated")
    assert "the torque limit of right_s0 is exceeded" in raw.message
    independent = (np.abs(rnea_dense(robot, raw)) / tau).max() - 1.0
    assert independent > 1.0
    assert raw.violations["torque"] == pytest.approx(independent, rel=0.05)
    fixed = time_path(robot, path, 0.0, torque_limits=tau, n_grid=8, accuracy=None)
    assert fixed.feasible and "repaired: grid refined in" in fixed.message
    assert (np.abs(rnea_dense(robot, fixed)) / tau).max() <= 1.01
