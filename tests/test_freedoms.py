"""The freedoms the paper left (issue 18 D): the continuous finger distance up to the object's
holding limit, the gripper's finger range in the robot file, and the roll strategy.

References: the holding limit against the swing's own static test (jaxpivot.pivot.dynamics,
omega0 = 0 from rest) at the limit +- epsilon; the continuous release against the paper's five
distances on the same Monte Carlo draws; the rolled plane's field against the closed form
e_x = g_z, e_y = cos(psi) g_x + sin(psi) g_y of the unrolled gripper-frame gravity.
"""

from __future__ import annotations

import math
import types
from pathlib import Path

import numpy as np
import pytest

from jaxpivot.action.holding import (
    band_limit,
    closed_top,
    field_angles,
    finger_range,
    holding_limit,
    loose_share,
)
from jaxpivot.action.noise import NoiseModel
from jaxpivot.action.release import solve_release, success_rates
from jaxpivot.errors import InvalidInputError, NotHeldError, RobotFileError
from jaxpivot.pivot.forcing import Forcing
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams

DELTA = math.radians(2.86)
BAXTER_TOML = Path(__file__).resolve().parents[1] / "robots" / "baxter" / "robot.toml"
GRIPPER = (0.0065, 0.0482)  # Baxter's right hand (robots/baxter/robot.toml)


# -- the holding limit ---------------------------------------------------------------------


@pytest.mark.parametrize("static", [None, 14.0])
def test_holding_limit_is_where_the_static_test_flips(static):
    """At d_lim - eps the swing started from rest at theta never moves (Regime.STATIC); at
    d_lim + eps it does, for fields and angles all around; d_lim is the closed form
    d0 - |G sin(theta + alpha)| / max(sigma_k_static, sigma_k)."""
    from jaxpivot.pivot.dynamics import Regime, swing

    p = ObjectParams.paper().replace(sigma_k_static=static)
    rng = np.random.default_rng(3)
    g_p = rng.uniform(2.0, 9.81, 12)
    alpha, theta = rng.uniform(-math.pi, math.pi, 12), rng.uniform(-math.pi, math.pi, 12)
    lim = holding_limit(p, theta, g_p, alpha)
    k = max(p.sigma_k, static or 0.0)
    torque = p.mass * p.r * g_p * np.abs(np.sin(theta + alpha))
    np.testing.assert_allclose(lim, p.d0 - torque / k, rtol=1e-12)
    keep = lim > 1e-3  # a grip exists
    for eps, held in ((-2e-6, True), (2e-6, False)):
        d = lim[keep] + eps
        r = swing(p, theta[keep], 0.0 * d, d, g_p[keep], alpha[keep])
        assert np.all((np.asarray(r.regime) == int(Regime.STATIC)) == held)


def test_exp1_holding_limit_and_band():
    """exp1's pivot (g_p 9.81, alpha -90 deg): 0 deg is held only below 17.25 mm (README);
    the band limit is the loosest grip that rests anywhere within delta, i.e. at 0 +- delta."""
    p = ObjectParams.paper()
    lim = float(holding_limit(p, 0.0, 9.81, -math.pi / 2))
    assert lim * 1e3 == pytest.approx(17.2486, abs=1e-3)
    band = band_limit(p, 0.0, DELTA, 9.81, -math.pi / 2)
    assert band == pytest.approx(float(holding_limit(p, DELTA, 9.81, -math.pi / 2)), rel=1e-12)
    assert band > lim
    # a band that contains gravity's balance line (theta + alpha = 0) holds at any grip < d0
    assert band_limit(p, math.pi / 2, DELTA, 9.81, -math.pi / 2) == pytest.approx(p.d0)


def test_field_angles_read_a_forcing_tables_gravity():
    f = Forcing.line_brake(9.7, math.radians(-169.0), (0.3, -1.0), 0.0, 0.1, K=8)
    g_p, alpha = field_angles(np.asarray(f.gravity)[0])
    assert g_p == pytest.approx(9.7) and math.degrees(alpha) == pytest.approx(-169.0)


