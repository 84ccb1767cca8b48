"""Friction fitting: recovery of known coefficients, error bars, robustness, Jacobians, CLI."""

from __future__ import annotations

import json
import math
import re
import warnings

import numpy as np
import pytest

from jaxpivot.errors import FitWarning, InvalidInputError
from jaxpivot.fit import _lm
from jaxpivot.fit.estimation import (
    _value,
    bootstrap,
    fit_friction,
    fit_friction_batch,
    prediction_jacobian,
)
from jaxpivot.fit.fitresult import IMPLAUSIBLE_RMS
from jaxpivot.fit.online import OnlineEstimator
from jaxpivot.fit.synthetic import simulate_trials
from jaxpivot.fit.trials import Trials
from jaxpivot.pivot.dynamics import Regime, rest_angle, swing
from jaxpivot.pivot.params import ObjectParams

TRUE = ObjectParams.paper()
START = TRUE.replace(mu=TRUE.mu * 1.5, sigma_k=TRUE.sigma_k * 0.7)  # a wrong starting guess
SEEDS = 48


def rel_err(res, name):
    return np.abs(np.asarray(getattr(res.params, name)) / getattr(TRUE, name) - 1)


@pytest.fixture(scope="module")
def fits():
    """Many seeds fitted in one batched call each: 8 and 60 random trials, 2 deg noise."""
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        for n in (8, 60):
            trials = simulate_trials(TRUE, n, seed=n, batch=SEEDS)
            out[n] = fit_friction_batch(trials, START, init="grid" if n == 8 else "start")
    return out


@pytest.mark.parametrize("n, median_max, worst_max", [(8, 0.10, None), (60, 0.03, 0.05)])
def test_recovers_coefficients(fits, n, median_max, worst_max):
    res = fits[n]
    assert res.converged.mean() >= 0.95
    for name in ("mu", "sigma_k"):
        err = rel_err(res, name)
        assert np.median(err) <= median_max, (name, np.median(err))
        if worst_max is not None:
            assert err.max() <= worst_max, (name, err.max())


def test_standard_errors_cover_truth(fits):
    for name in ("mu", "sigma_k"):
        inside1, inside2 = [], []
        for n in (8, 60):
            res = fits[n]
            ok = np.isfinite(res.stderr[name])
            dev = np.abs(np.asarray(getattr(res.params, name)) - getattr(TRUE, name))[ok]
            inside1.append(dev <= res.stderr[name][ok])
            inside2.append(dev <= 2 * res.stderr[name][ok])
        c1, c2 = np.mean(np.concatenate(inside1)), np.mean(np.concatenate(inside2))
        assert 0.5 <= c1 <= 0.85, (name, c1)  # nominal 68 % (t-distribution: less at n = 8)
        assert c2 >= 0.85, (name, c2)


def test_single_fit_matches_batch_and_reports(fits):
    trials = simulate_trials(TRUE, 60, seed=60, batch=SEEDS)
    one = Trials(*(a[3] for a in trials.arrays()))
    res = fit_friction(one, START, init="grid", n_starts=1)
    assert res.converged and res.fit == ("mu", "sigma_k")
    np.testing.assert_allclose(res.params.mu, fits[60][3].params.mu, rtol=1e-3)
    assert res.residuals.shape == (60,) and res.covariance.shape == (2, 2)
    assert np.degrees(res.sigma) == pytest.approx(2.0, rel=0.3)
    np.testing.assert_allclose(res.predicted - res.residuals, one.theta_f, atol=1e-12)
    assert "mu =" in res.summary()


def test_no_retrace_on_second_fit():
    a = simulate_trials(TRUE, 8, seed=1)
    b = simulate_trials(TRUE, 8, seed=2)
    fit_friction(a, START)
    size = _lm.kernel._cache_size()
    fit_friction(b, START.replace(mu=0.007))
    fit_friction(b.take(slice(0, 5)), START)  # other lengths reuse the same kernel too
    assert _lm.kernel._cache_size() == size


