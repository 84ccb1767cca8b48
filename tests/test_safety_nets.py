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


# -- Algorithm 1's fallbacks -----------------------------------------------------------------


class _Script:
    """Stands in for path planning, Algorithm 2 and the split inside ``plan_task``.

    A planned "path" is a tag: ``"direct"``, ``"joint-wp"`` (via the joint-space approach
    waypoint) or ``"pose-wp"`` (via the pose P_w); ``fail`` holds the tags whose pivot fails,
    ``split_ok`` whether the split works. ``calls`` records what was planned and pivoted.
    """

    def __init__(self, fail=(), split_ok=True):
        self.fail, self.split_ok, self.calls = set(fail), split_ok, []

    def plan(self, ctx, q_a, q_b, theta, *, waypoints=(), **kw):
        if not waypoints:
            tag = "direct"
        else:
            tag = "joint-wp" if np.shape(waypoints[0]) == (ctx.robot.nq,) else "pose-wp"
        self.calls.append(("plan", tag))
        return tag

    def pivot(self, ctx, path, theta0, t_start, segment=0):
        from jaxpivot.task._context import CandidateFailed

        self.calls.append(("pivot", path))
        if path in self.fail:
            raise CandidateFailed(f"scripted failure of {path}")
        return [f"segment {path}"], [f"pivot {path}"]

    def split(self, ctx, path, qf):
        from jaxpivot.task._context import CandidateFailed

        self.calls.append(("split", path))
        if not self.split_ok:
            raise CandidateFailed("scripted split failure")
        return ["split part 1", "split part 2"], ["split pivot"]


@pytest.fixture
def script(monkeypatch):
    from jaxpivot.task import algorithm1

    def install(**kw):
        s = _Script(**kw)
        monkeypatch.setattr(algorithm1, "plan_segment_path", s.plan)
        monkeypatch.setattr(algorithm1, "_pivot_at_end", s.pivot)
        monkeypatch.setattr(algorithm1, "_split", s.split)
        return s

    return install


@pytest.mark.parametrize("name", ["exp1", "exp3"])
def test_concordant_task_goes_direct(script, name):
    """The direction P_0 -> P_f agrees with the rotation (exp1: d . r_perp < 0 for a negative
    rotation, exp3: > 0 for a positive one): the direct path, no fallback.

    Guards against: the direction check always failing (``concordant`` forced False, or either
    branch of its test reversed), a fallback taken although the direct path works.
    """
    from jaxpivot.task.algorithm1 import plan_task

    s = script()
    plan = plan_task(name)
    assert plan.strategy == "direct" and plan.fallbacks == () and plan.waypoints == ()
    assert s.calls == [("plan", "direct"), ("pivot", "direct")]


def test_failed_direction_check_goes_to_a_waypoint(script):
    """exp2's straight direction is discordant (d . r_perp ~ +0.95 for a negative rotation):
    no direct path is tried, the waypoint of eq. 11 is, and the fallback is recorded; with
    waypoints switched off the direct path is tried after all.

    Guards against: the direction check ignored (``concordant`` forced True, or the
    ``dot <= 0`` branch reversed), the fallback not recorded.
    """
    from jaxpivot.task.algorithm1 import plan_task

    s = script()
    plan = plan_task("exp2")
    assert plan.strategy == "waypoint"
    assert s.calls == [("plan", "joint-wp"), ("pivot", "joint-wp")]
    (f,) = plan.fallbacks
    assert f.startswith("direction check failed: P0->Pf has d.r_perp = +0.946 for a negative")
    assert [(w.kind, w.status) for w in plan.waypoints] == [("eq11", "used")]
    s = script()
    assert plan_task("exp2", allow_waypoints=False).strategy == "direct"
    assert s.calls == [("plan", "direct"), ("pivot", "direct")]