def test_finger_range_errors_name_the_values():
    p = ObjectParams.paper()
    assert finger_range(p, GRIPPER, 0.01725) == (0.0065, 0.01725)
    for bad in ((0.02, 0.01), (math.nan, 0.04), (0.01, 0.01)):
        with pytest.raises(InvalidInputError, match="tightest"):
            finger_range(p, bad, 0.017)
    with pytest.raises(NotHeldError, match="20.00 mm is not below the holding limit 17.25"):
        finger_range(p, (0.02, 0.04), 0.01725)  # a gripper that cannot close past d0 here
    with pytest.raises(NotHeldError, match="holding limit 18.90 mm"):
        finger_range(p, (0.019, 0.04), 0.5)  # beyond d0


# -- the robot file's finger range ---------------------------------------------------------


def _edited(tmp_path, old, new) -> Path:
    text = BAXTER_TOML.read_text()
    assert old in text
    path = tmp_path / "robot.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def test_baxter_finger_range_is_the_urdf_stroke():
    """6.5 mm + 2 q for the finger joint's URDF range q in [0, 20.833] mm (right hand)."""
    from jaxpivot.arm.robot_file import read_robot_file

    arm = read_robot_file(BAXTER_TOML).arm
    assert arm.d_range == pytest.approx((0.0065, 0.0065 + 2 * 0.020833), abs=5e-5)  # 0.1 mm
    assert arm.d_range[0] < arm.d_hold < arm.d_range[1]


@pytest.mark.parametrize("new, match", [
    ('d_range = ["20 mm", "10 mm"]', "tightest distance 0.02 m must lie below the widest"),
    ('d_range = ["10 mm", "10 mm"]', "must lie below the widest"),
    ('d_range = [6.5, 48.2]', r"\[0, 0.5\] m .*is the unit right"),  # mm without the unit
    ('d_range = [nan, 0.04]', "finite"),
    ('d_range = ["6.5 s", "48 mm"]', "is a time"),
    ('d_range = ["6.5 mm"]', "expected 2 values"),
    ('d_range = ["13 mm", "48 mm"]', "d_hold: 12 mm lies outside d_range"),
])
def test_bad_finger_ranges_are_clear_errors(tmp_path, new, match):
    from jaxpivot.arm.robot_file import read_robot_file

    with pytest.raises(RobotFileError, match=match):
        read_robot_file(_edited(tmp_path, 'd_range = ["6.5 mm", "48.2 mm"]', new))


def test_no_finger_range_refuses_the_continuous_choice_but_not_the_paper_set(tmp_path):
    from jaxpivot.task.algorithm1 import _context, _release_choices

    path = _edited(tmp_path, 'd_range = ["6.5 mm", "48.2 mm"]\n', "")
    from jaxpivot.arm.robot import load_robot

    robot = load_robot(path)
    assert robot.d_range is None
    ctx = _context("exp1", robot, None, None, None, None, None, None, 50, None)
    with pytest.raises(InvalidInputError, match="no gripper.d_range"):
        _release_choices(ctx, "continuous")
    _release_choices(ctx, None)  # the scene names none: the paper set for this robot
    assert "d_range" not in ctx.action_options and ctx.finger_distances == "paper"
    _release_choices(ctx, "paper")
    assert "d_range" not in ctx.action_options
    full = _context("exp1", load_robot(BAXTER_TOML), None, None, None, None, None, None, 50,
                    None)  # fmt: skip
    assert "short_weight" not in ctx.action_options  # the paper set: the single shot's choice
    _release_choices(full, None)  # with Baxter's range: continuous, for the single shot
    assert full.finger_distances == "continuous" and "short_weight" not in full.action_options
    assert full.action_options["d_range"] == pytest.approx(GRIPPER, abs=5e-5)
    with pytest.raises(InvalidInputError, match="finger_distances must be one of"):
        _release_choices(ctx, "loose")


# -- the continuous release ----------------------------------------------------------------


def _brake(v, t_brake):
    """exp1's field (vertical plane, g_p 9.81, alpha -90 deg), moving straight down at v m/s
    and braking to rest in t_brake s."""
    return Forcing.line_brake(9.81, -math.pi / 2, (0.0, -v), 0.0, t_brake, K=64)


def _both(f, t_brake):
    p = ObjectParams.paper()
    kw = dict(d_set=PAPER_FINGER_DISTANCES, window=(0.0, t_brake), delta=DELTA,
              noise=NoiseModel.paper())  # fmt: skip
    return (p, solve_release(p, math.radians(6.0), 0.0, f, **kw),
            solve_release(p, math.radians(6.0), 0.0, f, d_range=GRIPPER, **kw))


