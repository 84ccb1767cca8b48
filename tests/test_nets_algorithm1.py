"""Safety nets of Algorithm 1: the direction check, the direct path, each waypoint and its
targets, the split as the last resort, segment planning failures, and the atomic output.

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

from jaxpivot.task.poses import pose_from_xyz_rpy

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
def script(scripted_planner):
    return lambda **kw: scripted_planner(_Script(**kw))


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


# -- waypoint directions ---------------------------------------------------------------------


def test_waypoint_directions_keep_only_accepted_ones():
    """exp3's "up" waypoint would end the path in a direction outside the accepted cos(phi)
    range: it is dropped, only eq. 11's in-plane optimum stays (exp1 keeps both).

    Guards against: the direction filter of the waypoint candidates removed.
    """
    from jaxpivot.task.algorithm1 import _context, _task_ends
    from jaxpivot.task.strategies import _waypoint_directions

    for name, kinds in (("exp3", ["eq11"]), ("exp1", ["eq11", "up"])):
        ctx = _context(name, None, None, None, None, None, None, None, 300, None)
        ends = _task_ends(ctx)
        assert [k for k, _ in _waypoint_directions(ctx, ends.qf, ends.sign)] == kinds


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
