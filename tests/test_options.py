"""plan_task's options as records (issue 28, part 6): StrategyOptions, ActionOptions,
TimingOptions and PlanOptions are checked when built, hold enums, give plan_task its defaults,
take the old keywords and dicts, and are recorded whole in Plan.settings (read back by
PlanOptions.from_settings, from a written plan.json too); the CLI builds one from its flags.

The scripted tests replace path planning and Algorithm 2 (the ``scripted_planner`` fixture of
tests/conftest.py) so that only the set-up runs; two tests plan exp1 for real.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import math

import numpy as np
import pytest

from jaxpivot.action.noise import NoiseModel
from jaxpivot.errors import InvalidInputError
from jaxpivot.task._context import StopModel
from jaxpivot.task._keywords import options_from_keywords
from jaxpivot.task.choices import FingerDistances, SplitRule, StrategyOrder, WaypointRetry
from jaxpivot.task.options import (
    TIME_PATH_EXTRA,
    ActionOptions,
    PlanOptions,
    StrategyOptions,
    TimingOptions,
)

# -- checked when built ------------------------------------------------------------------------


@pytest.mark.parametrize("kind, kw, words", [
    # an unknown enum value
    (StrategyOptions, {"strategy_order": "theirs"},
     "StrategyOptions.strategy_order must be one of ['ours', 'paper'], got 'theirs'"),
    (StrategyOptions, {"split_rule": "best"}, "StrategyOptions.split_rule must be one of"),
    (ActionOptions, {"finger_distances": "loose"}, "ActionOptions.finger_distances must be one"),
    (PlanOptions, {"stop_model": "soft"}, "PlanOptions.stop_model must be one of"),
    (ActionOptions, {"method": "best"}, "ActionOptions.method must be one of ['refine'"),
    # integers: out of range, not integral, a bool
    (StrategyOptions, {"replans": -1}, "StrategyOptions.replans must be an integer in [0, 10]"),
    (StrategyOptions, {"replans": 2.5}, "got 2.5"),
    (StrategyOptions, {"replans": True}, "got True"),
    (TimingOptions, {"n_grid": 2}, "TimingOptions.n_grid must be an integer in [3, 20000], "
                                   "got 2"),
    (ActionOptions, {"n_samples": 0}, "ActionOptions.n_samples must be an integer in "
                                      "[1, 1000000], got 0"),
    # budgets a typo makes a hang or an out-of-memory crash: refused when built
    (TimingOptions, {"n_grid": 10**9}, "got 1000000000"),
    (ActionOptions, {"n_samples": 10**12}, "got 1000000000000"),
    (ActionOptions, {"n_times": 1}, "ActionOptions.n_times must be an integer in [2, 4096]"),
    (ActionOptions, {"n_d": 10**6}, "ActionOptions.n_d must be an integer in [2, 1000]"),
    (ActionOptions, {"n_candidates": 0}, "ActionOptions.n_candidates must be an integer in "
                                         "[1, 256]"),
    # numbers: NaN, negative, out of range, not a number
    (StrategyOptions, {"h": math.nan}, "StrategyOptions.h must lie in (0, inf) m"),
    (StrategyOptions, {"h": -0.3}, "got -0.3"),
    (StrategyOptions, {"roll_tolerance": 2.0}, "StrategyOptions.roll_tolerance must lie in "
                                               "[0, pi/2] rad or be None, got 2.0"),
    (ActionOptions, {"undershoot": -0.1}, "ActionOptions.undershoot must lie in [0, pi/2] rad"),
    (ActionOptions, {"undershoot": "ten"}, "got 'ten'"),
    (ActionOptions, {"short_weight": 1.5}, "ActionOptions.short_weight must lie in [0, 1]"),
    (ActionOptions, {"max_loose": math.nan}, "ActionOptions.max_loose must lie in [0, 1]"),
    (TimingOptions, {"torque_reserve": 0.0}, "TimingOptions.torque_reserve must lie in (0, 1]"),
    (TimingOptions, {"gripper_speed_limit": -1.0}, "gripper_speed_limit must lie in (0, inf) m/s"),
    (TimingOptions, {"torque_limits": (50.0, math.nan)}, "TimingOptions.torque_limits must be "
                                                         "numbers > 0 N m"),
    (ActionOptions, {"d_set": (0.01, -0.01)}, "ActionOptions.d_set must be numbers > 0 m"),
    (ActionOptions, {"d_set": ()}, "got ()"),
    (ActionOptions, {"omega_max": 0.0}, "ActionOptions.omega_max must lie in (0, inf) rad/s"),
    (ActionOptions, {"speed_shares": (1.2,)}, "ActionOptions.speed_shares must be numbers in "
                                              "(0, 1]"),
    # pairs
    (StrategyOptions, {"cos_phi_range": (0.6, 0.5)}, "StrategyOptions.cos_phi_range must be "
                                                     "(lo, hi) with 0 <= lo < hi <= 1"),
    (ActionOptions, {"d_range": (0.02, 0.01)}, "ActionOptions.d_range must be (lo, hi) m"),
    (ActionOptions, {"d_range": 0.01}, "got 0.01"),
    # flags, records, the passthrough
    (StrategyOptions, {"allow_split": "yes"}, "StrategyOptions.allow_split must be True or "
                                              "False, got 'yes'"),
    (PlanOptions, {"compile_ahead": 1}, "PlanOptions.compile_ahead must be True or False"),
    (ActionOptions, {"noise": "paper"}, "ActionOptions.noise must be a NoiseModel or None"),
    (PlanOptions, {"strategy": {"replans": 1}}, "PlanOptions.strategy must be a StrategyOptions"),
    (ActionOptions, {"extra": {"noise": None}}, "ActionOptions.extra must be keywords other "
                                                "than the typed fields"),
    (TimingOptions, {"extra": {"bogus": 1}}, "TimingOptions.extra must be keywords among"),
    (PlanOptions, {"action": ActionOptions(undershoot=0.1), "stop_model": "paper"},
     "ActionOptions.undershoot > 0 needs stop_model='braking'"),
])  # fmt: skip
def test_a_bad_field_is_refused_naming_field_value_and_what_is_allowed(kind, kw, words):
    with pytest.raises(InvalidInputError) as err:
        kind(**kw)
    assert words in str(err.value)


def test_string_values_become_enums_and_numbers_plain_types():
    s = StrategyOptions(strategy_order="paper", waypoint_retry="union", split_rule="eq12",
                        replans=np.int64(3), h=np.float32(0.25), cos_phi_range=[0.4, 1])
    assert (s.strategy_order, s.waypoint_retry, s.split_rule) == (
        StrategyOrder.PAPER, WaypointRetry.UNION, SplitRule.EQ12)
    assert type(s.strategy_order) is StrategyOrder and type(s.replans) is int
    assert type(s.h) is float and s.cos_phi_range == (0.4, 1.0)
    a = ActionOptions(finger_distances="paper", speed_shares=[0.8, 0.9])
    assert a.finger_distances is FingerDistances.PAPER and a.speed_shares == (1.0, 0.9, 0.8)
    assert PlanOptions(stop_model="impulse").stop_model is StopModel.IMPULSE
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.replans = 4


def test_timing_passthrough_names_are_time_paths_keywords():
    """TIME_PATH_EXTRA names time_path's own keywords (none of them a typed field), so a
    timing_options key the timing law takes is never refused."""
    from jaxpivot.timing.law import time_path

    names = set(inspect.signature(time_path).parameters) - {"robot", "path", "end_speed"}
    typed = {f.name for f in dataclasses.fields(TimingOptions)} - {"extra"}
    assert set(TIME_PATH_EXTRA) == names - typed


# -- the old keywords ------------------------------------------------------------------------


def test_old_keywords_and_dicts_map_onto_the_records():
    got = options_from_keywords(
        strategy_order="paper", replans=0, h=0.25, allow_split=False, method="refine",
        undershoot=0.1, n_grid=200, compile_ahead=False,
        action_options={"speed_shares": (1.0,), "n_samples": 64, "braking_shares": (0.5,)},
        timing_options={"torque_limits": None, "tol": 0.02})  # fmt: skip
    assert got == PlanOptions(
        StrategyOptions(strategy_order="paper", replans=0, h=0.25, allow_split=False),
        ActionOptions(method="refine", undershoot=0.1, speed_shares=(1.0,), n_samples=64,
                      extra={"braking_shares": (0.5,)}),
        TimingOptions(n_grid=200, torque_reserve=None, extra={"tol": 0.02}),
        compile_ahead=False)  # fmt: skip
    # the solver gets every key, a release option no record names too
    kw = got.action.solver_keywords()
    assert kw["braking_shares"] == (0.5,) and kw["n_samples"] == 64
    assert kw["undershoot"] == 0.1 and kw["short_weight"] == pytest.approx(0.9)
    assert options_from_keywords(timing_options={"torque_limits": "urdf"}).timing == \
        TimingOptions(torque_reserve=1.0)
    with pytest.raises(InvalidInputError, match="plan_task takes no option 'n_gird'"):
        options_from_keywords(n_gird=3)


@pytest.mark.parametrize("kw, words", [
    ({"strategy_order": "paper"}, "strategy_order='paper' disagrees with "
                                  "options.strategy.strategy_order"),
    ({"n_grid": 300}, "n_grid=300 disagrees with options.timing.n_grid=200"),
    ({"stop_model": "braking"}, "stop_model='braking' disagrees with options.stop_model"),
    ({"action_options": {"speed_shares": (1.0, 0.5)}}, "options.action.speed_shares"),
    ({"action_options": {"braking_shares": (0.6,)}},
     "braking_shares=(0.6,) disagrees with options.action.extra['braking_shares']"),
])  # fmt: skip
def test_a_keyword_that_disagrees_with_options_is_refused(kw, words):
    opts = PlanOptions(action=ActionOptions(extra={"braking_shares": (0.5,)}),
                       timing=TimingOptions(n_grid=200), stop_model="impulse")
    with pytest.raises(InvalidInputError) as err:
        options_from_keywords(opts, **kw)
    assert words in str(err.value) and "give it in one place" in str(err.value)


def test_a_keyword_that_agrees_with_options_or_adds_to_it_is_taken():
    opts = PlanOptions(strategy=StrategyOptions(strategy_order="paper"))
    assert options_from_keywords(opts, strategy_order="paper", replans=None) == opts
    added = options_from_keywords(opts, action_options={"braking_shares": (0.5,)})
    assert added.action.extra == {"braking_shares": (0.5,)} and added.strategy == opts.strategy
    with pytest.raises(InvalidInputError, match="options must be a PlanOptions"):
        options_from_keywords({"strategy": {}})


# -- plan_task: defaults, keyword and record alike (scripted) -----------------------------------


class _Script:
    """Path planning and Algorithm 2 stood in for; the context of the pivot is kept."""

    def __init__(self):
        self.ctx = None

    def plan(self, ctx, q_a, q_b, theta, **kw):
        return "direct"

    def pivot(self, ctx, path, theta0, t_start, segment=0):
        self.ctx = ctx
        return [f"segment {path}"], [f"pivot {path}"]

    def split(self, ctx, path, qf):
        from jaxpivot.task._context import CandidateFailed

        raise CandidateFailed("scripted")


def _seen(ctx) -> dict:
    """What the planning stages read of the context the options made."""
    return {"n_grid": ctx.n_grid, "method": ctx.method, "h": ctx.h, "cos": ctx.cos_range,
            "action": {k: v for k, v in ctx.action_options.items() if k != "d_range"},
            "d_range": ctx.action_options.get("d_range"), "shares": ctx.speed_shares,
            "torque": np.asarray(ctx.timing_options["torque_limits"]).tolist(),
            "timing_keys": sorted(ctx.timing_options), "stop": ctx.stop_model,
            "choices": (ctx.order, ctx.waypoint_retry, ctx.split_rule, ctx.replans),
            "fingers": ctx.finger_distances, "roll": ctx.roll_tolerance}


def test_the_records_defaults_are_plan_tasks_old_defaults(scripted_planner):
    """No options, PlanOptions(), and the old signature's defaults written out (n_grid 300,
    braking, ours/alone/success, 2 re-plans, no undershoot, 95 % of the effort limits) give
    plan_task the same context and the same settings."""
    from jaxpivot.task.algorithm1 import plan_task

    runs = []
    for kw in ({}, {"options": PlanOptions()},
               {"n_grid": 300, "allow_waypoints": True, "allow_split": True,
                "stop_model": "braking", "strategy_order": "ours", "waypoint_retry": "alone",
                "split_rule": "success", "replans": 2, "compile_ahead": True, "undershoot": 0.0,
                "action_options": {}, "timing_options": {}}):  # fmt: skip
        s = scripted_planner(_Script())
        plan = plan_task("exp1", **kw)
        runs.append((_seen(s.ctx), plan.settings))
    assert runs[0] == runs[1] == runs[2]
    seen = runs[0][0]
    assert seen["action"] == {} and seen["n_grid"] == 300 and seen["timing_keys"] == [
        "torque_limits"]
    effort = np.asarray(s.ctx.robot.effort_limits, float)
    np.testing.assert_allclose(seen["torque"], 0.95 * effort, rtol=1e-12)
    assert seen["choices"] == ("ours", "alone", "success", 2) and seen["stop"] == "braking"


def test_keywords_and_records_give_the_same_plan_settings(scripted_planner):
    from jaxpivot.task.algorithm1 import plan_task

    s = scripted_planner(_Script())
    old = plan_task("exp1", strategy_order="paper", replans=3, undershoot=0.1, h=0.25,
                    cos_phi_range=(0.4, 1.0), compile_ahead=False,
                    action_options={"speed_shares": (1.0,), "n_samples": 64})  # fmt: skip
    ctx_old = _seen(s.ctx)
    opts = PlanOptions(StrategyOptions(strategy_order="paper", replans=3, h=0.25,
                                       cos_phi_range=(0.4, 1.0)),
                       ActionOptions(undershoot=0.1, speed_shares=(1.0,), n_samples=64),
                       compile_ahead=False)  # fmt: skip
    new = plan_task("exp1", options=opts)
    assert new.settings == old.settings and _seen(s.ctx) == ctx_old
    assert ctx_old["action"] == {"n_samples": 64, "undershoot": 0.1, "short_weight": 0.9}
    assert new.settings["undershoot_deg"] == pytest.approx(math.degrees(0.1))
    assert new.settings["options"]["strategy"]["h_m"] == 0.25
    with pytest.raises(InvalidInputError, match="disagrees"):
        plan_task("exp1", options=opts, replans=2)


def test_settings_rebuild_the_options_in_effect(scripted_planner):
    """Plan.settings["options"] is JSON and gives back the PlanOptions of the run, the scene's
    values filled in; planning again with it records the same settings."""
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.scene import load_scene

    scripted_planner(_Script())
    opts = PlanOptions(action=ActionOptions(noise=NoiseModel.paper().replace(speed=0.1),
                                            n_d=24),
                       timing=TimingOptions(torque_limits=(40.0,) * 7, extra={"tol": 0.02}))
    plan = plan_task("exp1", options=opts)
    back = PlanOptions.from_settings(json.loads(json.dumps(plan.settings)))
    integ = load_scene("exp1").integration
    assert back == dataclasses.replace(
        opts, strategy=opts.strategy.replace(h=integ.h, cos_phi_range=integ.cos_phi_range,
                                             roll_tolerance=integ.roll_tolerance),
        action=opts.action.replace(method=integ.action_method, finger_distances="continuous",
                                   d_set=integ.d_set, omega_max=integ.omega_max))
    assert back.action.noise.speed == pytest.approx(0.1)
    assert plan_task("exp1", options=back).settings == plan.settings


def test_d_set_and_omega_max_replace_the_scenes(scripted_planner):
    """ActionOptions' d_set and omega_max replace the scene's integration settings: the stages
    see them, the plan's scene record holds them, settings record them; a d_set that does not
    hold the object is refused before planning."""
    from jaxpivot.errors import NotHeldError
    from jaxpivot.task.algorithm1 import plan_task

    s = scripted_planner(_Script())
    opts = PlanOptions(action=ActionOptions(d_set=(0.012, 0.014), omega_max=3.0),
                       compile_ahead=False)
    plan = plan_task("exp1", options=opts)
    integ = s.ctx.scene.integration
    assert (integ.d_set, integ.omega_max) == ((0.012, 0.014), 3.0)
    assert plan.scene_data.integration.d_set == (0.012, 0.014)
    action = plan.settings["options"]["action"]
    assert (action["d_set_m"], action["omega_max_rad_per_s"]) == ([0.012, 0.014], 3.0)
    s.ctx = None
    with pytest.raises(NotHeldError, match="do not hold the object"):
        plan_task("exp1", options=opts.replace(action=ActionOptions(d_set=(0.012, 0.05))))
    assert s.ctx is None


def test_every_record_reads_back_its_own_dict():
    full = PlanOptions(
        StrategyOptions("paper", "union", "eq12", 4, False, True, 0.2, (0.4, 0.9), 0.3),
        ActionOptions("robust", "paper", 0.2, 0.5, (1.0, 0.7), (1.0, 0.6), (0.05,),
                      NoiseModel.paper(), 128, 32, 4,
                      24, 0.05, (0.01, 0.03), (0.012, 0.014), 9.0, {"grid_step": 1.0}),
        TimingOptions(250, None, (30.0, 40.0), 1.5, {"safety": 0.9}), "braking", False)
    d = full.to_dict()
    assert PlanOptions.from_dict(json.loads(json.dumps(d))) == full
    assert d["action"]["undershoot_rad"] == 0.2 and d["timing"]["torque_limits_nm"] == [30, 40]
    assert d["strategy"]["roll_tolerance_rad"] == 0.3 and d["action"]["d_range_m"] == [0.01,
                                                                                       0.03]
    with pytest.raises(InvalidInputError, match="PlanOptions keys must be among"):
        PlanOptions.from_dict({**d, "speed": 1})


def test_a_plan_written_before_the_records_reads_back_its_choices():
    old = {"strategy_order": "paper", "waypoint_retry": "union", "split_rule": "success",
           "replans": 1, "stop_model": "impulse", "finger_distances": "paper",
           "roll_tolerance_deg": 10.0, "undershoot_deg": 0.0}
    back = PlanOptions.from_settings(old)
    assert back.strategy == StrategyOptions(strategy_order="paper", waypoint_retry="union",
                                            replans=1, roll_tolerance=math.radians(10.0))
    assert back.stop_model is StopModel.IMPULSE and back.action.finger_distances == "paper"


# -- the real planner --------------------------------------------------------------------------


def test_options_record_plans_what_no_arguments_plan(tmp_path):
    """exp1 at the defaults: plan_task(options=PlanOptions()) and plan_task() give the same
    plan (same run, same trajectories bit for bit); write_plan's plan.json holds the options,
    and they read back to the options in effect."""
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.output import write_plan

    plain = plan_task("exp1")
    record = plan_task("exp1", options=PlanOptions())
    assert record.settings == plain.settings and record.strategy == plain.strategy
    assert len(record.segments) == len(plain.segments)
    for a, b in zip(record.segments, plain.segments, strict=True):
        np.testing.assert_array_equal(a.trajectory.q, b.trajectory.q)
        np.testing.assert_array_equal(a.trajectory.t, b.trajectory.t)
    assert [p.d for p in record.pivots] == [p.d for p in plain.pivots]
    robot = shared_robot(plain.scene_data.robot, plain.scene_data.arm)
    write_plan(plain, robot, tmp_path / "p", figures=False)
    written = json.loads((tmp_path / "p" / "plan.json").read_text())["settings"]
    assert written == plain.settings
    assert PlanOptions.from_settings(written) == PlanOptions.from_settings(plain.settings)
    assert PlanOptions.from_settings(written).action.method == "robust"


# -- the command line --------------------------------------------------------------------------


def _args(*flags):
    from jaxpivot.cli.app import build_parser

    return build_parser().parse_args(["plan", "exp1", "--out", "x", *flags])


def test_cli_flags_become_a_plan_options():
    from jaxpivot.cli.plan import plan_options

    assert plan_options(_args()) == PlanOptions()
    got = plan_options(_args("--strategy-order", "paper", "--waypoint-retry", "union",
                             "--split-rule", "eq12", "--replans", "0", "--method", "refine",
                             "--finger-distances", "paper", "--roll-tolerance-deg", "20",
                             "--undershoot-deg", "12", "--stop-model", "braking"))
    assert got == PlanOptions(
        StrategyOptions(strategy_order="paper", waypoint_retry="union", split_rule="eq12",
                        replans=0, roll_tolerance=math.radians(20.0)),
        ActionOptions(method="refine", finger_distances="paper",
                      undershoot=math.radians(12.0)))  # fmt: skip


def test_cli_refuses_an_undershoot_without_braking(tmp_path, capsys):
    from jaxpivot.cli import main

    code = main(["plan", "exp1", "--out", str(tmp_path / "p"), "--undershoot-deg", "5",
                 "--stop-model", "paper"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "ActionOptions.undershoot > 0 needs stop_model='braking'" in err  # the record's check
    assert not (tmp_path / "p").exists()


def test_the_release_familys_braking_and_run_up_are_checked_fields():
    a = ActionOptions(brake_shares=[0.7], run_up=[0.1, 0.05])
    assert a.brake_shares == (1.0, 0.7) and a.run_up == (0.05, 0.1)
    kw = a.solver_keywords()
    assert kw["brake_shares"] == (1.0, 0.7) and kw["run_up"] == (0.05, 0.1)
    assert ActionOptions().brake_shares == (1.0,) and ActionOptions().run_up == ()
    with pytest.raises(InvalidInputError, match="ActionOptions.brake_shares"):
        ActionOptions(brake_shares=(0.0,))
    with pytest.raises(InvalidInputError, match=r"ActionOptions.run_up .* \(0, 0.5\] m"):
        ActionOptions(run_up=(0.7,))