def test_continuous_release_beats_the_paper_set_where_a_grip_loosens_past_the_limit():
    """exp1's task: of the paper's five only 17.1 mm holds 0 deg, and +-0.5 mm puts 35 % of
    its draws past the 17.25 mm limit, each a miss (the object slides on past the band). The
    continuous choice grips tighter, keeps every draw inside the limit (max_loose = 0) and
    succeeds more often on the same (independent, larger) draws."""
    f = _brake(0.8, 0.1)
    p, paper, cont = _both(f, 0.1)
    assert paper.feasible and paper.d == pytest.approx(0.0171)
    lim = cont.info["holding_limit"]
    assert lim == pytest.approx(float(holding_limit(p, 0.0, 9.81, -math.pi / 2)))
    assert loose_share(0.0171, lim, 0.0005) == pytest.approx(0.35, abs=0.002)
    assert cont.feasible and cont.d < lim - 0.0004 and not cont.info["loose_fallback"]
    assert cont.info["loose"] == pytest.approx(loose_share(cont.d, lim, 0.0005)) == 0.0
    assert cont.d + 0.0005 <= lim
    noise = NoiseModel.paper()
    rates = success_rates(p, math.radians(6.0), 0.0, f, [paper.d, cont.d],
                          [paper.t_release, cont.t_release], DELTA, noise, 2048, 11)
    assert rates[1] >= rates[0] + 0.03
    # the draws past the band limit all miss: with the finger error alone, 17.1 mm succeeds
    # at most 1 - share(past the band)
    only_d = NoiseModel(finger_distance=0.0005)
    r = success_rates(p, math.radians(6.0), 0.0, f, [paper.d], [paper.t_release], DELTA,
                      only_d, 2048, 11)[0]  # fmt: skip
    assert r <= 1 - loose_share(0.0171, band_limit(p, 0.0, DELTA, 9.81, -math.pi / 2),
                                0.0005) + 1e-3  # fmt: skip


def test_chance_constraint_falls_back_when_no_candidate_meets_it():
    """A gentle braking (0.42 m/s in 70 ms) starts the swing only near the limit: no
    candidate keeps its draws inside it, so the likeliest one is taken and flagged."""
    f = _brake(0.42, 0.07)
    p, paper, cont = _both(f, 0.07)
    assert cont.feasible and cont.info["loose_fallback"]
    assert cont.info["loose"] > 0.0
    # still at least as likely as the paper's set on the same draws
    rates = success_rates(p, math.radians(6.0), 0.0, f, [paper.d, cont.d],
                          [paper.t_release, cont.t_release], DELTA, NoiseModel.paper(), 2048, 5)
    assert rates[1] >= rates[0] - 0.02


def test_short_weight_prefers_misses_that_stop_short():
    """Counting a miss that stops short of theta_d (corrected far more often than an
    overshoot) moves the choice towards them: on independent draws the chosen release's
    hit + short rate is at least that of the single-shot choice, its short rate higher, and
    success_probability still reports the hit rate alone."""
    f = _brake(0.8, 0.1)
    p = ObjectParams.paper()
    kw = dict(d_set=PAPER_FINGER_DISTANCES, window=(0.0, 0.1), delta=DELTA,
              noise=NoiseModel.paper(), d_range=GRIPPER)  # fmt: skip
    single = solve_release(p, math.radians(6.0), 0.0, f, **kw)
    full = solve_release(p, math.radians(6.0), 0.0, f, short_weight=1.0, **kw)
    args = (p, math.radians(6.0), 0.0, f, [single.d, full.d],
            [single.t_release, full.t_release], DELTA, NoiseModel.paper(), 4096, 17)
    hit, short = success_rates(*args, short=True)
    assert hit[1] + short[1] >= hit[0] + short[0] - 0.01
    assert short[1] > short[0] + 0.02
    assert full.success_probability == pytest.approx(hit[1], abs=0.06)


