"""The planner's algorithmic choices (issue 18 A): the paper's order of strategies beside ours,
Algorithm 1's retry with w ∪ P'_w, Algorithm 2 splitting a path through waypoints, eq. 12's
rule, and the re-plans of sec. V-C on an infeasible trajectory.

Most tests script path planning, Algorithm 2 and the split (as tests/test_nets_algorithm1.py
does) so that each branch is taken on purpose and the records are checked; the last ones run
the real planner on a scene (paper stop model, the branch forced by an edited timing law).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jaxpivot.errors import InvalidInputError


class _Script:
    """Stands in for path planning, Algorithm 2 and the split inside the strategies.

    A planned "path" is a tag: ``"direct"`` or the waypoint kinds it passes, e.g. ``"eq11"``,
    ``"up"``, ``"eq11+up"`` (the pose P_w and the joint-space approach are not told apart).
    ``fail``: tags whose pivot fails; ``split_ok``: tags whose split works; ``timing``: (tag,
    seed) pairs whose pivot fails with an infeasible trajectory (sec. V-C). ``calls`` records
    (what, tag, seed).
    """

    def __init__(self, fail=(), split_ok=(), timing=()):
        self.fail, self.split_ok = set(fail), set(split_ok)
        self.timing, self.calls = set(timing), []

    def plan(self, ctx, q_a, q_b, theta, *, waypoints=(), **kw):
        tag = "+".join(_kind_of(ctx, q_b, w) for w in waypoints) or "direct"
        self.calls.append(("plan", tag, ctx.seed))
        return tag

    def pivot(self, ctx, path, theta0, t_start, segment=0):
        from jaxpivot.task._context import CandidateFailed, TimingInfeasible

        self.calls.append(("pivot", path, ctx.seed))
        if (path, ctx.seed) in self.timing:
            raise TimingInfeasible(f"scripted infeasible timing at seed {ctx.seed}")
        if path in self.fail:
            raise CandidateFailed(f"scripted failure of {path}")
        return [f"segment {path}"], [f"pivot {path}"]

    def split(self, ctx, path, qf):
        from jaxpivot.task._context import CandidateFailed

        self.calls.append(("split", path, ctx.seed))
        if path not in self.split_ok:
            raise CandidateFailed(f"scripted split failure of {path}")
        return [f"split {path} part 1", f"split {path} part 2"], [f"split pivot {path}"]


def _kind_of(ctx, qf, target) -> str:
    """Which waypoint of eq. 11 a soft target (joint-space approach or pose) was built for."""
    from jaxpivot.task.strategies import _target_sets, _waypoint_directions

    sign = 1.0 if ctx.scene.theta_d >= ctx.scene.theta0 else -1.0
    for w in _waypoint_directions(ctx, qf, sign):
        for (t,) in _target_sets(ctx, qf, [w]):
            if np.shape(t) == np.shape(target) and np.allclose(t, target):
                return str(w.kind)
    raise AssertionError("a waypoint target of no eq. 11 direction")


@pytest.fixture
def script(scripted_planner):
    return lambda **kw: scripted_planner(_Script(**kw))


def _steps(plan):
    return [(a.strategy, a.base, a.status) for a in plan.attempts]


# -- Algorithm 1's retry: the second waypoint alone, or w ∪ P'_w ------------------------------


@pytest.mark.parametrize("order", ["ours", "paper"])
def test_union_retry_plans_through_both_waypoints(script, order):
    """exp2 (direction check fails): the first waypoint (eq11) fails; the paper's retry plans
    P_0 -> P_w -> P'_w -> P_f (eq11 then up) and uses it, ours plans through "up" alone. The
    records say so (WaypointAttempt.with_waypoints, the attempt's base).

    Guards against: the union dropping the first waypoint, its order reversed, the option
    ignored, the records not naming the union.
    """
    from jaxpivot.task.algorithm1 import plan_task

    s = script(fail={"eq11"})
    plan = plan_task("exp2", strategy_order=order, waypoint_retry="union")
    assert plan.strategy == "waypoint" and plan.pivots == ("pivot eq11+up",)
    assert [c[1] for c in s.calls if c[0] == "plan"][-1] == "eq11+up"
    assert [(w.kind, w.status, w.with_waypoints) for w in plan.waypoints] == [
        ("eq11", "failed", ()), ("up", "used", ("eq11",))]
    assert _steps(plan)[-1] == ("waypoint", "waypoints eq11+up", "used")
    assert plan.settings["waypoint_retry"] == "union"
    assert plan.settings["strategy_order"] == order
    s = script(fail={"eq11"})
    alone = plan_task("exp2", strategy_order=order)
    assert alone.pivots == ("pivot up",) and alone.waypoints[-1].with_waypoints == ()
    assert "eq11+up" not in [c[1] for c in s.calls]


# -- Algorithm 2 on a path through waypoints ---------------------------------------------------


def test_our_order_splits_a_waypoint_path_when_the_direct_split_fails(script):
    """exp1: direct, both waypoints and the split of the direct path fail; the split of the
    first waypoint's path works and is used (ours: the split is the last resort, direct path
    first).

    Guards against: the split applied only to the direct path (issue 18's finding), the
    waypoint paths split before the direct one.
    """
    from jaxpivot.task.algorithm1 import plan_task

    s = script(fail={"direct", "eq11", "up"}, split_ok={"eq11", "up"})
    plan = plan_task("exp1")
    assert plan.strategy == "split" and plan.pivots == ("split pivot eq11",)
    assert [c[1] for c in s.calls if c[0] == "split"] == ["direct", "eq11"]
    assert _steps(plan)[-2:] == [("split", "direct", "failed"),
                                 ("split", "waypoint eq11", "used")]
    assert "split path (eq. 12): scripted split failure of direct" in plan.fallbacks


def test_paper_order_splits_the_waypoint_path_before_the_second_waypoint(script):
    """exp2 in the paper's order: the path through P_w fails, and compute_trajectory splits
    that same path (Algorithm 2) before the second waypoint is tried; with that split failing
    too, w ∪ P'_w is planned and split in turn.

    Guards against: the paper's order falling back to ours (second waypoint before the split),
    the split run on a re-planned direct path instead of the waypoint path.
    """
    from jaxpivot.task.algorithm1 import plan_task

    s = script(fail={"eq11"}, split_ok={"eq11"})
    plan = plan_task("exp2", strategy_order="paper")
    assert plan.strategy == "split" and plan.pivots == ("split pivot eq11",)
    assert [c[:2] for c in s.calls][-3:] == [("plan", "eq11"), ("pivot", "eq11"),
                                             ("split", "eq11")]
    assert ("plan", "direct") not in [c[:2] for c in s.calls]
    s = script(fail={"eq11", "eq11+up"}, split_ok={"eq11+up"})
    plan = plan_task("exp2", strategy_order="paper", waypoint_retry="union")
    assert plan.pivots == ("split pivot eq11+up",)
    assert [c[1] for c in s.calls if c[0] == "split"] == ["eq11", "eq11+up"]
    assert _steps(plan)[-1] == ("split", "waypoints eq11+up", "used")


def test_paper_order_splits_the_direct_path_before_any_waypoint(script):
    """exp1 (concordant) with a failing direct trajectory: the paper splits the direct path at
    once (compute_trajectory), ours tries the waypoints first and splits last.

    Guards against: the order option ignored, the direction check skipped in the paper's order.
    """
    from jaxpivot.task.algorithm1 import plan_task

    s = script(fail={"direct"}, split_ok={"direct"})
    plan = plan_task("exp1", strategy_order="paper")
    assert plan.strategy == "split"
    assert [c[:2] for c in s.calls] == [("plan", "direct"), ("pivot", "direct"),
                                        ("split", "direct")]
    s = script(fail={"direct"}, split_ok={"direct"})
    assert plan_task("exp1").strategy == "waypoint"
    assert not [c for c in s.calls if c[0] == "split"]


def test_paper_order_ends_after_the_retry(script):
    """Everything fails in the paper's order: no plan, and the message names the split of
    each path tried (no ours-style split of a separately planned direct path).

    Guards against: a None outcome returned as a plan, a split the paper never does.
    """
    from jaxpivot.errors import TaskInfeasibleError
    from jaxpivot.task.algorithm1 import plan_task

    s = script(fail={"eq11", "up"})
    with pytest.raises(TaskInfeasibleError, match="of the waypoint up path"):
        plan_task("exp2", strategy_order="paper")
    assert [c[1] for c in s.calls if c[0] == "split"] == ["eq11", "up"]


# -- sec. V-C: re-plan on an infeasible trajectory ---------------------------------------------


def test_infeasible_timing_is_replanned_with_a_new_seed_first(script):
    """exp3 (RRT, concordant): the direct path's trajectory is infeasible at the scene's seed;
    it is re-planned with a new seed and that one is used, before any waypoint. With
    ``replans=0`` the planner moves on to the waypoint at once; on exp1's straight line (the
    same path whatever the seed) no re-plan is made.

    Guards against: the re-plan missing (next strategy at once), an unbounded retry, the
    attempts not recorded, a re-plan of a deterministic path.
    """
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.strategies import SEED_STEP

    seed = 1
    s = script(timing={("direct", seed)})
    plan = plan_task("exp3", seed=seed)
    assert plan.strategy == "direct" and plan.pivots == ("pivot direct",)
    assert [(a.base, a.seed, a.status) for a in plan.attempts] == [
        ("direct", seed, "timing_infeasible"), ("direct", seed + SEED_STEP, "used")]
    assert [c[2] for c in s.calls if c[0] == "plan"] == [seed, seed + SEED_STEP]
    assert "infeasible timing" in plan.attempts[0].reason
    s = script(timing={("direct", seed)})
    plan = plan_task("exp3", seed=seed, replans=0)
    assert plan.strategy == "waypoint" and plan.attempts[0].status == "timing_infeasible"
    s = script(timing={("direct", seed + k * SEED_STEP) for k in range(3)})
    plan = plan_task("exp3", seed=seed, replans=2)
    assert [a.seed for a in plan.attempts if a.base == "direct"] == [
        seed, seed + SEED_STEP, seed + 2 * SEED_STEP]
    assert "after 2 re-plan(s)" in plan.fallbacks[0]
    s = script(timing={("direct", seed)})
    plan = plan_task("exp1", seed=seed)
    assert [(a.base, a.status) for a in plan.attempts][0] == ("direct", "timing_infeasible")
    assert [c[1] for c in s.calls if c[0] == "plan"].count("direct") == 1


# -- the options at the boundary ----------------------------------------------------------------


@pytest.mark.parametrize("kw, words", [
    ({"strategy_order": "theirs"}, "strategy_order must be one of ['ours', 'paper']"),
    ({"waypoint_retry": "both"}, "waypoint_retry must be one of ['alone', 'union']"),
    ({"split_rule": "best"}, "split_rule must be one of ['success', 'eq12']"),
    ({"replans": -1}, "replans must be an integer in [0, 10], got -1"),
    ({"replans": 2.5}, "replans must be an integer in [0, 10], got 2.5"),
    ({"replans": True}, "replans must be an integer in [0, 10], got True"),
])
def test_bad_choices_fail_before_planning(script, kw, words):
    from jaxpivot.task.algorithm1 import plan_task

    s = script()
    with pytest.raises(InvalidInputError) as err:
        plan_task("exp1", **kw)
    assert words in str(err.value) and s.calls == []


def test_choices_accept_enums_and_strings(script):
    from jaxpivot.task import SplitRule, StrategyOrder, WaypointRetry
    from jaxpivot.task.algorithm1 import plan_task

    script()
    plan = plan_task("exp1", strategy_order=StrategyOrder.PAPER, split_rule="eq12",
                     waypoint_retry=WaypointRetry.UNION, replans=np.int64(3))
    flat = {k: v for k, v in plan.settings.items() if k != "options"}
    assert flat == {"strategy_order": "paper", "waypoint_retry": "union",
                    "split_rule": "eq12", "replans": 3, "stop_model": "braking",
                    "finger_distances": "continuous", "roll_tolerance_deg": 0.0,
                    "undershoot_deg": 0.0}
    strategy = plan.settings["options"]["strategy"]  # the whole record too (tests/test_options)
    assert (strategy["strategy_order"], strategy["replans"]) == ("paper", 3)
    assert SplitRule("eq12") is SplitRule.EQ12


# -- the real planner -------------------------------------------------------------------------


def test_real_replan_after_an_infeasible_trajectory(monkeypatch):
    """exp2's waypoint path (RRT, paper stop model) with the timing law made to refuse the
    first v* it is asked for: the path is re-planned with a new seed, its trajectory is
    feasible, and the pivot lands within delta.

    Guards against: the re-plan branch only working on a script.
    """
    import jaxpivot.timing.law as law
    from jaxpivot.pivot.dynamics import rest_angle
    from jaxpivot.task.algorithm1 import plan_task

    real, refused = law.time_path, []

    def refuse_first_final(robot, path, end_speed, **kw):
        traj = real(robot, path, end_speed, **kw)
        if end_speed > 0.0 and not refused:
            refused.append(end_speed)
            return dataclasses.replace(traj, feasible=False, reason="limits_violated",
                                       message="refused once by the test")
        return traj

    monkeypatch.setattr(law, "time_path", refuse_first_final)
    plan = plan_task("exp2", stop_model="paper", method="refine", allow_split=False)
    assert len(refused) == 1 and plan.strategy == "waypoint"
    first, used = plan.attempts[0], plan.attempts[-1]
    assert (first.base, first.status) == ("waypoint eq11", "timing_infeasible")
    assert "refused once by the test" in first.reason
    assert (used.base, used.status) == ("waypoint eq11", "used") and used.seed != first.seed
    assert plan.segments[0].trajectory.feasible
    p, sc = plan.pivot, plan.scene_data
    theta_f = float(rest_angle(plan.params, p.theta0, p.omega0, p.d, p.g_p, p.alpha))
    assert abs(theta_f - sc.theta_d) <= sc.integration.delta


def test_real_eq12_rule_pivots_only_at_the_best_transmitting_point():
    """exp3's direct path (paper stop model) split with the paper's rule: only the point that
    eq. 12 ranks first is timed (along the planned path, no run-up), and there the arm's limits
    allow no landing action, so the paper's split fails where ours (six points, run-ups)
    finds a plan; the attempt records the one reason.

    Guards against: the eq12 option ignored (several points tried), the failure not recorded.
    """
    import re

    from jaxpivot.errors import TaskInfeasibleError
    from jaxpivot.task.algorithm1 import _context, _task_ends, plan_task
    from jaxpivot.task.algorithm2 import _split_points
    from jaxpivot.task.strategies import plan_segment_path

    with pytest.raises(TaskInfeasibleError) as err:
        plan_task("exp3", stop_model="paper", split_rule="eq12", allow_waypoints=False)
    split = [f for f in str(err.value).split("; split path (eq. 12)")][1:]
    assert len(split) == 1
    points = re.findall(r"P_(\d+): ", split[0])
    assert len(points) == 1
    ctx = _context("exp3", None, None, None, None, None, None, None, 300, None,
                   stop_model="paper")
    ends = _task_ends(ctx)
    path = plan_segment_path(ctx, ends.q0, ends.qf, ctx.scene.theta0)
    assert int(points[0]) == _split_points(ctx, path)[0]
    ours = plan_task("exp3", stop_model="paper", allow_waypoints=False)
    assert ours.strategy == "split" and ours.attempts[-1].status == "used"
