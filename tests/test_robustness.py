"""A plan's robustness (jaxpivot.study.robustness, issue 28 part 7): success against the finger
error's half-width, and the release alternatives' success map with the plan's choice on it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from plans import default_plan

from jaxpivot.action.noise import NoiseModel
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.dynamics import Regime
from jaxpivot.sim.execution import simulate
from jaxpivot.study.robustness import finger_error_curve, release_map
from jaxpivot.study.robustness_plots import plot_finger_error_curves, plot_release_map

MM = 1e-3


@pytest.fixture(scope="module")
def plan():
    """exp1, the cheapest of the three scenes to plan (direct, braking stop model)."""
    return default_plan("exp1")


@pytest.fixture(scope="module")
def bare():
    """The finger error alone (every other error off), 0 to 1 mm, on exp1's line release
    (its grip 2 mm inside d0: the default flick's, 4.6 mm inside, lands every draw of this
    curve, error-free as at 1 mm)."""
    from plans import line_plan

    return finger_error_curve(line_plan("exp1"), (0.0, 0.25 * MM, 0.5 * MM, 0.75 * MM, 1.0 * MM),
                              noise=NoiseModel.none(), n=400, seed=2, full=False)  # fmt: skip


@pytest.fixture(scope="module")
def small_map(plan):
    return release_map(plan, n_d=4, n_times=5)


def _lands(plan) -> bool:
    piv = plan.pivots[-1]
    return abs(piv.theta_f - piv.theta_d) <= plan.delta


def test_without_any_error_the_curve_lands_as_the_nominal_plan(plan, bare):
    # the plans aim within delta / 4 of theta_d: every error-free execution lands
    assert _lands(plan)
    assert bare.single[0] == pytest.approx(1.0, abs=1e-12)
    flick = finger_error_curve(plan, (0.0, 1.0 * MM), noise=NoiseModel.none(), n=100, seed=2,
                               full=False)  # fmt: skip
    assert flick.single[0] == pytest.approx(1.0, abs=1e-12)
    # the same plan asked for an angle 3 delta away: its nominal rest angle misses, every time
    piv = plan.pivots[-1]
    off = dataclasses.replace(plan, pivots=(dataclasses.replace(
        piv, theta_d=piv.theta_d + 3 * plan.delta),))  # fmt: skip
    assert not _lands(off)
    miss = finger_error_curve(off, (0.0,), noise=NoiseModel.none(), n=50, full=False)
    assert miss.single[0] == pytest.approx(0.0, abs=1e-12)


def test_success_does_not_rise_with_the_finger_error(bare):
    # the same draws at every width: a wider error can only move more of them out of the band
    se = bare.single_se
    for k in range(len(bare.single) - 1):
        bound = 2 * math.hypot(se[k], se[k + 1]) + 1e-12
        assert bare.single[k + 1] <= bare.single[k] + bound, bare.single
    assert bare.single[-1] < bare.single[0] - 0.1  # and the finger error does matter there
    assert bare.full is None and bare.full_half_widths is None
    assert bare.to_dict()["half_width_mm"][-1] == pytest.approx(1.0)


def test_the_paper_width_gives_what_simulate_gives_at_its_defaults(plan):
    # (one re-pivot at most and a few draws: each perceived-angle bin plans a re-pivot motion)
    c = finger_error_curve(plan, (0.0,), full_half_widths=(0.5 * MM,), n=30, seed=3,
                           max_repivots=1)  # fmt: skip
    assert c.half_widths * 1e3 == pytest.approx([0.0, 0.5])
    assert c.full_half_widths * 1e3 == pytest.approx([0.5]) and c.full.shape == (1,)
    r = simulate(plan, n=30, seed=3, scene=plan.scene_data, corrective=True, max_repivots=1)
    # the same tolerance as simulate's default, the scene's (2.86 deg, not the paper's 0.05
    # rad: a draw between the two counted on one side only)
    assert c.delta == r.delta == plan.scene_data.integration.delta
    single, full = c.at(0.5 * MM)
    assert single == pytest.approx(r.first_success_rate, abs=1e-12)
    assert full == pytest.approx(r.success_rate, abs=1e-12)
    assert c.at(0.0)[1] is None  # no full strategy simulated there
    with pytest.raises(InvalidInputError, match="not one of the curve's"):
        c.at(0.3 * MM)


def test_the_map_holds_the_plans_release_and_the_solvers_estimate(plan, small_map):
    m, piv = small_map, plan.pivots[0]
    assert m.success.shape == m.theta_f.shape == (m.d.size, m.t_release.size)
    assert m.chosen.d == pytest.approx(piv.d, abs=1e-12)
    assert m.chosen.t_release == pytest.approx(piv.stop.t_release, abs=1e-12)
    # the release solver's own Monte Carlo on the plan's table: its estimate, reproduced
    assert m.chosen.success == pytest.approx(piv.action.success_probability, abs=1e-12)
    i, j = int(np.searchsorted(m.d, piv.d)), int(np.searchsorted(m.t_release, piv.stop.t_release))
    assert m.theta_f[i, j] == pytest.approx(piv.theta_f, abs=1e-9)
    # the speed axis is the pivot point's speed at the release (5 ms samples, interpolated)
    assert m.chosen.speed == pytest.approx(float(np.linalg.norm(piv.stop.v_release)), rel=0.01)
    bi, bj = np.unravel_index(int(np.argmax(m.success)), m.success.shape)
    assert (m.best.d, m.best.t_release) == (m.d[bi], m.t_release[bj])
    assert m.best.success == pytest.approx(float(m.success.max()), abs=1e-12)
    assert m.best.success >= m.chosen.success
    assert m.speed_share == pytest.approx(piv.action.info["speed_share"])


def test_the_figures_are_written(tmp_path, bare, small_map):
    for path in (plot_finger_error_curves([bare], tmp_path / "curve.png"),
                 plot_release_map(small_map, tmp_path / "map.png")):  # fmt: skip
        data = path.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, path


@pytest.mark.parametrize("widths", [(-0.1 * MM,), (0.0, math.nan), (), "wide"])
def test_a_bad_half_width_is_refused(plan, widths):
    with pytest.raises(InvalidInputError, match="half_widths must be"):
        finger_error_curve(plan, widths, n=10, full=False)
    with pytest.raises(InvalidInputError, match="half_widths must be"):
        finger_error_curve(plan, (0.0,), full_half_widths=widths, n=10)


def test_a_bad_sample_count_is_refused_before_any_work(plan):
    with pytest.raises(InvalidInputError, match="n must be an integer >= 1"):
        finger_error_curve(plan, (0.0,), n=0)


def test_a_map_without_a_braking_table_is_refused(plan):
    with pytest.raises(InvalidInputError, match="pivot must be an index"):
        release_map(plan, pivot=1)
    piv = plan.pivots[0]
    bare_plan = dataclasses.replace(plan, pivots=(dataclasses.replace(
        piv, stop=dataclasses.replace(piv.stop, forcing=None)),))  # fmt: skip
    with pytest.raises(InvalidInputError, match="no forcing table"):
        release_map(bare_plan)
    with pytest.raises(InvalidInputError, match="n_d must be"):
        release_map(plan, n_d=1)


def test_a_finger_error_past_d0_drops_the_object_instead_of_failing(plan):
    # a finger error wider than d0 - d* opens the fingers past d0 in some runs (exp3: from
    # 0.55 mm on, within the curve's 1 mm). Those
    # runs drop the object (a miss, NaN) and the others are simulated as usual.
    piv, d0 = plan.pivots[0], float(np.min(np.asarray(plan.scene_data.object.params.d0)))
    wide = (d0 - piv.d) + 0.5 * MM
    r = simulate(plan, NoiseModel.none().replace(finger_distance=wide), n=200, seed=4,
                 scene=plan.scene_data)  # fmt: skip
    past = r.record["d"] >= d0
    assert 0 < past.sum() < 200
    assert np.all(np.isnan(r.theta_f[past])) and np.all(np.isfinite(r.theta_f[~past]))
    assert np.all(r.record["regime"][past] == Regime.NOT_HELD)
    assert r.success_rate <= 1.0 - past.mean() + 1e-12


def test_a_repivot_whose_fingers_all_open_past_d0_drops_every_object():
    from jaxpivot.pivot.forcing import Forcing
    from jaxpivot.pivot.params import ObjectParams
    from jaxpivot.sim.braking_correction import execute_release

    p = ObjectParams.paper()
    d0 = float(np.min(np.asarray(p.d0)))
    f = Forcing.line_brake(9.81, -math.pi / 2, (0.0, -1.2), 0.0, 0.1, K=64)
    e = NoiseModel.none().sample(3, np.random.default_rng(0))
    e = dataclasses.replace(e, d=np.array([0.2, 0.3, 0.4]) * MM)  # every lane past d0
    theta, regime = execute_release(p, np.full(3, 0.3), np.full(3, d0 - 0.1 * MM), f,
                                    np.full(3, 0.05), e)  # fmt: skip
    assert np.all(np.isnan(theta)) and np.all(regime == -1)