def test_the_search_never_opens_the_fingers_so_far_that_a_finger_error_drops_the_object():
    """theta_d = 90 deg on gravity's balance line (alpha = +90 deg: the holding limit there is
    d0), the arm braking from 1.5 m/s: the release's finger distances stop at d0 - 0.5 mm, so
    no draw of the +-0.5 mm error opens the fingers to d0 (a drop), and the choice lands. In a
    field that gives the object no launch only a grip within 0.5 mm of d0 lands 90 deg from
    80 deg (gravity alone, from rest): that release is refused, not planned with its drops."""
    p = ObjectParams.paper()
    noise = NoiseModel.paper()
    assert closed_top(p, 0.0005) == pytest.approx(p.d0 - 0.0005, abs=2e-6)
    kw = dict(d_set=PAPER_FINGER_DISTANCES, window=(0.0, 0.2), delta=DELTA, noise=noise,
              d_range=GRIPPER)  # fmt: skip
    f = Forcing.line_brake(6.94, math.pi / 2, (-1.5, 0.0), 0.0, 0.2, K=64)
    act = solve_release(p, math.radians(80.0), math.radians(90.0), f, **kw)
    assert act.feasible and act.d + noise.finger_distance < p.d0
    assert act.info["d_range"][1] <= closed_top(p, noise.finger_distance)
    still = Forcing.line_brake(6.94, math.pi / 2, (0.0, 0.3), 0.0, 0.1, K=64)
    act = solve_release(p, math.radians(70.0), math.radians(90.0), still,
                        **{**kw, "window": (0.0, 0.1)})  # fmt: skip
    assert not act.feasible and act.d + noise.finger_distance < p.d0
    assert "no release" in act.reason
    # without noise nothing is drawn, and the loosest grips may be used
    free = solve_release(p, math.radians(70.0), math.radians(90.0), still,
                         **{**kw, "window": (0.0, 0.1), "noise": None})  # fmt: skip
    assert free.feasible and free.d > closed_top(p, noise.finger_distance)


def test_loose_share_matches_the_draws():
    from jaxpivot.action._release_mc import _draws

    e = _draws(NoiseModel.paper(), 20000, 2)["d"]
    for d in (0.0167, 0.0171, 0.0176):
        assert np.mean(d + e > 0.01725) == pytest.approx(loose_share(d, 0.01725, 0.0005),
                                                          abs=2e-3)  # fmt: skip
    assert loose_share(0.0171, 0.01725, 0.0) == 0.0 and loose_share(0.0173, 0.01725, 0.0) == 1


def test_bad_release_options():
    f = _brake(0.8, 0.1)
    p = ObjectParams.paper()
    kw = dict(d_set=PAPER_FINGER_DISTANCES, window=(0.0, 0.1), delta=DELTA)
    with pytest.raises(InvalidInputError, match="max_loose"):
        solve_release(p, 0.1, 0.0, f, d_range=GRIPPER, max_loose=1.5, **kw)
    with pytest.raises(InvalidInputError, match="short_weight"):
        solve_release(p, 0.1, 0.0, f, short_weight=-0.1, **kw)
    with pytest.raises(InvalidInputError, match="n_d"):
        solve_release(p, 0.1, 0.0, f, d_range=GRIPPER, n_d=1, **kw)
    with pytest.raises(NotHeldError, match="tightest grip 19.00 mm"):
        solve_release(p, 0.1, 0.0, f, d_range=(0.019, 0.04), **kw)


def test_continuous_correction_distances_crowd_below_the_band_limit():
    from jaxpivot.sim.correction import continuous_distances

    p = ObjectParams.paper()
    d = np.array(continuous_distances(p, GRIPPER, 0.0, DELTA, 9.81, -math.pi / 2))
    assert d[0] == pytest.approx(band_limit(p, 0.0, DELTA, 9.81, -math.pi / 2))
    assert d[-1] == pytest.approx(0.0065) and np.all(np.diff(d) < 0)
    assert np.all(np.diff(np.diff(d)) < 0)  # spacing grows away from the limit


# -- the roll strategy ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def robot():
    from jaxpivot.arm.robot import load_robot

    return load_robot(BAXTER_TOML)


def _closed_form(robot, q, psi):
    """(g_p, alpha) of the plane rolled by psi from the gripper-frame gravity at q."""
    g = robot.gripper_pose(q)[:3, :3].T @ robot.gravity
    ex, ey = g[2], math.cos(psi) * g[0] + math.sin(psi) * g[1]
    return math.hypot(ex, ey), math.atan2(ey, -ex)