def test_failed_direct_path_falls_back_to_the_waypoint_pose(script):
    """The direct path and the joint-space approach through P_w both fail: the pose P_w itself
    (IK) is tried next and used; the direct failure is recorded.

    Guards against: no fallback after a failed direct path, the second target of a waypoint
    (the pose) never tried, a waypoint reported as failed although its pose worked.
    """
    from jaxpivot.task.algorithm1 import plan_task

    s = script(fail={"direct", "joint-wp"})
    plan = plan_task("exp1")
    assert plan.strategy == "waypoint" and plan.pivots == ("pivot pose-wp",)
    assert s.calls == [("plan", "direct"), ("pivot", "direct"), ("plan", "joint-wp"),
                       ("pivot", "joint-wp"), ("plan", "pose-wp"), ("pivot", "pose-wp")]
    assert plan.fallbacks == ("direct path: scripted failure of direct",)
    assert [(w.kind, w.status) for w in plan.waypoints] == [("eq11", "used")]


def test_every_waypoint_failing_falls_back_to_the_split(script):
    """Direct path and both waypoints (eq11, then up; each with both targets) fail: the split
    of eq. 12 runs on the direct path already planned (not a new one) and is used; each
    failure is recorded in order, each waypoint with both reasons.

    Guards against: only the first waypoint direction tried (``[:1]``), the split skipped or
    run on a re-planned path, failures not recorded.
    """
    from jaxpivot.task.algorithm1 import plan_task

    s = script(fail={"direct", "joint-wp", "pose-wp"})
    plan = plan_task("exp1")
    assert plan.strategy == "split" and plan.segments == ("split part 1", "split part 2")
    assert [c for c in s.calls if c[0] == "plan"].count(("plan", "direct")) == 1
    assert s.calls[-1] == ("split", "direct")
    assert [(w.kind, w.status) for w in plan.waypoints] == [("eq11", "failed"), ("up", "failed")]
    assert all(w.reason == "scripted failure of joint-wp; scripted failure of pose-wp"
               for w in plan.waypoints)
    assert len(plan.fallbacks) == 3
    assert plan.fallbacks[0] == "direct path: scripted failure of direct"
    assert plan.fallbacks[1].startswith("waypoint eq11 at")
    assert plan.fallbacks[2].startswith("waypoint up at")


def test_no_strategy_raises_with_every_fallback(script):
    """Everything fails: TaskInfeasibleError naming each fallback tried and why; with the
    split switched off it is never run. On exp2 (discordant) the split plans the direct path
    itself, after the waypoints.

    Guards against: a None outcome returned as a plan, the split run although switched off, a
    missing path for the split when the direction check skipped the direct path.
    """
    from jaxpivot.errors import TaskInfeasibleError
    from jaxpivot.task.algorithm1 import plan_task

    s = script(fail={"direct", "joint-wp", "pose-wp"}, split_ok=False)
    with pytest.raises(TaskInfeasibleError) as err:
        plan_task("exp1")
    msg = str(err.value)
    for part in ("direct path: scripted failure of direct", "waypoint eq11 at",
                 "waypoint up at", "split path (eq. 12): scripted split failure"):
        assert part in msg
    s = script(fail={"direct", "joint-wp", "pose-wp"})
    with pytest.raises(TaskInfeasibleError, match="waypoint up at"):
        plan_task("exp1", allow_split=False)
    assert not [c for c in s.calls if c[0] == "split"]
    s = script(fail={"joint-wp", "pose-wp"})
    assert plan_task("exp2").strategy == "split"
    assert s.calls[-2:] == [("plan", "direct"), ("split", "direct")]


# -- the split (eq. 12) and its candidates ---------------------------------------------------


@pytest.fixture
def ctx():
    """A fresh planning context for exp1 (its own fallback list)."""
    from jaxpivot.task.algorithm1 import _context

    return _context("exp1", None, None, None, None, None, None, None, 300, None)


def _candidate(success, index):
    from jaxpivot.task.algorithm2 import SplitCandidate

    return SplitCandidate(success, index, [f"to P_{index}"], [f"pivot P_{index}"])


