"""On-line estimation between path segments: updates, uncertainty, D-optimal proposals."""

from __future__ import annotations

import numpy as np
import pytest

from jaxpivot.errors import InvalidInputError
from jaxpivot.fit.online import OnlineEstimator, Proposal
from jaxpivot.pivot.dynamics import rest_angle
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams

TRUE = ObjectParams.paper()
WRONG = TRUE.replace(mu=TRUE.mu * 1.6, sigma_k=TRUE.sigma_k * 0.6)
TASK = (0.1, 8.0, 0.0179, 0.7 * 9.81, np.deg2rad(-120.0))  # a fixed pivot the planner wants
N_TRIALS, SEEDS = 8, 8
NOISE = np.deg2rad(2.0)


def run(seed: int, active: bool):
    """8 pivots at random poses; the estimator picks (d, omega0) or they are drawn at random."""
    rng = np.random.default_rng(seed)
    est = OnlineEstimator(WRONG)
    pred = [float(est.predict(*TASK))]
    for _ in range(N_TRIALS):
        theta0, g_p, alpha = (
            rng.uniform(-0.5, 0.5),
            rng.uniform(0, 9.81),
            rng.uniform(-np.pi, np.pi),
        )
        if active:
            prop = est.propose_next(theta0, g_p, alpha, omega_range=(8.0, 21.0))
            d, omega0 = prop.d, prop.omega0
        else:
            d, omega0 = rng.choice(PAPER_FINGER_DISTANCES), rng.uniform(8.0, 21.0)
        theta_f = float(rest_angle(TRUE, theta0, omega0, d, g_p, alpha)) + rng.normal(0, NOISE)
        est.update(theta0, omega0, d, g_p, alpha, theta_f)
        pred.append(float(est.predict(*TASK)))
    err = max(abs(est.params.mu / TRUE.mu - 1), abs(est.params.sigma_k / TRUE.sigma_k - 1))
    return err, est.stderr["mu"] / est.params.mu, np.array(pred), est


@pytest.fixture(scope="module")
def runs():
    return {a: [run(s, a) for s in range(SEEDS)] for a in (True, False)}


def test_proposals_beat_random_trials(runs):
    act_err = np.median([r[0] for r in runs[True]])
    rnd_err = np.median([r[0] for r in runs[False]])
    act_std = np.median([r[1] for r in runs[True]])
    rnd_std = np.median([r[1] for r in runs[False]])
    assert act_err < rnd_err and act_std < rnd_std, (act_err, rnd_err, act_std, rnd_std)
    assert act_err <= 0.10


def test_prediction_approaches_truth(runs):
    truth = float(rest_angle(TRUE, *TASK))
    for active in (True, False):
        err = np.median(np.abs(np.stack([r[2] for r in runs[active]]) - truth), axis=0)
        assert err[-1] < 0.2 * err[0], err
        # approaches it: the median error after 2, 4, 8 trials keeps falling
        assert err[2] < err[0] and err[4] < err[2] and err[8] < err[4] + 0.01, err
        assert err[-1] < 0.05  # within the paper's tolerance


def test_estimator_state_and_api(runs):
    est = runs[True][0][3]
    assert est.n_trials == N_TRIALS and len(est.history) == N_TRIALS + 1
    assert est.trials.theta_f.shape == (N_TRIALS,)
    assert set(est.stderr) == {"mu", "sigma_k"} and est.covariance.shape == (2, 2)
    th, sd = est.predict_std(*TASK)
    assert th.shape == (1,) and 0 < sd[0] < 0.1
    assert "n_trials=8" in repr(est)


def test_prior_only_and_proposal_rules():
    est = OnlineEstimator(WRONG, prior_std={"mu": 0.5, "sigma_k": 0.5})
    assert est.stderr["mu"] == pytest.approx(0.5 * WRONG.mu)
    prop = est.propose_next(0.0, 0.0, 0.0, theta_d=-0.6)  # horizontal: only the swing moves it
    assert isinstance(prop, Proposal) and prop.omega0 < 0  # towards the goal
    assert prop.theta_f >= -0.6 - 0.05  # does not pass the goal by more than the tolerance
    assert prop.d in PAPER_FINGER_DISTANCES and prop.gain > 0
    with pytest.raises(InvalidInputError, match="d_set"):
        est.propose_next(0.0, 9.81, 0.0, d_set=(0.02,))
    with pytest.raises(InvalidInputError, match="finger distance"):
        est.update(0.0, 5.0, 0.0195, 9.81, 0.0, 0.3)
    with pytest.raises(InvalidInputError, match="prior_std"):
        OnlineEstimator(TRUE, prior_std=-1.0)