def test_robust_loss_rejects_outliers():
    # 2 of 20 trials corrupted by +30 deg (a misread tag), over 12 seeds
    trials = simulate_trials(TRUE, 20, seed=7, batch=12)
    theta_f = trials.theta_f.copy()
    theta_f[:, [3, 11]] += np.deg2rad(30.0)
    bad = Trials(trials.theta0, trials.omega0, trials.d, trials.g_p, trials.alpha, theta_f)
    worst = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        for loss in ("linear", "huber", "cauchy"):
            res = fit_friction_batch(bad, START, loss=loss)
            worst[loss] = np.median(np.maximum(rel_err(res, "mu"), rel_err(res, "sigma_k")))
    assert worst["cauchy"] <= 0.05 and worst["huber"] <= 0.065, worst
    assert worst["linear"] > 0.10 and worst["linear"] > 2.5 * worst["cauchy"], worst


def test_jacobian_matches_finite_differences():
    trials = simulate_trials(TRUE, 8, seed=11)
    conds = trials.arrays()[:5]
    exact = lambda p: np.asarray(rest_angle(p, *conds, rtol=1e-10, atol=1e-12))  # noqa: E731
    for fit in (("mu", "sigma_k"), ("transmission", "sigma_k_static")):
        fd = []
        for name in fit:
            v, h = float(_value(TRUE, name)), 1e-4
            up, down = (exact(TRUE.replace(**{name: v * (1 + s * h)})) for s in (1, -1))
            fd.append((up - down) / (2 * v * h))
        fd = np.stack(fd, axis=1)
        # forward mode through the rollout is exact for the integrator: at a tight tolerance
        # it matches finite differences of the accurate solution closely ...
        th, J, _ = prediction_jacobian(trials, TRUE, fit=fit, rtol=1e-8)
        np.testing.assert_allclose(th, exact(TRUE), atol=1e-6)
        np.testing.assert_allclose(J, fd, rtol=2e-4, atol=1e-5 * np.abs(fd).max())
        # ... and at the fit's tolerance (rtol 1e-4) to a few per cent
        _, J4, _ = prediction_jacobian(trials, TRUE, fit=fit)
        np.testing.assert_allclose(J4, fd, rtol=5e-2, atol=1e-3 * np.abs(fd).max())
    assert np.all(J[:, 1] == 0)  # sigma_k_static acts only through stick-or-reverse


def test_unidentifiable_coefficient_warns():
    # trials that all creep: the rest angle is set by gravity and sigma_k, not by mu
    many = simulate_trials(TRUE, 64, seed=5, d_set=(0.0187,), g_p_range=(9.81, 9.81))
    creep = np.nonzero(np.asarray(swing(TRUE, *many.arrays()[:5]).regime) == Regime.CREEP)[0]
    trials = many.take(creep[:8])
    with pytest.warns(FitWarning, match="mu is not identified"):
        res = fit_friction(trials, START)
    assert np.all(res.regimes == Regime.CREEP)
    assert np.isinf(res.stderr["mu"]) and np.isfinite(res.stderr["sigma_k"])
    assert res.params.sigma_k == pytest.approx(TRUE.sigma_k, rel=0.1)


def test_degrees_in_radian_columns_warn_implausible_residual():
    # the same log written once in radians and once with degrees in the radian columns
    t = simulate_trials(TRUE, 8, seed=1)
    good = fit_friction(t, TRUE)
    assert np.degrees(np.sqrt(np.mean(good.residuals**2))) < 5.0  # camera noise: 2 deg
    assert not [m for m in good.warnings if "exceeds 180 deg" in m]
    rows = [
        dict(theta0=np.rad2deg(t.theta0[i]), omega0=np.rad2deg(t.omega0[i]), d=t.d[i],
             g_p=t.g_p[i], alpha=np.rad2deg(t.alpha[i]), theta_f=np.rad2deg(t.theta_f[i]))
        for i in range(len(t))
    ]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = fit_friction(rows, TRUE)
    pattern = r"residual rms .* exceeds 180 deg.*theta_f_deg"
    assert any(issubclass(w.category, FitWarning) and re.search(pattern, str(w.message))
               for w in caught), [str(w.message) for w in caught]
    assert np.sqrt(np.mean(res.residuals**2)) > IMPLAUSIBLE_RMS == np.pi
    assert any("exceeds 180 deg" in m for m in res.warnings)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FitWarning)  # the good log warns of nothing
        fit_friction(t, TRUE)