def _scripted_split(monkeypatch, candidates, fail_last):
    """split() with its candidates given and a last segment P_i -> P_f that fails for the
    indices in ``fail_last``; returns the list of indices whose last segment was planned."""
    from jaxpivot.task import algorithm2 as a2
    from jaxpivot.task._context import CandidateFailed

    def pivot_candidates(ctx, path, picked, reasons):
        assert picked == [10, 20, 30]
        reasons.append("P_5: scripted candidate failure")
        return candidates

    tried = []

    def last_segment(ctx, q_i, qf, pivot):
        i = int(q_i[0])
        tried.append(i)
        if i in fail_last:
            raise CandidateFailed("scripted last-segment failure")
        return f"rest from P_{i}"

    monkeypatch.setattr(a2, "_split_points", lambda ctx, path: [10, 20, 30])
    monkeypatch.setattr(a2, "_pivot_candidates", pivot_candidates)
    monkeypatch.setattr(a2, "_last_segment", last_segment)
    return tried


PATH40 = np.repeat(np.arange(40.0)[:, None], 7, axis=1)  # row i is (i, ..., i)


def test_split_moves_on_when_the_likeliest_last_segment_fails(ctx, monkeypatch):
    """Candidates are tried likeliest first; the best one's last segment fails, so the next
    best (not the worst) is used, and the rejected points are recorded as a fallback.

    Guards against: the ranking reversed or ignored, a failing last segment ending the split
    instead of moving on, the rejections not recorded.
    """
    from jaxpivot.task.algorithm2 import split

    tried = _scripted_split(monkeypatch, [_candidate(0.6, 20), _candidate(0.9, 10),
                                          _candidate(0.8, 30)], fail_last={10})
    segments, pivots = split(ctx, PATH40, PATH40[-1])
    assert tried == [10, 30]
    assert segments == ["to P_30", "rest from P_30"] and pivots == ["pivot P_30"]
    assert ctx.fallbacks == ["split points rejected: P_5: scripted candidate failure; "
                             "P_10: scripted last-segment failure"]


def test_split_fails_with_every_reason_and_refuses_short_paths(ctx, monkeypatch):
    """Every candidate's last segment fails: CandidateFailed listing each point's reason. A
    path of fewer than 8 points is refused before any candidate is timed.

    Guards against: a failed split returning a plan without its last segment, reasons lost,
    the short-path guard removed (``_split_points`` would run on 7 points).
    """
    from jaxpivot.task._context import CandidateFailed
    from jaxpivot.task.algorithm2 import split

    tried = _scripted_split(monkeypatch, [_candidate(0.6, 20), _candidate(0.9, 10)],
                            fail_last={10, 20})
    with pytest.raises(CandidateFailed) as err:
        split(ctx, PATH40, PATH40[-1])
    assert str(err.value) == ("every split point failed: P_5: scripted candidate failure; "
                              "P_10: scripted last-segment failure; "
                              "P_20: scripted last-segment failure")
    assert tried == [10, 20] and ctx.fallbacks == []
    with pytest.raises(CandidateFailed, match="only 7 points; nothing to split"):
        split(ctx, PATH40[:7], PATH40[6])
    assert tried == [10, 20]


def test_split_candidates_try_both_variants_and_record_failures(ctx, monkeypatch):
    """At each picked P_i the path prefix and a joint-space approach are both timed: at P_10
    there is no approach (limits) and the prefix works; at P_20 the approach cannot be planned
    and the prefix fails; at P_30 the prefix fails and the approach works. Each failure is a
    reason; the candidates' success estimates come from the action (probability, else margin,
    else 0).

    Guards against: the approach variant never tried, a failing variant ending the search, the
    success estimate not falling back to the margin.
    """
    from types import SimpleNamespace as NS

    from jaxpivot.task import algorithm2 as a2
    from jaxpivot.task._context import CandidateFailed

    approach = {10: None, 20: np.full(7, 20.5), 30: np.full(7, 30.5)}
    monkeypatch.setattr(a2, "_approach_waypoint", lambda ctx, q, u, scales: approach[int(q[0])])

    def plan(ctx, q_a, q_b, theta, *, waypoints, line, to_goal):
        assert not line and not to_goal and int(q_b[0]) == int(waypoints[0][0])
        if int(q_b[0]) == 20:
            raise CandidateFailed("scripted approach failure")
        return f"approach to P_{int(q_b[0])}"

    actions = {"prefix 10": NS(success_probability=float("nan"), margin=0.25),
               "approach to P_30": NS(success_probability=0.7)}

    def pivot(ctx, path, theta0, t_start):
        tag = path if isinstance(path, str) else f"prefix {len(path) - 1}"
        if tag not in actions:
            raise CandidateFailed(f"scripted failure of {tag}")
        return [tag], [NS(action=actions[tag])]

    monkeypatch.setattr(a2, "plan_segment_path", plan)
    monkeypatch.setattr(a2, "pivot_at_end", pivot)
    reasons = []
    found = a2._pivot_candidates(ctx, PATH40, [10, 20, 30], reasons)
    assert [(c.index, c.segments, c.success) for c in found] == [
        (10, ["prefix 10"], 0.25), (30, ["approach to P_30"], 0.7)]
    assert reasons == ["P_20 approach: scripted approach failure",
                       "P_20: scripted failure of prefix 20",
                       "P_30: scripted failure of prefix 30"]
    assert a2._success_estimate(NS(action=NS(success_probability=None, margin=None))) == 0.0