@pytest.mark.parametrize("psi_deg", [30.0, -45.0, 60.0])
def test_rolled_pose_turns_the_plane_as_the_closed_form_says(robot, psi_deg):
    """Fingers horizontal (approach = world x), plane vertical: a roll psi tilts the plane,
    g_p = 9.81 cos psi, alpha stays -90 deg; the pivot point does not move."""
    from jaxpivot.task.roll import rolled_pose

    R = np.column_stack([[0.0, 0, 1], [0, -1.0, 0], [1.0, 0, 0]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [0.75, -0.45, 0.2]
    q = robot.ik(T)
    psi = math.radians(psi_deg)
    q2 = robot.ik(rolled_pose(robot, q, psi), q_seed=q)
    g_p, alpha = robot.gravity_in_plane(q2)
    assert g_p == pytest.approx(9.81 * math.cos(psi), abs=1e-3)
    assert math.degrees(alpha) == pytest.approx(-90.0, abs=0.05)
    assert (g_p, alpha) == pytest.approx(_closed_form(robot, q, psi), abs=1e-3)
    np.testing.assert_allclose(robot.plane_frame(q2)[:3, 3], robot.plane_frame(q)[:3, 3],
                               atol=1e-4)  # fmt: skip


class _RollScript:
    """Stands in for path planning and Algorithm 2: a path is its goal joint vector; the
    pivot's success estimate is larger the smaller alpha's distance to ``best_alpha``."""

    def __init__(self, robot, best_alpha):
        self.robot, self.best_alpha, self.goals = robot, best_alpha, []

    def plan(self, ctx, q_a, q_b, theta, *, waypoints=(), **kw):
        return np.asarray(q_b, float)

    def pivot(self, ctx, path, theta0, t_start, segment=0):
        g_p, alpha = self.robot.gravity_in_plane(path)
        self.goals.append(path)
        p = 1.0 - abs(alpha - self.best_alpha)
        piv = types.SimpleNamespace(action=types.SimpleNamespace(success_probability=p),
                                    g_p=g_p, alpha=alpha, q=path)  # fmt: skip
        return ["segment"], [piv]

    def split(self, ctx, path, qf):
        from jaxpivot.task._context import CandidateFailed

        raise CandidateFailed("no split in this script")


def test_roll_strategy_is_taken_where_it_is_likelier(scripted_planner, robot):
    """exp2's goal (approach not vertical: g_p 9.70, alpha -169 deg) with a 20 deg roll
    tolerance; the scripted estimate prefers the alpha of the goal rolled by -20 deg: that plan
    is kept, its attempt is "used", the others "not_better", and its pivot's g_p, alpha are
    the closed form's for that roll."""
    from jaxpivot.task.algorithm1 import _context, _task_ends, plan_task
    from jaxpivot.task.roll import ROLL_FRACTIONS

    qf = _task_ends(_context("exp2", robot, None, None, None, None, None, None, 50, None)).qf
    psi = math.radians(-20.0)
    want = _closed_form(robot, qf, psi)
    s = scripted_planner(_RollScript(robot, want[1]))
    plan = plan_task("exp2", robot=robot, roll_tolerance=math.radians(20.0), allow_split=False,
                     stop_model="paper")  # fmt: skip
    rolls = [(a.base, a.status) for a in plan.attempts if a.strategy == "roll"]
    assert len(rolls) == len(ROLL_FRACTIONS)
    assert ("roll -20.0 deg", "used") in rolls
    assert sum(st == "used" for _, st in rolls) == 1
    piv = plan.pivots[-1]
    assert (piv.g_p, piv.alpha) == pytest.approx(want, abs=2e-3)
    assert abs(piv.alpha - _closed_form(robot, qf, 0.0)[1]) > math.radians(1.0)  # it changed
    assert plan.settings["roll_tolerance_deg"] == pytest.approx(20.0)
    assert any(a.base.startswith("roll -20.0 deg: ") for a in plan.attempts)
    assert len(s.goals) >= 1 + len(ROLL_FRACTIONS)


def test_roll_tolerance_zero_plans_no_roll_and_bad_values_are_refused(scripted_planner, robot):
    from jaxpivot.task.algorithm1 import plan_task

    s = scripted_planner(_RollScript(robot, 0.0))
    plan = plan_task("exp2", robot=robot, allow_split=False, stop_model="paper")
    assert not [a for a in plan.attempts if a.strategy == "roll"] and len(s.goals) >= 1
    for bad in (-0.1, 2.0, math.nan, True):
        with pytest.raises(InvalidInputError, match="roll_tolerance"):
            plan_task("exp2", robot=robot, roll_tolerance=bad)


# -- the CLI options -----------------------------------------------------------------------


@pytest.mark.parametrize("extra", [["--finger-distances", "loose"],
                                   ["--roll-tolerance-deg", "95"],
                                   ["--roll-tolerance-deg", "-1"],
                                   ["--roll-tolerance-deg", "nan"]])
def test_plan_cli_refuses_bad_freedom_options(tmp_path, extra, capsys):
    """Exit status 2 with a message naming the option, before any planning."""
    from jaxpivot.cli import main

    assert main(["plan", "exp1", "--out", str(tmp_path / "p"), *extra]) == 2
    err = capsys.readouterr().err
    assert "finger-distances" in err or "roll-tolerance-deg" in err


# -- the scene keys ------------------------------------------------------------------------

EXP1 = Path(__file__).resolve().parents[1] / "robots" / "baxter" / "scenes" / "exp1.toml"


@pytest.mark.parametrize("line, value", [('finger_distances = "paper"', "paper"),
                                         ('finger_distances = "continuous"', "continuous"),
                                         ("roll_tolerance_deg = 12.5", 12.5)])
def test_scene_freedom_keys(tmp_path, line, value):
    from jaxpivot.task.scene import load_scene

    path = tmp_path / "exp1.toml"
    path.write_text(EXP1.read_text().replace("[integration]\n", f"[integration]\n{line}\n", 1))
    integ = load_scene(path).integration
    if "roll" in line:
        assert integ.roll_tolerance == pytest.approx(math.radians(value))
    else:
        assert integ.finger_distances == value
    assert load_scene(EXP1).integration.finger_distances is None  # not given: the robot's


@pytest.mark.parametrize("line, words", [('finger_distances = "loose"', "finger_distances"),
                                         ("roll_tolerance_deg = -5", "roll_tolerance_deg"),
                                         ("roll_tolerance_deg = 120", "roll_tolerance_deg")])
def test_bad_scene_freedom_keys(tmp_path, line, words):
    from jaxpivot.errors import SceneFileError
    from jaxpivot.task.scene import load_scene

    path = tmp_path / "exp1.toml"
    path.write_text(EXP1.read_text().replace("[integration]\n", f"[integration]\n{line}\n", 1))
    with pytest.raises(SceneFileError, match=words):
        load_scene(path)


def test_correction_finger_set_follows_the_plan_and_falls_back_without_a_range():
    """The plan's continuous choice gives the continuous correction distances with a robot
    range, d_set without one (ideal lines); asked for explicitly without a range: an error."""
    from jaxpivot.sim.correction import continuous_distances, finger_set

    def _finger_set(plan, piv, robot, params, d_set, delta, choice, d_range):
        return finger_set(plan, robot, params, d_set, delta, piv.theta_d, piv.g_p, piv.alpha,
                          choice=choice, d_range=d_range)

    p = ObjectParams.paper()
    piv = types.SimpleNamespace(theta_d=0.0, g_p=9.81, alpha=-math.pi / 2)
    plan = types.SimpleNamespace(settings={"finger_distances": "continuous"})
    rb = types.SimpleNamespace(d_range=GRIPPER)
    got = _finger_set(plan, piv, rb, p, PAPER_FINGER_DISTANCES, DELTA, None, None)
    assert got == continuous_distances(p, GRIPPER, 0.0, DELTA, 9.81, -math.pi / 2)
    assert _finger_set(plan, piv, None, p, PAPER_FINGER_DISTANCES, DELTA, None,
                       None) == PAPER_FINGER_DISTANCES  # fmt: skip
    with pytest.raises(InvalidInputError, match="finger range"):
        _finger_set(plan, piv, None, p, PAPER_FINGER_DISTANCES, DELTA, "continuous", None)
    old = types.SimpleNamespace(settings={})  # a plan from before the choice: the paper set
    assert _finger_set(old, piv, rb, p, PAPER_FINGER_DISTANCES, DELTA, None,
                       None) == PAPER_FINGER_DISTANCES  # fmt: skip
