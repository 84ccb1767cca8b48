"""Every safety net fires (issue 21): each test makes one fallback, re-check or retry happen on
purpose and asserts what the user gets.

Each docstring names the mutation the test guards against (the net disabled, its verdict
ignored, ``<=`` made ``<``, ...); each was applied by hand and seen to fail the test. The tests
are targeted (a checker or planner stand-in that rejects the first answer, a tiny scene, the
exact boundary numbers), so the file stays fast.
"""

from __future__ import annotations

import numpy as np
import pytest

from jaxpivot.arm.collision import Box, ObjectShape
from jaxpivot.arm.robot import load_robot
from jaxpivot.errors import PlanningError
from jaxpivot.path import rrt
from jaxpivot.path.check import densify, verify_path
from jaxpivot.pivot.dynamics import Regime, rest_band, swing
from jaxpivot.pivot.params import ObjectParams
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


# -- exact boundaries of the static test -----------------------------------------------------

# G = m g_p r = 2 N m and C = sigma_k (d0 - d) = 2 N m exactly; sin(pi/2) == 1.0 in floating point
EDGE = ObjectParams(inertia=1.0, mass=1.0, r=1.0, d0=1.5, mu=0.1, sigma_k=2.0)


def test_static_start_at_the_exact_friction_limit():
    """|G sin(theta0 + alpha)| == C_s exactly with omega0 = 0: the object never moves (STATIC,
    theta_f = theta0, t_stop = 0); a hair more gravity and it slides away.

    Guards against: the static start test ``<=`` made ``<`` (``_start_direction``).
    """
    r = swing(EDGE, np.pi / 2, 0.0, 0.5, 2.0, 0.0)
    assert Regime(int(r.regime)) == Regime.STATIC
    assert float(r.theta_f) == np.pi / 2 and float(r.t_stop) == 0.0
    moved = swing(EDGE, np.pi / 2, 0.0, 0.5, 2.0 * (1 + 1e-9), 0.0)
    assert Regime(int(moved.regime)) != Regime.STATIC and float(moved.theta_f) > np.pi / 2


def test_rest_band_at_the_exact_friction_limit():
    """C_s == G exactly: friction alone holds the object at every angle, so the rest band is
    the whole line (theta0 = 0 is static too); with G = 2 C it is the band of half-width
    arcsin(C / G) = pi/6 about the frictionless equilibrium pi - alpha, and the swing agrees
    on both sides of both edges.

    Guards against: ``Cthr >= G`` made ``>`` in ``rest_band`` (it would answer
    (pi/2, 3 pi/2), excluding angles where the object rests).
    """
    lo, hi = rest_band(EDGE, 0.5, 2.0, 0.0)
    assert (float(lo), float(hi)) == (-np.inf, np.inf)
    assert Regime(int(swing(EDGE, 0.0, 0.0, 0.5, 2.0, 0.0).regime)) == Regime.STATIC
    lo, hi = rest_band(EDGE, 0.5, 4.0, 0.0)  # C / G = 1/2: half-width pi/6
    np.testing.assert_allclose([lo, hi], [5 * np.pi / 6, 7 * np.pi / 6], rtol=0, atol=1e-12)
    for theta0, rests in ((lo + 1e-3, True), (lo - 1e-3, False), (hi - 1e-3, True),
                          (hi + 1e-3, False)):
        regime = Regime(int(swing(EDGE, float(theta0), 0.0, 0.5, 4.0, 0.0).regime))
        assert (regime == Regime.STATIC) == rests