# -- the path end's direction check (Algorithm 2) --------------------------------------------


def test_end_direction_refuses_bad_final_directions(ctx, monkeypatch):
    """The final pivot-point velocity is set by hand (a stand-in for the path's end tangent):
    no motion, motion along the finger axis, a small in-plane share (0.2 < 0.25), and the
    wrong sense for exp1's negative rotation are each refused with their reason; the right
    sense is accepted with cos phi = -1; ``check=False`` skips the checks.

    Guards against: any of the four refusals disabled, the in-plane threshold ignored, the
    sign of the rotation ignored.
    """
    import jaxpivot.timing.law as law
    from jaxpivot.task._context import CandidateFailed, end_direction

    rb, th = ctx.robot, ctx.scene.theta0
    assert ctx.scene.theta_d < th
    qf = rb.ik(ctx.scene.goal.pose) if ctx.scene.goal.value.shape == (4, 4) else \
        ctx.scene.goal.value
    path = np.stack([qf, qf])
    R = rb.plane_frame(qf)[:3, :3]
    normal, r_perp = R[:, 2], R @ np.array([-np.sin(th), np.cos(th), 0.0])
    cases = [(np.zeros(3), "does not move"), (normal, "no component in the rotation plane"),
             (normal + 0.2 * r_perp, r"in-plane share 0\.196 < 0\.25"),
             (0.3 * r_perp, r"cos\(phi\) = \+1\.000, outside the accepted -\[0\.5, 1\.0\]")]
    for v, why in cases:
        monkeypatch.setattr(law, "path_end_velocity", lambda *a, v=v, **k: v)
        with pytest.raises(CandidateFailed, match=why):
            end_direction(ctx, path, th)
    assert end_direction(ctx, path, th, check=False).cos_phi == pytest.approx(1.0)
    monkeypatch.setattr(law, "path_end_velocity", lambda *a, **k: -0.3 * r_perp)
    out = end_direction(ctx, path, th)
    assert out.cos_phi == pytest.approx(-1.0) and out.gripper_ratio == pytest.approx(1.0)
    np.testing.assert_allclose(out.v_hat, -r_perp, atol=1e-12)


# -- the swing collision check ---------------------------------------------------------------


class _Recorder:
    """A collision checker stand-in: free unless the object angle is in ``blocked(angle)``."""

    def __init__(self, blocked):
        self.blocked, self.angles = blocked, []

    def is_free(self, q, object_angle=None):
        self.angles.append(object_angle)
        return not self.blocked(object_angle)


def test_swing_check_covers_the_whole_swing():
    """The impulsive stop models check 12 object angles from theta0 to theta_f at the stop
    pose, both ends included: an obstacle met only at theta_f itself is found and named.

    Guards against: the check removed, the end angle left out (``linspace(..., endpoint=
    False)``), fewer angles checked.
    """
    from types import SimpleNamespace as NS

    from jaxpivot.task._context import CandidateFailed
    from jaxpivot.task.algorithm2 import _check_swing

    free = _Recorder(lambda a: False)
    _check_swing(NS(checker=free), np.zeros(7), 0.2, -1.0)
    np.testing.assert_allclose(free.angles, np.linspace(0.2, -1.0, 12), rtol=0, atol=0)
    at_end = _Recorder(lambda a: a <= -1.0)
    with pytest.raises(CandidateFailed, match=r"swinging through -57\.3 deg at the stop pose"):
        _check_swing(NS(checker=at_end), np.zeros(7), 0.2, -1.0)
    assert len(at_end.angles) == 12


