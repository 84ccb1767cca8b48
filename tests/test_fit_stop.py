"""Friction fitting with the stop model: stop-model trial logs, their prediction (braking table
per trial), the fit, its bias-free recovery against the impulsive idealisation, and old logs."""

from __future__ import annotations

import json
import warnings

import jax
import numpy as np
import pytest

from jaxpivot.errors import FitWarning, InvalidInputError, TrialLogError
from jaxpivot.fit import _lm, _predict
from jaxpivot.fit.estimation import _value, fit_friction, fit_friction_batch, prediction_jacobian
from jaxpivot.fit.online import OnlineEstimator
from jaxpivot.fit.synthetic import simulate_trials
from jaxpivot.fit.trials import Trials, load_trials
from jaxpivot.pivot.forcing import Forcing, impulse_omega, paper_omega
from jaxpivot.pivot.params import ObjectParams

TRUE = ObjectParams.paper()
START = TRUE.replace(mu=TRUE.mu * 1.5, sigma_k=TRUE.sigma_k * 0.7)


def as_impulsive(t: Trials, omega0) -> Trials:
    """The same trials and measurements, idealised as impulsive trials with ``omega0``."""
    return Trials(t.theta0, np.asarray(omega0), t.d, t.g_p, t.alpha, t.theta_f)


def with_brake(t: Trials, t_brake, omega_g=0.0, v_radial=0.0) -> Trials:
    z = np.zeros_like(t.v_perp)
    return Trials(t.theta0, t.omega0, t.d, t.g_p, t.alpha, t.theta_f, v_perp=t.v_perp,
                  v_radial=z + v_radial, omega_g=z + omega_g, t_brake=z + t_brake)  # fmt: skip


# -- the prediction -----------------------------------------------------------------------------
@pytest.mark.parametrize("omega_g, v_radial", [(0.0, 0.0), (-1.96, 0.3), (2.5, -0.4)])
def test_brake_table_is_line_brake(omega_g, v_radial):
    """The traceable per-trial table equals Forcing.line_brake with v = v_radial r_hat +
    v_perp r_perp at theta0 (the frames of the log's columns)."""
    th0, vp, tb, g_p, alpha = 0.7, -1.8, 0.21, 6.5, -2.2
    ref = Forcing.line_brake(g_p, alpha, v_radial * np.array([np.cos(th0), np.sin(th0)])
                             + vp * np.array([-np.sin(th0), np.cos(th0)]), omega_g, tb)  # fmt: skip
    with jax.enable_x64(True):  # as inside the fit's kernel
        got = _predict.brake_forcing(g_p, alpha, th0, vp, v_radial, omega_g, tb)
    np.testing.assert_allclose(np.asarray(got.table()), ref.table(), rtol=1e-13, atol=1e-12)
    assert float(got.dt) == pytest.approx(float(ref.dt), rel=1e-15) and float(got.t0) == 0.0


def test_short_braking_converges_to_impulse():
    """t_brake -> 0 with omega_g = 0: the stop-model prediction tends to the impulsive trial
    with omega0 = impulse_omega(v_perp), first order in t_brake. During the braking the object
    turns by about |omega0| t_brake / 2 and the friction and gravity impulses are O(t_brake),
    so |difference| <= max|omega0| t_brake (21 rad/s here) is the bound; the convergence rate
    is checked over three decades (error ratio 10 +- 20 %)."""
    t = simulate_trials(TRUE, 8, seed=11, kind="stop", noise_deg=0.0)
    th_imp, _, reg_imp = prediction_jacobian(as_impulsive(t, impulse_omega(TRUE, t.v_perp)),
                                             TRUE, rtol=1e-9)  # fmt: skip
    errs = []
    for tb in (1e-2, 1e-3, 1e-4):
        th, _, reg = prediction_jacobian(with_brake(t, tb), TRUE, rtol=1e-9)
        np.testing.assert_array_equal(reg, reg_imp)
        errs.append(np.max(np.abs(th - th_imp)))
        assert errs[-1] <= 21.0 * tb, (tb, errs[-1])
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 8.0) & (ratios < 12.0)), ratios
    # and the paper's eq. 6 is not that limit: it misses by far more than the stop's error
    th_paper, _, _ = prediction_jacobian(as_impulsive(t, paper_omega(TRUE, t.v_perp)), TRUE)
    assert np.max(np.abs(th_paper - th_imp)) > 100 * errs[-1]


