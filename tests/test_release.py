"""The release action of the stop model (jaxpivot.action.release): when and how far to open
the fingers during a braking, nominal and robust, checked against direct stop-model rollouts."""

import math

import numpy as np
import pytest

from jaxpivot.action.noise import NoiseModel
from jaxpivot.action.release import release_rest_angles, scaled_time, solve_release
from jaxpivot.errors import InvalidInputError, NotHeldError
from jaxpivot.pivot.forcing import Forcing
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams
from jaxpivot.pivot.stop import stop_swing

DELTA = math.radians(2.86)
THETA0 = 0.3


@pytest.fixture(scope="module")
def case():
    """A braking of 0.1 s from 1.2 m/s in a vertical plane (exp. 1's gravity), 64 samples."""
    p = ObjectParams.paper()
    f = Forcing.line_brake(9.81, -math.pi / 2, (0.0, -1.2), 0.0, 0.1, K=64)
    return p, f


def _solve(case, theta_d=0.0, **kw):
    p, f = case
    return solve_release(p, THETA0, theta_d, f, d_set=PAPER_FINGER_DISTANCES, window=(0.0, 0.1),
                         delta=DELTA, **kw)


def test_nominal_release_lands_and_reports_its_window(case):
    p, f = case
    a = _solve(case)
    assert a.feasible and a.method == "release" and a.reason == ""
    lo, hi = a.interval
    assert 0.0 <= lo < a.t_release < hi <= 0.1
    th = release_rest_angles(p, THETA0, a.d, f, [a.t_release, lo, hi])
    assert th[0] == pytest.approx(a.theta_f, abs=1e-12)
    assert abs(a.theta_f) < 1e-6  # the secant steps land on theta_d itself
    # each end of the window is where |theta_f - theta_d| reaches delta (or the window's end)
    for t_end, th_end in ((lo, th[1]), (hi, th[2])):
        assert t_end in (0.0, 0.1) or abs(th_end) == pytest.approx(DELTA, rel=0.1)
    assert a.margin == pytest.approx(min(a.t_release - lo, hi - a.t_release))
    # a later release leaves less of the braking to push the object: theta_f grows with t here
    assert a.sensitivity > 0


def test_unreachable_angle_is_infeasible_with_the_nearest_release(case):
    p, f = case
    a = _solve(case, theta_d=1.2)
    assert not a.feasible and "no release" in a.reason and "nearest" in a.reason
    grid = np.linspace(0.0, 0.1, 64)
    th = release_rest_angles(p, THETA0, np.asarray(PAPER_FINGER_DISTANCES)[:, None], f, grid)
    assert a.theta_f == pytest.approx(th.flat[np.argmin(np.abs(th - 1.2))], abs=1e-12)


def test_robust_probability_agrees_with_an_independent_monte_carlo(case):
    p, f = case
    noise = NoiseModel.paper()
    a = _solve(case, noise=noise, n_samples=64)
    assert 0.0 < a.success_probability < 1.0
    e = noise.sample(4000, np.random.default_rng(5))
    k = 1.0 + e.speed
    t = np.maximum(scaled_time(f, a.t_release, k) + e.release_time, 0.0)
    res = stop_swing(p, THETA0 - e.theta0, a.d + e.d, f, t, speed_scale=k, turn=e.direction)
    rate = float(np.mean(np.abs(np.asarray(res.theta_f)) <= DELTA))
    sigma = math.sqrt(rate * (1 - rate) / 64)  # the 64-draw estimate's spread dominates
    assert abs(a.success_probability - rate) < 4 * sigma + 0.02


def test_draws_that_loosen_the_grip_past_d0_are_drops_not_errors(case):
    # a candidate 0.2 mm inside d0 with the paper's +-0.5 mm finger error: a share of the draws
    # opens the fingers past d0, where nothing holds the object; they count as misses
    from jaxpivot.action._release_mc import _draws, success_rates

    p, f = case
    noise = NoiseModel.paper()
    d = float(p.d0) - 2e-4
    n = 200
    loose = (d + _draws(noise, n, 3)["d"]) >= float(p.d0)
    assert 0.1 < loose.mean() < 0.5
    rate = success_rates(p, THETA0, 0.0, f, [d], [0.05], DELTA, noise, n, 3)
    assert rate.shape == (1,) and rate[0] <= 1.0 - loose.mean() + 1e-12


def test_scaled_time_is_the_planned_point_of_a_faster_arm(case):
    _, f = case
    assert scaled_time(f, 0.05, 2.0) == pytest.approx(0.025)
    assert scaled_time(f, 0.0, 1.7) == pytest.approx(0.0)