@pytest.fixture
def swing_blocked(monkeypatch):
    """Every scene checker refuses the object at any angle but the scene's theta0: paths
    (planned with the object at theta0) are unaffected, every swing collides."""
    from jaxpivot.task.scene_records import Scene

    real = Scene.collision_checker

    class Blocking:
        def __init__(self, checker, theta0):
            self.checker, self.theta0 = checker, theta0

        def is_free(self, q, object_angle=None):
            if object_angle is not None and abs(object_angle - self.theta0) > 1e-9:
                return False
            return self.checker.is_free(q, object_angle=object_angle)

        def __getattr__(self, name):
            return getattr(self.checker, name)

    monkeypatch.setattr(Scene, "collision_checker",
                        lambda self, robot, **kw: Blocking(real(self, robot, **kw), self.theta0))


@pytest.mark.parametrize("stop_model, where", [("paper", "at the stop pose"),
                                               ("braking", "during the stop")])
def test_a_colliding_swing_refuses_the_plan(swing_blocked, stop_model, where):
    """exp1's direct plan, with an obstacle wherever the object swings: the plan is refused
    (TaskInfeasibleError) and the reason names the swing collision, for the impulsive stop
    (``algorithm2._check_swing``) and for the braking stop (``braking._check_swing``, the arm
    moving while the object swings).

    Guards against: either swing check removed or its verdict ignored (the plan would be
    returned with a swing through the obstacle).
    """
    from jaxpivot.errors import TaskInfeasibleError
    from jaxpivot.task.algorithm1 import plan_task

    with pytest.raises(TaskInfeasibleError,
                       match=f"direct path: the object would collide while swinging through "
                             rf"-?\d+\.\d deg {where}"):
        plan_task("exp1", stop_model=stop_model, allow_waypoints=False, allow_split=False)


# -- the braking stop's own refusals (public behaviour of task/braking.py) -------------------


def _exp1_robot(**changes):
    """A private copy of exp1's robot with some attributes changed."""
    import copy

    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.task.scene import load_scene

    scene = load_scene("exp1")
    robot = copy.copy(shared_robot(scene.robot, scene.arm))
    for k, v in changes.items():
        setattr(robot, k, v)
    return robot


@pytest.mark.parametrize("changes, why", [
    ({"d_hold": None}, "robot 'baxter' has no carrying grip"),
    ({"finger_delay": 60.0}, r"shorter than the finger delay \(60\.000 s\): no release"),
])
def test_braking_refuses_a_robot_that_cannot_release_in_time(changes, why):
    """A robot file without a carrying grip, or fingers slower than the whole segment: the
    braking stop refuses the candidate (before any release is solved) and the user gets a
    TaskInfeasibleError with the reason.

    Guards against: the d_hold guard removed (a crash on None), the release window opened
    before the finger command can be sent (``lo >= T`` test removed).
    """
    from jaxpivot.errors import TaskInfeasibleError
    from jaxpivot.task.algorithm1 import plan_task

    with pytest.raises(TaskInfeasibleError, match=why):
        plan_task("exp1", robot=_exp1_robot(**changes), allow_waypoints=False,
                  allow_split=False)


def test_the_timing_law_torque_limits_reach_the_stop():
    """By default the planner gives the timing law 95 % of the URDF effort limits; a limit
    below what gravity alone needs refuses the candidate with the timing law's reason.

    Guards against: the default torque limits dropped (the braking stop would ignore the
    motors' torques), an infeasible timing law accepted.
    """
    from jaxpivot.errors import TaskInfeasibleError
    from jaxpivot.task.algorithm1 import TORQUE_RESERVE, _context, plan_task

    ctx = _context("exp1", None, None, None, None, None, None, None, 300, None)
    np.testing.assert_array_equal(ctx.timing_options["torque_limits"],
                                  TORQUE_RESERVE * np.asarray(ctx.robot.effort_limits))
    assert TORQUE_RESERVE == 0.95
    with pytest.raises(TaskInfeasibleError, match=r"direct path: timing law infeasible "
                                                  r"\(gravity\): the arm cannot be held"):
        plan_task("exp1", timing_options={"torque_limits": np.full(7, 1.0)},
                  allow_waypoints=False, allow_split=False)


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