def test_stop_jacobian_matches_finite_differences():
    """Forward mode through the per-trial braking (stop_core) against central differences of
    the same prediction (h = 1e-5 relative; the integrator is smooth between events)."""
    t = simulate_trials(TRUE, 8, seed=11, kind="stop", noise_deg=0.0)
    for fit in (("mu", "sigma_k"), ("sigma_k_static", "transmission")):
        th, J, _ = prediction_jacobian(t, TRUE, fit=fit, rtol=1e-9)
        fd = []
        for name in fit:
            v, h = float(_value(TRUE, name)), 1e-5
            up, down = (prediction_jacobian(t, TRUE.replace(**{name: v * (1 + s * h)}), fit=fit,
                                            rtol=1e-9)[0] for s in (1, -1))  # fmt: skip
            fd.append((up - down) / (2 * v * h))
        fd = np.stack(fd, axis=1)
        np.testing.assert_allclose(J, fd, rtol=1e-5, atol=1e-6 * max(np.abs(fd).max(), 1.0))
    assert np.abs(prediction_jacobian(t, TRUE)[1]).max() > 1.0  # the check had something to see
    assert np.all(J[:, 1] == 0)  # the stop model does not use transmission


def test_mixed_log_predicts_each_kind_by_its_model():
    """One log of both kinds: each trial gets exactly the prediction of its kind alone."""
    imp = simulate_trials(TRUE, 5, seed=2)
    stop = simulate_trials(TRUE, 5, seed=3, kind="stop")
    mixed = Trials(**{k: np.concatenate([getattr(imp, k), getattr(stop, k)])
                      for k in ("theta0", "omega0", "d", "g_p", "alpha", "theta_f", "v_perp",
                                "v_radial", "omega_g", "t_brake")})  # fmt: skip
    np.testing.assert_array_equal(mixed.is_stop, [False] * 5 + [True] * 5)
    th, J, reg = prediction_jacobian(mixed, TRUE)
    for part, sl in ((imp, slice(0, 5)), (stop, slice(5, 10))):
        th1, J1, reg1 = prediction_jacobian(part, TRUE)
        np.testing.assert_array_equal(th[sl], th1)
        np.testing.assert_array_equal(J[sl], J1)
        np.testing.assert_array_equal(reg[sl], reg1)


# -- the fit ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def stop_logs():
    """4 logs of 40 stop-model trials (braking 0.05-0.3 s, |omega_g| <= 2 rad/s), 1 deg noise."""
    return simulate_trials(TRUE, 40, seed=4, kind="stop", batch=4, noise_deg=1.0)


