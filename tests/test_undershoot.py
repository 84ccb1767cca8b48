"""A release that aims short of theta_d (``undershoot``, issue 18 D): the full strategy's first
shot where landings spread past gravity's balance point.

The case is exp3's pivot (its object, g_p 9.79 m/s^2, alpha -77.3 deg, theta0 70 -> theta_d
90 deg, gravity's balance point at 77.3 deg, so theta_d lies 12.7 deg past it and an
overshoot that loosens the grip falls on to the far side), braked from 1.6 m/s along r_perp
in 0.1 s. References: the candidates' aims in closed form, and the score hit + w * short
re-estimated on independent draws (4096, another seed) for the choices with and without it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxpivot.action.noise import NoiseModel
from jaxpivot.action.release import _aims, solve_release, success_rates
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.forcing import Forcing
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams

DELTA = math.radians(2.86)
TH0, THD = math.radians(70.0), math.radians(90.0)
EXP3 = ObjectParams(inertia=5.7248e-05, mass=0.024, r=0.084, d0=0.0189, mu=0.00568,
                    sigma_k=11.976)  # exp3's object (robots/baxter/scenes/exp3.toml)
KW = dict(d_set=PAPER_FINGER_DISTANCES, window=(0.0, 0.1), delta=DELTA,
          noise=NoiseModel.paper(), d_range=(0.0065, 0.0482), short_weight=0.9)


@pytest.fixture(scope="module")
def table():
    v = 1.6 * np.array([-math.sin(TH0), math.cos(TH0)])  # along r_perp(theta0)
    return Forcing.line_brake(9.79, math.radians(-77.3), v, 0.0, 0.1, K=64)


def _score(f, act, seed=99, n=4096):
    hit, short = success_rates(EXP3, TH0, THD, f, [act.d], [act.t_release], DELTA,
                               NoiseModel.paper(), n, seed, short=True)  # fmt: skip
    return float(hit[0] + 0.9 * short[0]), float(hit[0])


def test_aims_are_multiples_of_delta_toward_theta0():
    u = math.radians(12.0)
    got = np.array(_aims(TH0, THD, DELTA, u, NoiseModel.paper()))
    want = np.array([(k * DELTA, -k * DELTA) for k in range(5)])  # 4 * 2.86 <= 12 < 5 * 2.86
    assert got.shape == want.shape and np.allclose(got, want, rtol=0, atol=1e-12)
    assert [s for _, s in _aims(THD, TH0, DELTA, u, NoiseModel.paper())] == pytest.approx(
        [k * DELTA for k in range(5)])  # theta_d below theta0: short is above theta_d
    assert _aims(TH0, THD, DELTA, 0.0, NoiseModel.paper()) == ((0.0, 0.0),)
    assert _aims(TH0, THD, DELTA, u, None) == ((0.0, 0.0),)  # nothing to weigh it by
    assert _aims(TH0, THD, DELTA, 0.9 * DELTA, NoiseModel.paper()) == ((0.0, 0.0),)


def test_an_aim_short_scores_higher_where_an_aim_at_theta_d_overshoots(table):
    """At theta_d every release loosens the grip past the holding limit for some draws (the
    chance constraint falls back); aimed short, a tighter grip keeps every draw inside it and
    the full strategy's score rises on independent draws, while the single shot's falls."""
    at = solve_release(EXP3, TH0, THD, table, **KW)
    short = solve_release(EXP3, TH0, THD, table, undershoot=math.radians(12.0), **KW)
    assert at.feasible and "aim" not in at.info and at.info["loose_fallback"]
    assert short.feasible and not short.info["loose_fallback"] and short.info["loose"] == 0.0
    k = short.info["undershoot"] / DELTA
    assert k == pytest.approx(round(k)) and 1 <= round(k) <= 4
    assert short.info["aim"] == pytest.approx(THD - short.info["undershoot"])
    assert abs(short.theta_f - short.info["aim"]) <= DELTA
    assert abs(short.theta_f - THD) > DELTA  # a planned miss, short of theta_d
    s_at, hit_at = _score(table, at)
    s_short, hit_short = _score(table, short)
    assert s_short >= s_at + 0.05
    assert hit_short < hit_at  # the single shot pays for it
    assert short.success_probability == pytest.approx(hit_short, abs=0.06)  # P(hit), theta_d


def test_zero_undershoot_and_no_noise_aim_at_theta_d(table):
    base = solve_release(EXP3, TH0, THD, table, **KW)
    zero = solve_release(EXP3, TH0, THD, table, undershoot=0.0, **KW)
    assert (zero.d, zero.t_release, zero.theta_f) == (base.d, base.t_release, base.theta_f)
    quiet = {**KW, "noise": None}
    a = solve_release(EXP3, TH0, THD, table, **quiet)
    b = solve_release(EXP3, TH0, THD, table, undershoot=math.radians(12.0), **quiet)
    assert (a.d, a.t_release) == (b.d, b.t_release) and "aim" not in b.info


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.pi, math.inf])
def test_bad_undershoot_is_refused(table, bad):
    with pytest.raises(InvalidInputError, match="undershoot must lie in"):
        solve_release(EXP3, TH0, THD, table, undershoot=bad, **KW)


@pytest.mark.parametrize("kw, match", [({"undershoot": -0.1}, "undershoot must lie"),
                                       ({"undershoot": True}, "undershoot must lie"),
                                       ({"undershoot": 0.1, "stop_model": "paper"},
                                        "needs stop_model='braking'")])
def test_plan_task_refuses_a_bad_undershoot_before_planning(kw, match):
    from jaxpivot.task.algorithm1 import plan_task

    with pytest.raises(InvalidInputError, match=match):
        plan_task("exp1", **kw)


@pytest.mark.parametrize("value", ["95", "-1", "nan"])
def test_plan_cli_refuses_a_bad_undershoot(tmp_path, capsys, value):
    from jaxpivot.cli import main

    assert main(["plan", "exp1", "--out", str(tmp_path / "p"), "--undershoot-deg", value]) == 2
    assert "undershoot-deg" in capsys.readouterr().err