# -- the atomic output folder ----------------------------------------------------------------


@pytest.mark.parametrize("existed", [False, True])
def test_output_folder_that_became_a_file_meanwhile_is_left_alone(tmp_path, existed):
    """While the files are staged, the output path is replaced by a user's file: the swap
    re-checks the path, raises OutputPathError, leaves that file as it is and removes the
    staging folder.

    Guards against: the re-check in ``_swap`` removed (the user's file would be renamed away
    and a NotADirectoryError raised instead).
    """
    from jaxpivot.errors import OutputPathError
    from jaxpivot.task.output import staged_folder

    out = tmp_path / "out"
    if existed:
        out.mkdir()
    with pytest.raises(OutputPathError, match="is an existing file"):
        with staged_folder(out) as tmp:
            (tmp / "plan.json").write_text("{}")
            if existed:
                out.rmdir()
            out.write_text("the user's notes")
    assert out.read_text() == "the user's notes"
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


# -- the fit's identifiability warnings ------------------------------------------------------


def _repeated_trial(n=6, noise=0.03, seed=0):
    """One trial's inputs logged n times, its rest angle measured with noise (rad): the
    trials cannot tell mu from sigma_k apart."""
    from jaxpivot.fit.synthetic import simulate_trials
    from jaxpivot.fit.trials import load_trials
    from jaxpivot.pivot.dynamics import rest_angle

    paper = ObjectParams.paper()
    a = [float(np.asarray(x)[0]) for x in simulate_trials(paper, 2, seed=1).arrays()[:5]]
    rest = float(rest_angle(paper, *a))
    rng = np.random.default_rng(seed)
    keys = ("theta0", "omega0", "d", "g_p", "alpha")
    return load_trials([dict(zip(keys, a, strict=True), theta_f=rest + noise * e)
                        for e in rng.standard_normal(n)])


def test_collinear_coefficients_warn():
    """Six logs of one and the same swing: mu and sigma_k are fitted from one equation, the
    fit warns that they are collinear (FitWarning, and in ``warnings``).

    Guards against: the condition-number warning removed (or its threshold raised past
    the singular case).
    """
    from jaxpivot.errors import FitWarning
    from jaxpivot.fit.estimation import fit_friction

    with pytest.warns(FitWarning, match=r"\('mu', 'sigma_k'\) are nearly collinear"):
        res = fit_friction(_repeated_trial(), ObjectParams.paper())
    assert any("nearly collinear" in m for m in res.warnings)


def test_a_batch_fit_warns_once_naming_the_flagged_fits():
    """A batch of two problems, a well-posed one and the collinear one: one FitWarning
    counting the flagged fits and quoting the first message; the well-posed fit has none.

    Guards against: the batch summary warning removed (a flagged batch fit would be silent).
    """
    from jaxpivot.errors import FitWarning
    from jaxpivot.fit.estimation import fit_friction_batch
    from jaxpivot.fit.synthetic import simulate_trials
    from jaxpivot.fit.trials import Trials

    good = simulate_trials(ObjectParams.paper(), 6, seed=3)
    batch = Trials.stack([good, _repeated_trial()])
    with pytest.warns(FitWarning, match=r"^1 of 2 fits have warnings, e\.g\.: the fitted "
                                        r"coefficients \('mu', 'sigma_k'\) are nearly collinear"):
        res = fit_friction_batch(batch, ObjectParams.paper())
    assert res.warnings[0] == () and res.warnings[1]


# -- planned segments inside the integrated planner ------------------------------------------