def test_stop_log_fits_back_and_impulsive_fit_is_biased(stop_logs):
    """The stop model recovers mu and sigma_k: within 4 standard errors and, at this noise and
    size (stderr of mu ~1.5 %, of sigma_k ~0.4 %), within 6 % and 2 %. The same measurements
    idealised as impulsive trials (omega0 from the momentum formula, or the paper's eq. 6) are
    fitted to a mu too high by more than 20 % in every log (more than 10 of the stop fit's
    standard errors; 30-240 % measured), with residuals many times the noise:
    what the braking time does to a swing is not an impulse."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        res = fit_friction_batch(stop_logs, START, init="grid")
        biased = {
            name: fit_friction_batch(as_impulsive(stop_logs, om), START, init="grid")
            for name, om in (("impulse", impulse_omega(TRUE, stop_logs.v_perp, stop_logs.omega_g)),
                             ("paper", paper_omega(TRUE, stop_logs.v_perp)))
        }  # fmt: skip
    assert np.all(res.converged)
    for name, bound in (("mu", 0.06), ("sigma_k", 0.02)):
        est = np.asarray(getattr(res.params, name))
        err = est - getattr(TRUE, name)
        assert np.all(np.abs(err) <= 4 * res.stderr[name]), (name, err, res.stderr[name])
        assert np.all(np.abs(err / getattr(TRUE, name)) <= bound), (name, err)
    rms = np.degrees(np.sqrt(np.mean(res.residuals**2, axis=-1)))
    assert np.all(rms < 1.3), rms  # the 1 deg noise
    for name, b in biased.items():
        mu_err = np.asarray(b.params.mu) / TRUE.mu - 1
        assert np.all(mu_err > 0.2) and np.median(mu_err) > 0.5, (name, mu_err)
        assert np.all(mu_err > 10 * res.stderr["mu"] / TRUE.mu), (name, mu_err)
        assert np.all(np.degrees(np.sqrt(np.mean(b.residuals**2, axis=-1))) > 5.0), name


def test_single_stop_fit_and_no_retrace(stop_logs):
    one = Trials(**{k: getattr(stop_logs, k)[1] for k in ("theta0", "omega0", "d", "g_p",
                    "alpha", "theta_f", "v_perp", "v_radial", "omega_g", "t_brake")})  # fmt: skip
    res = fit_friction(one, START)
    assert res.converged
    assert res.params.mu == pytest.approx(TRUE.mu, rel=0.06)
    assert res.params.sigma_k == pytest.approx(TRUE.sigma_k, rel=0.02)
    size = _lm.kernel._cache_size()
    fit_friction(one.take(slice(0, 25)), START.replace(mu=0.004))  # new values and length
    assert _lm.kernel._cache_size() == size


def test_online_estimator_takes_stop_trials():
    t = simulate_trials(TRUE, 6, seed=9, kind="stop", noise_deg=0.5)
    est = OnlineEstimator(START)
    for i in range(len(t)):
        est.update(t.theta0[i], None, t.d[i], t.g_p[i], t.alpha[i], t.theta_f[i],
                   v_perp=t.v_perp[i], omega_g=t.omega_g[i], t_brake=t.t_brake[i])  # fmt: skip
    assert est.trials.is_stop.all() and est.n_trials == 6
    assert abs(est.params.sigma_k / TRUE.sigma_k - 1) < abs(START.sigma_k / TRUE.sigma_k - 1) / 3
    with pytest.raises(InvalidInputError, match="impulsive .* or stop-model"):
        est.update(0.1, 5.0, 0.017, 9.81, 0.0, 0.3, v_perp=1.0, t_brake=0.1)
    with pytest.raises(InvalidInputError, match="t_brake must be > 0"):
        est.update(0.1, None, 0.017, 9.81, 0.0, 0.3, v_perp=1.0, t_brake=0.0)
    assert est.n_trials == 6


# -- logs ---------------------------------------------------------------------------------------
OLD_LOG = """theta0,omega0,d,g_p,alpha,theta_f,object,notes
0.31939831485396475,-13.654318178926847,0.0183,7.9089723973752974,-3.0502585103868385,-0.09283677737996392,sim,simulated
0.3224748409256027,20.66442051237032,0.0183,3.1043949774380484,2.7220260446154803,1.0064931777335089,sim,simulated
0.01604888999404506,-19.669808905411134,0.0183,1.4620685044641826,-2.6023333040559584,-0.6526409080342744,sim,simulated
-0.2243082702413889,18.975003488913632,0.0171,6.852402625022629,2.167239011071436,0.3413770373650329,sim,simulated
-0.4671226761299157,-13.101260636352116,0.0171,4.40021762845929,-0.8301298000665818,-0.7705390671215472,sim,simulated
-0.12213582243472376,-14.409299243512653,0.0179,7.837596406348345,2.8338609686497813,-0.47487668804040223,sim,simulated
-0.09584663515305142,16.79696157380386,0.0175,2.3104164461735417,-0.6319297187214736,0.34245253252607993,sim,simulated
-0.47618670341370717,8.79043526845473,0.0179,3.1370874588623887,2.742246350400838,-0.2358822881331439,sim,simulated
-0.4725398203228564,15.222749519969405,0.0187,7.846818150599093,0.3528622764890854,2.658000385414321,sim,simulated
0.522736005311974,11.52887085889132,0.0175,4.974338442838469,-1.6327778870630456,0.743915409294142,sim,simulated
0.15956056053294193,-19.43546525335399,0.0179,4.967636863945612,1.5168970899535112,-0.3459399290608553,sim,simulated
-0.27802026667903895,-8.834787685058483,0.0175,2.3170643995634213,1.0957228942997455,-0.4463408114978413,sim,simulated
"""


def test_old_log_fits_exactly_as_before(tmp_path):
    """An impulsive log (simulate_trials(paper, 12, seed=5) as written before the stop-model
    columns existed) gives the very numbers the fit gave then (main at 50377cd..e98dedd)."""
    path = tmp_path / "old.csv"
    path.write_text(OLD_LOG)
    t = load_trials(path, TRUE)
    assert not t.is_stop.any() and np.all(np.isnan(t.t_brake))
    res = fit_friction(t, START)
    # "as before" across machines: the same numbers to a tight tolerance (CPUs, XLA builds and
    # thread counts differ in the last bits), never bit for bit with constants computed elsewhere
    close = dict(rtol=1e-9, atol=0)
    np.testing.assert_allclose(float(res.params.mu), 0.0055101655705825404, **close)
    np.testing.assert_allclose(float(res.params.sigma_k), 12.968016909177514, **close)
    np.testing.assert_allclose(res.stderr["mu"], 0.0001886562536152817, rtol=1e-7)
    np.testing.assert_allclose(res.stderr["sigma_k"], 1.1878532089824652, rtol=1e-7)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        res3 = fit_friction(t, START, loss="huber", fit=("mu", "sigma_k", "transmission"))
    np.testing.assert_allclose(
        [float(res3.params.mu), float(res3.params.sigma_k), float(res3.params.transmission)],
        [0.005192000183525456, 12.753424485702302, 0.9604837352134654], **close)
    assert t.to_csv(tmp_path / "again.csv").read_text() == OLD_LOG  # written as before
    np.testing.assert_allclose(simulate_trials(TRUE, 12, seed=5).theta_f, t.theta_f, rtol=0,
                               atol=1e-9)


def test_stop_log_round_trips(tmp_path):
    imp = simulate_trials(TRUE, 3, seed=2)
    stop = simulate_trials(TRUE, 4, seed=3, kind="stop", v_radial_range=(-0.2, 0.2))
    assert stop.is_stop.all() and np.all(np.isnan(stop.omega0)) and not imp.is_stop.any()
    mixed = Trials(**{k: np.concatenate([getattr(imp, k), getattr(stop, k)]) for k in (
        "theta0", "omega0", "d", "g_p", "alpha", "theta_f", "v_perp", "v_radial", "omega_g",
        "t_brake")}, object=imp.object + stop.object, notes=imp.notes + stop.notes)  # fmt: skip
    for t in (stop, mixed):
        for back in (load_trials(t.to_csv(tmp_path / "s.csv"), TRUE),
                     load_trials(t.to_jsonl(tmp_path / "s.jsonl"), TRUE)):  # fmt: skip
            for k in ("theta0", "omega0", "d", "g_p", "alpha", "theta_f", "v_perp", "v_radial",
                      "omega_g", "t_brake"):  # fmt: skip
                np.testing.assert_array_equal(getattr(back, k), getattr(t, k), err_msg=k)
            assert back.object == t.object
    header = (tmp_path / "s.csv").read_text().splitlines()[0]
    assert header == ("theta0,omega0,d,g_p,alpha,theta_f,v_perp,v_radial,omega_g,t_brake,"
                      "object,notes")  # fmt: skip
    stop.to_csv(tmp_path / "only.csv")
    assert "omega0" not in (tmp_path / "only.csv").read_text().splitlines()[0]
    assert "omega0" not in json.loads((tmp_path / "s.jsonl").read_text().splitlines()[-1])


def test_stop_defaults_and_kinds(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("theta0,d,g_p,alpha,theta_f,v_perp,t_brake\n0.1,0.0179,9.81,-1.5,0.6,1.5,0.2\n")
    t = load_trials(path, TRUE)
    assert t.is_stop.tolist() == [True] and np.isnan(t.omega0[0])
    assert (t.v_perp[0], t.v_radial[0], t.omega_g[0], t.t_brake[0]) == (1.5, 0.0, 0.0, 0.2)


STOP_HEADER = "theta0,omega0,d,g_p,alpha,theta_f,v_perp,v_radial,omega_g,t_brake"
IMP_ROW = "0.1,5.0,0.0179,9.81,-1.5,0.4,,,,"
STOP_ROW = "0.1,,0.0179,9.81,-1.5,0.4,1.5,0.1,-1.9,0.2"


@pytest.mark.parametrize(
    "lines, match",
    [
        (
            [STOP_HEADER, IMP_ROW, "0.1,,0.0179,9.81,-1.5,0.4,1.5,0.1,-1.9,0"],
            r"row 2 \(line 3\), column 't_brake': braking time must be > 0 s",
        ),
        (
            [STOP_HEADER, STOP_ROW, "0.1,,0.0179,9.81,-1.5,0.4,1.5,0.1,-1.9,-0.1"],
            r"row 2 \(line 3\), column 't_brake': .*> 0 s, got -0.1",
        ),
        (
            [STOP_HEADER, "0.1,,0.0179,9.81,-1.5,0.4,,0.1,-1.9,0.2"],
            r"row 1 \(line 2\): a stop-model trial \(t_brake given\) needs 'v_perp'",
        ),
        (
            [STOP_HEADER, IMP_ROW, "0.1,5.0,0.0179,9.81,-1.5,0.4,1.5,0.1,-1.9,0.2"],
            r"row 2 \(line 3\): both 'omega0' and 't_brake'",
        ),
        (
            [STOP_HEADER, "0.1,5.0,0.0179,9.81,-1.5,0.4,1.5,,,"],
            r"row 1 \(line 2\): column 'v_perp' is for stop-model trials",
        ),
        (
            [STOP_HEADER, "0.1,,0.0179,9.81,-1.5,0.4,,,,"],
            r"row 1 \(line 2\): neither 'omega0' .* nor 't_brake'",
        ),
        (
            [STOP_HEADER, "0.1,,0.0179,9.81,-1.5,0.4,fast,0.1,-1.9,0.2"],
            r"row 1 \(line 2\), column 'v_perp': not a number",
        ),
        (
            [STOP_HEADER, "0.1,,0.0179,9.81,-1.5,0.4,1.5,0.1,-1.9,inf"],
            r"row 1 \(line 2\), column 't_brake': must be finite",
        ),
        ([STOP_HEADER + ",t_stop", STOP_ROW + ",0.3"], "unknown column 't_stop'"),
        (
            ["theta0,d,g_p,alpha,theta_f,t_brake", "0.1,0.0179,9.81,-1.5,0.4,0.2"],
            r"missing column 'v_perp' \(a stop-model trial",
        ),
        (
            ["theta0,d,g_p,alpha,theta_f,v_perp", "0.1,0.0179,9.81,-1.5,0.4,1.2"],
            r"missing column 'omega0' \(or 'omega0_deg_s'\) \(or 't_brake' and 'v_perp'",
        ),
        ([STOP_HEADER, "0.1,,0.0191,9.81,-1.5,0.4,1.5,0.1,-1.9,0.2"], r"row 1 .*'d'.*d0"),
    ],
)
def test_bad_stop_rows_name_row_and_column(tmp_path, lines, match):
    path = tmp_path / "log.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(TrialLogError, match=match):
        load_trials(path, TRUE)


def test_bad_stop_lines_jsonl_and_records(tmp_path):
    path = tmp_path / "log.jsonl"
    good = dict(theta0=0.1, d=0.0179, g_p=9.81, alpha=-1.5, theta_f=0.4, v_perp=1.5, t_brake=0.2)
    path.write_text(json.dumps(good) + "\n" + json.dumps(dict(good, omega0=3.0)) + "\n")
    with pytest.raises(TrialLogError, match=r"log.jsonl: row 2 \(line 2\): both 'omega0'"):
        load_trials(path)
    path.write_text(json.dumps(dict(good, omega0=None, omega_g=None)) + "\n")
    t = load_trials(path)  # null = empty: omega0 absent, omega_g its default
    assert t.is_stop[0] and t.omega_g[0] == 0.0
    with pytest.raises(TrialLogError, match="row 1, column 't_brake'"):
        load_trials([dict(good, t_brake="soon")])
    # programmatic Trials are checked too
    z = np.zeros(2)
    with pytest.raises(TrialLogError, match=r"trial 2 .*omega0 = NaN"):
        Trials(z, np.array([np.nan, 1.0]), z + 0.017, z, z, z, v_perp=z + 1, v_radial=z,
               omega_g=z, t_brake=z + 0.1)  # fmt: skip
    with pytest.raises(TrialLogError, match=r"trial 1 .*impulsive trial"):
        Trials(z, z, z + 0.017, z, z, z, v_perp=z + 1)
    with pytest.raises(TrialLogError, match="t_brake must be a finite time > 0"):
        Trials(z, z * np.nan, z + 0.017, z, z, z, v_perp=z + 1, v_radial=z, omega_g=z,
               t_brake=np.array([0.1, -0.1]))  # fmt: skip


def test_simulate_stop_arguments():
    with pytest.raises(InvalidInputError, match="kind"):
        simulate_trials(TRUE, 4, kind="brake")
    with pytest.raises(InvalidInputError, match="t_brake_range"):
        simulate_trials(TRUE, 4, kind="stop", t_brake_range=(0.0, 0.1))
    a, b = simulate_trials(TRUE, 6, seed=1), simulate_trials(TRUE, 6, seed=1, kind="stop")
    for k in ("theta0", "d", "g_p", "alpha"):  # same conditions for both kinds of one seed
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert np.all((0.05 <= b.t_brake) & (b.t_brake <= 0.3)) and np.all(np.abs(b.v_perp) >= 1.0)


def test_select_keeps_the_stop_fields():
    """Bootstrap draws (Trials.select) keep each trial's kind and values."""
    imp = simulate_trials(TRUE, 3, seed=1)
    stop = simulate_trials(TRUE, 3, seed=2, kind="stop")
    idx = np.array([[0, 2, 2], [1, 1, 0]])
    for t in (imp, stop):
        b = t.select(idx)
        assert b.shape == (2, 3)
        for k in ("omega0", "v_perp", "omega_g", "t_brake", "theta_f"):
            np.testing.assert_array_equal(getattr(b, k), getattr(t, k).reshape(-1)[idx])