@pytest.mark.parametrize("kw,err,words", [
    ({"window": (0.05, 0.2)}, InvalidInputError, "release window"),
    ({"d_set": [0.019]}, NotHeldError, "d0"),
    ({"d_set": []}, InvalidInputError, "d_set"),
    ({"delta": 0.0}, InvalidInputError, "delta"),
    ({"theta0": float("nan")}, InvalidInputError, "theta0"),
    # budgets and seeds: a typo is refused, not a hang, an out-of-memory crash or numpy's error
    ({"n_samples": 10**12}, InvalidInputError, r"n_samples must be an integer in \[1, 1000000\]"),
    ({"n_samples": 0}, InvalidInputError, "n_samples"),
    ({"n_times": 1}, InvalidInputError, r"n_times must be an integer in \[2, 4096\], got 1"),
    ({"n_times": 2.5}, InvalidInputError, "got 2.5"),
    ({"n_candidates": 0}, InvalidInputError, r"n_candidates must be an integer in \[1, 256\]"),
    ({"n_d": 10**6}, InvalidInputError, r"n_d must be an integer in \[2, 1000\]"),
    ({"seed": -1}, InvalidInputError, "seed must be an integer >= 0, got -1"),
    ({"seed": "a"}, InvalidInputError, "seed must be an integer"),
    ({"refine": "no"}, InvalidInputError, "refine must be True or False"),
    ({"noise": "paper"}, InvalidInputError, "noise must be a NoiseModel or None"),
])
def test_bad_inputs_fail_clearly(case, kw, err, words, monkeypatch):
    p, f = case
    args = {"d_set": PAPER_FINGER_DISTANCES, "window": (0.0, 0.1), "delta": DELTA,
            "theta0": THETA0}
    args.update(kw)
    theta0 = args.pop("theta0")
    import jaxpivot.action.release as release

    def no_rollouts(*a, **k):
        raise AssertionError("the stop model ran before the inputs were checked")

    monkeypatch.setattr(release, "release_rest_angles", no_rollouts)
    with pytest.raises(err, match=words):
        solve_release(p, theta0, 0.0, f, **args)


def test_a_candidates_screen_rate_does_not_depend_on_its_batch(case):
    # the second screen of the continuous search scores only the fine grid's new candidates
    # and keeps the first screen's rates: that holds because every call uses the same draws
    from jaxpivot.action._release_mc import screen_rates

    p, f = case
    c1 = {"d": 0.0165, "t": 0.03}
    c2 = {"d": 0.0171, "t": 0.06}
    args = (p, THETA0, 0.0, f, DELTA, NoiseModel.paper())
    alone = screen_rates(*args, [c1], 7, 0.0)
    both = screen_rates(*args, [c2, c1], 7, 0.0)
    assert 0.0 < alone[0] < 1.0
    assert both[1] == pytest.approx(alone[0], abs=1e-12)


def test_the_screen_only_release_ranks_tables_as_the_full_solve_does():
    """refine=False (the braking family's screen): no refinement and no final Monte Carlo, so
    fewer rollouts; its estimate is the chosen candidate's screen hit rate at the grid's
    crossing time; and on brakings whose full solves differ clearly it ranks them alike
    (exp1's field, 6 deg to 0 deg, the continuous finger distance)."""
    from jaxpivot.action._release_mc import SCREEN_DRAWS, success_rates

    p, noise, theta0 = ObjectParams.paper(), NoiseModel.paper(), math.radians(6.0)
    kw = dict(d_set=PAPER_FINGER_DISTANCES, window=(0.0, 0.1), delta=DELTA, noise=noise,
              d_range=(0.0065, 0.0482), n_d=16, n_times=32, n_samples=64, n_candidates=4)
    tables = [Forcing.line_brake(9.81, -math.pi / 2, (0.0, -v), 0.0, 0.1, K=64)
              for v in (0.5, 1.2)]  # fmt: skip
    full = [solve_release(p, theta0, 0.0, f, **kw) for f in tables]
    quick = [solve_release(p, theta0, 0.0, f, refine=False, **kw) for f in tables]
    for f, a, b in zip(tables, full, quick, strict=True):
        assert b.feasible and b.info["refined"] is False and "refined" not in a.info
        assert b.rollouts < a.rollouts
        rate = success_rates(p, theta0, 0.0, f, [b.d], [b.t_release], DELTA, noise,
                             SCREEN_DRAWS, 0)  # fmt: skip
        assert b.success_probability == pytest.approx(float(rate[0]), abs=1e-12)
        assert abs(b.theta_f) <= DELTA
    gap = full[1].success_probability - full[0].success_probability
    assert gap > 0.15  # the faster braking lands clearly more often ...
    assert quick[1].success_probability - quick[0].success_probability > 0.15  # ... screened