def test_segment_planning_failures_become_candidate_reasons():
    """Inside the integrated planner a waypoint that cannot be used, or a goal that collides,
    does not escape as an exception: it becomes the candidate's reason (the next fallback is
    tried), with the waypoint's status and the error's type in the text.

    Guards against: ``on_waypoint_failure="return"``'s empty path used as a path, a
    JaxPivotError from the planner ending ``plan_task`` instead of moving on.
    """
    from jaxpivot.task._context import CandidateFailed, plan_segment_path
    from jaxpivot.task.algorithm1 import _context

    ctx = _context("exp2", None, None, None, None, None, None, None, 300, None)
    rb, th = ctx.robot, ctx.scene.theta0
    q0 = rb.ik(ctx.scene.start.pose) if ctx.scene.start.value.shape == (4, 4) else \
        ctx.scene.start.value
    far = pose_from_xyz_rpy((2.5, 0.0, 0.0), (np.pi, 0.0, 0.0))
    with pytest.raises(CandidateFailed, match=r"^waypoint unreachable: waypoint pose is "
                                              r"unreachable"):
        plan_segment_path(ctx, q0, q0 + 0.01, th, waypoints=[far])
    inside = rb.lower - 0.1  # outside the joint limits
    with pytest.raises(CandidateFailed, match=r"^GoalInCollisionError: goal configuration .* "
                                              r"outside the joint limits"):
        plan_segment_path(ctx, q0, inside, th)
    assert ctx.timings.planning > 0.0


# -- the action search: the coarse grid's run as a fallback for the Newton hit ---------------


def test_refine_falls_back_to_the_grid_run_when_the_hit_is_narrow():
    """Oriented errors on an omega grid 0..10 rad/s (delta 0.1 rad) with a wide success
    plateau on 0..6 rad/s that never crosses zero, and four Newton hits (one per finger
    distance): outside the plateau with a narrow band (0.05 rad/s), the grid's plateau centre
    (3 rad/s, margin 3) is used instead; inside the plateau, or outside with exactly half the
    grid's margin (1.5), the hit is kept; a hit that missed the band (|e| = 0.2 > delta) is
    replaced even inside the plateau.

    Guards against: the grid fallback removed (``use_hit = hit_ok``), ``>=`` made ``>`` in
    the half-margin rule, a failed hit used.
    """
    import jax.numpy as jnp

    from jaxpivot.action._search import _hit_or_grid

    omegas = jnp.arange(11.0)
    row = jnp.array([0.05] * 7 + [0.5, 0.2, -0.5, -0.6])  # |e| <= 0.1 on 0..6 only
    e = jnp.broadcast_to(row, (1, 4, 11))
    x = jnp.array([[[8.0, 7.95, 8.05], [3.0, 2.95, 3.05], [8.0, 6.5, 9.5], [2.0, 1.9, 2.1]]])
    g = jnp.array([[[0.0, 0.1, -0.1]] * 3 + [[0.2, 0.1, -0.1]]])  # the last hit missed
    out = _hit_or_grid(x, g, jnp.ones((1, 4, 3), int), jnp.ones((1, 4, 3), bool), e, omegas,
                       0.1)
    np.testing.assert_array_equal(out.hit[0], [False, True, True, False])
    np.testing.assert_array_equal(out.omega[0], [3.0, 3.0, 8.0, 3.0])
    np.testing.assert_allclose(out.margin[0], [3.0, 0.05, 1.5, 3.0], atol=1e-6)  # float32
    np.testing.assert_allclose(out.lo[0], [0.0, 2.95, 6.5, 0.0], atol=1e-6)
    np.testing.assert_allclose(out.hi[0], [6.0, 3.05, 9.5, 6.0], atol=1e-6)
    np.testing.assert_array_equal(out.ok[0], [True] * 4)


# -- Algorithm 2 at one stop (the impulsive stop models) and the split's last segment --------


@pytest.fixture
def paper_ctx():
    """exp1 under the paper's stop model, with the fast deterministic action search, and its
    direct path (the scene's Cartesian line)."""
    from jaxpivot.task._context import StopModel, plan_segment_path
    from jaxpivot.task.algorithm1 import _context, _task_ends

    ctx = _context("exp1", None, None, "refine", None, None, None, None, 300, None,
                   stop_model="paper")
    assert ctx.stop_model == StopModel.PAPER
    ends = _task_ends(ctx)
    return ctx, plan_segment_path(ctx, ends.q0, ends.qf, ctx.scene.theta0)


