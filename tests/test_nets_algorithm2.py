"""Safety nets of Algorithm 2: the split's candidates and last segment, the path end's
direction check, the swing collision checks and the stop models' own refusals.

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

# -- the split (eq. 12) and its candidates ---------------------------------------------------


@pytest.fixture
def ctx():
    """A fresh planning context for exp1 (its own fallback list)."""
    from jaxpivot.task.algorithm1 import _context

    return _context("exp1", None, None, None, None, None, None, None, 300, None)


class _Pivot(str):
    """A scripted pivot: its name, and the joints the arm stops at (``q_stop``, rad)."""


def _candidate(success, index):
    from jaxpivot.task.algorithm2 import SplitCandidate

    pivot = _Pivot(f"pivot P_{index}")
    pivot.q_stop = PATH40[index]  # the last segment starts where the pivot's arm stopped
    return SplitCandidate(success, index, [f"to P_{index}"], [pivot])


def _scripted_split(monkeypatch, candidates, fail_last):
    """split() with its candidates given and a last segment P_i -> P_f that fails for the
    indices in ``fail_last``; returns the list of indices whose last segment was planned."""
    from jaxpivot.task import algorithm2 as a2
    from jaxpivot.task._context import CandidateFailed

    def pivot_candidates(ctx, path, picked, reasons, approach=True):
        assert picked == [10, 20, 30] and approach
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
    # the candidates' pivots (a braking family's full release may be deferred: no deferral)
    monkeypatch.setattr(a2, "_pivot_or_defer", lambda c, p, th: (*pivot(c, p, th, 0.0), None))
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
    from jaxpivot.task._context import CandidateFailed, TimingInfeasible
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
    with pytest.raises(TimingInfeasible, match=r"^timing law infeasible \(limits_violated\): "
                                              r"scripted dense-check failure"):
        pivot_at_end(ctx, path, ctx.scene.theta0, 0.0)
    assert len(calls) == 2 and calls[1] > 0.0
    g_p, alpha = ctx.robot.gravity_in_plane(path[-1])
    with pytest.raises(CandidateFailed, match="cannot move the pivot point in a transmitting"):
        _action_at_stop(ctx, ctx.scene.theta0, g_p, alpha, 0.0, -1.0)
    # the arm's cap, not the scene's bound, is what stops it: sec. V-C's case (re-plan first)
    with pytest.raises(TimingInfeasible, match=r"no action within \|omega0\| <= 0\.05 rad/s"):
        _action_at_stop(ctx, ctx.scene.theta0, g_p, alpha, 0.05, -1.0)
    slow = dataclasses.replace(ctx.scene.integration, omega_max=0.05)
    bounded = dataclasses.replace(ctx, scene=dataclasses.replace(ctx.scene, integration=slow))
    with pytest.raises(CandidateFailed) as err:  # the scene's own bound: no re-plan helps
        _action_at_stop(bounded, ctx.scene.theta0, g_p, alpha, 1e3, -1.0)
    assert not isinstance(err.value, TimingInfeasible)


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
    pivot = NS(theta_f=ctx.scene.theta_d, t_stop=1.0, t_rest=1.25, d=0.017, stop=None)
    seg = a2._last_segment(ctx, path[0], path[-1], pivot)
    delay = ctx.robot.finger_delay
    # the rest starts once the swing has settled (t_rest) and the fingers have closed
    assert seg.trajectory.feasible and not seg.ends_with_pivot
    assert seg.t_start == pytest.approx(1.25 + delay) and delay > 0
    (grip,) = seg.gripper_events
    assert (grip.what, grip.time, grip.finger_distance) == ("grip", -delay, ctx.robot.d_hold)
    ctx.timing_options["torque_limits"] = np.full(7, 1.0)
    with pytest.raises(CandidateFailed, match=r"^last segment: timing law infeasible \(gravity\): "
                                              r"the arm cannot be held against gravity"):
        a2._last_segment(ctx, path[0], path[-1], pivot)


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