def test_bootstrap_spread_matches_stderr():
    trials = simulate_trials(TRUE, 8, seed=21, batch=3)
    one = Trials(*(np.concatenate(list(a)) for a in trials.arrays()))  # 24 trials
    boot = bootstrap(one, START, n=64, seed=1)
    for name in ("mu", "sigma_k"):
        ratio = boot.std[name] / boot.point.stderr[name]
        assert 0.3 < ratio < 3.0, (name, ratio)
        lo, hi = boot.interval[name]
        assert lo < float(getattr(boot.point.params, name)) < hi


def test_bad_arguments():
    t = simulate_trials(TRUE, 8, seed=1)
    with pytest.raises(InvalidInputError, match="fit must be"):
        fit_friction(t, TRUE, fit=("mu", "colour"))
    with pytest.raises(InvalidInputError, match="loss"):
        fit_friction(t, TRUE, loss="l3")
    with pytest.raises(InvalidInputError, match=r"\(B, n\)"):
        fit_friction_batch(t, TRUE)
    # budgets, tolerances and scales: refused before any swing, not numpy's shape error, an
    # allocation of 10^9 starts, or a fit that divides by a zero scale and returns NaN
    def no_swings(*a, **k):
        raise AssertionError("the model ran before the settings were checked")

    for kw, words in (
        ({"n_starts": 0}, r"n_starts \(the coarse grid has 82 points for 2 fitted fields\) "
                          r"must be an integer in \[1, 82\], got 0"),
        ({"n_starts": 10**9}, r"in \[1, 82\], got 1000000000"),
        ({"n_starts": 20, "fit": ("mu",)}, r"has 18 points for 1 fitted field\) .* got 20"),
        ({"max_iter": 0}, r"max_iter must be an integer in \[1, 10000\], got 0"),
        ({"max_iter": "a"}, "max_iter must be an integer"),
        ({"xtol": -1.0}, "xtol must be a finite tolerance >= 0, got -1.0"),
        ({"ftol": math.nan}, "ftol must be a finite tolerance >= 0, got nan"),
        ({"f_scale": 0.0}, r"f_scale must be a finite angle > 0 rad or None, got 0.0"),
        ({"noise_std": -1.0}, "noise_std must be a finite angle > 0 rad or None"),
        ({"init": "best"}, "init must be 'grid' or 'start'"),
    ):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(_lm, "evaluate", no_swings)
            mp.setattr(_lm, "grid_costs", no_swings)
            with pytest.raises(InvalidInputError, match=words):
                fit_friction(t, TRUE, **kw)
    with pytest.raises(InvalidInputError, match=r"max_iter must be an integer in \[1, 10000\]"):
        OnlineEstimator(TRUE, max_iter=0)
    # a bootstrap of 0 resamples raised numpy's "need at least one array", 10^9 a MemoryError
    # of 298 GiB, seed -1 numpy's "expected non-negative integer"
    for kw, words in (({"n": 0}, r"n \(bootstrap resamples\) must be an integer in "
                                 r"\[2, 100000\], got 0"),
                      ({"n": 10**9}, "got 1000000000"),
                      ({"n": 5, "seed": -1}, "seed must be an integer >= 0, got -1")):
        with pytest.raises(InvalidInputError, match=words):
            bootstrap(t, TRUE, **kw)


def test_cli_fit(tmp_path, capsys):
    from jaxpivot.cli.app import main

    path = simulate_trials(TRUE, 8, seed=1).to_csv(tmp_path / "t.csv")
    assert (
        main(["fit", str(path), "--json", "--loss", "huber", "--plot", str(tmp_path / "fig")]) == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["coefficients"]) == {"mu", "sigma_k"} and len(doc["trials"]) == 8
    assert (tmp_path / "fig" / "residuals.png").exists()
    assert main(["fit", str(path)]) == 0
    assert "sigma_k" in capsys.readouterr().out
    (tmp_path / "bad.csv").write_text("theta0,omega0\n1,2\n")
    assert main(["fit", str(tmp_path / "bad.csv")]) == 2
    assert "missing column" in capsys.readouterr().err