def test_paper_stop_refuses_an_infeasible_timing_and_a_too_slow_arm(paper_ctx, monkeypatch):
    """At the stop of exp1's direct path (paper's eq. 6): the pivot works as planned; when the
    timing law's final answer is infeasible (its dense check failed) the candidate is refused
    with the timing law's reason; an arm that cannot start the object (omega cap 0) or only
    too slowly (0.05 rad/s) gets no action, each with its reason.

    Guards against: an infeasible trajectory returned as a pivot, the omega cap ignored, an
    infeasible action used.
    """
    import dataclasses

    import jaxpivot.timing.law as law
    from jaxpivot.task._context import CandidateFailed
    from jaxpivot.task.algorithm2 import _action_at_stop, pivot_at_end

    ctx, path = paper_ctx
    segments, pivots = pivot_at_end(ctx, path, ctx.scene.theta0, 0.0)
    assert segments[0].trajectory.feasible and pivots[0].stop_model == "paper"
    real, calls = law.time_path, []

    def rejects_the_final_timing(robot, p, end_speed, **kw):
        traj = real(robot, p, end_speed, **kw)
        calls.append(end_speed)
        if end_speed == 0.0:  # the probe for the fastest stop
            return traj
        return dataclasses.replace(traj, feasible=False, reason="limits_violated",
                                   message="scripted dense-check failure")

    monkeypatch.setattr(law, "time_path", rejects_the_final_timing)
    with pytest.raises(CandidateFailed, match=r"^timing law infeasible \(limits_violated\): "
                                              r"scripted dense-check failure"):
        pivot_at_end(ctx, path, ctx.scene.theta0, 0.0)
    assert len(calls) == 2 and calls[1] > 0.0
    g_p, alpha = ctx.robot.gravity_in_plane(path[-1])
    with pytest.raises(CandidateFailed, match="cannot move the pivot point in a transmitting"):
        _action_at_stop(ctx, ctx.scene.theta0, g_p, alpha, 0.0, -1.0)
    with pytest.raises(CandidateFailed, match=r"no action within \|omega0\| <= 0\.05 rad/s"):
        _action_at_stop(ctx, ctx.scene.theta0, g_p, alpha, 0.05, -1.0)


def test_the_splits_last_segment_refuses_an_infeasible_timing(paper_ctx, monkeypatch):
    """The re-planned rest of a split (P_i -> P_f, object at its new angle) is timed from
    rest to rest with the planner's timing options: limits that gravity alone exceeds refuse
    it with the timing law's reason (the split then moves on to its next candidate).

    Guards against: the last segment's feasibility check removed (an infeasible segment in a
    plan), the timing options not passed to it.
    """
    from types import SimpleNamespace as NS

    from jaxpivot.task import algorithm2 as a2
    from jaxpivot.task._context import CandidateFailed

    ctx, path = paper_ctx
    monkeypatch.setattr(a2, "plan_segment_path", lambda ctx, q_a, q_b, theta, line: path)
    pivot = NS(theta_f=ctx.scene.theta_d, t_stop=1.0, stop=None)
    seg = a2._last_segment(ctx, path[0], path[-1], pivot)
    assert seg.trajectory.feasible and seg.t_start == 1.0 and not seg.ends_with_pivot
    ctx.timing_options["torque_limits"] = np.full(7, 1.0)
    with pytest.raises(CandidateFailed, match=r"^last segment: timing law infeasible \(the arm "
                                              r"cannot be held against gravity"):
        a2._last_segment(ctx, path[0], path[-1], pivot)


# -- IK targets and waypoint directions ------------------------------------------------------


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


def test_waypoint_directions_keep_only_accepted_ones():
    """exp3's "up" waypoint would end the path in a direction outside the accepted cos(phi)
    range: it is dropped, only eq. 11's in-plane optimum stays (exp1 keeps both).

    Guards against: the direction filter of the waypoint candidates removed.
    """
    from jaxpivot.task.algorithm1 import _context, _task_ends, _waypoint_directions

    for name, kinds in (("exp3", ["eq11"]), ("exp1", ["eq11", "up"])):
        ctx = _context(name, None, None, None, None, None, None, None, 300, None)
        ends = _task_ends(ctx)
        assert [k for k, _ in _waypoint_directions(ctx, ends.qf, ends.sign)] == kinds
