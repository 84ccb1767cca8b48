"""Tests of the pivot swing (jaxpivot.pivot.dynamics) against closed forms and an
independent reference.

The random cases are batched into one ``swing`` call; the scipy reference (tests/reference.py,
LSODA at rtol 1e-12) runs once per session.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference import closed_form_no_gravity, random_cases, reference_swing

from jaxpivot.errors import InvalidInputError, NotHeldError
from jaxpivot.pivot.dynamics import (
    Regime,
    _swing_jit,
    rest_angle,
    swing,
    swing_core,
)
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.pivot.statics import rest_band, static_equilibrium

P = ObjectParams.paper()
J = P.inertia + P.mass * P.r**2
PARAM_KEYS = ("inertia", "mass", "r", "d0", "mu", "sigma_k", "sigma_k_static", "transmission")
COND_KEYS = ("theta0", "omega0", "d", "g_p", "alpha")
N_RANDOM = 300
NEAR = 1e-6  # rad: creep vs "overshoot and stick right at theta*" is not a meaningful distinction


def _params(cases, i=None):
    pick = (lambda v: float(v[i])) if i is not None else (lambda v: v)
    return ObjectParams(**{k: pick(cases[k]) for k in PARAM_KEYS})


@pytest.fixture(scope="module")
def batch():
    """N_RANDOM random swings: inputs, jaxpivot's results (one call), the reference results."""
    cases = random_cases(np.random.default_rng(0), N_RANDOM)
    res = swing(_params(cases), *(cases[k] for k in COND_KEYS))
    refs = [reference_swing(**{k: float(v[i]) for k, v in cases.items()}) for i in range(N_RANDOM)]
    return cases, res, refs


# -- closed form -----------------------------------------------------------------------------


@pytest.mark.parametrize("d", [0.0171, 0.0187])
def test_no_gravity_matches_closed_form(d):
    """g_p = 0: stop time (J/mu) ln(1 + mu w/C) and travel (J/mu)[w - (C/mu) ln(1 + mu w/C)].

    Run at rtol 1e-10 (the default 1e-6 gives ~1e-7 rad here) to check to 1e-8 rad.
    """
    omega0 = np.array([-21.0, -5.0, -0.5, 0.5, 5.0, 21.0])
    theta0 = np.linspace(-2.0, 2.0, omega0.size)
    res = swing(P, theta0, omega0, d, 0.0, 0.3, rtol=1e-10, atol=1e-12)
    C = P.sigma_k * (P.d0 - d)
    expect = [closed_form_no_gravity(J, P.mu, C, w) for w in omega0]
    t_stop = np.array([e[0] for e in expect])
    travel = np.array([e[1] for e in expect])
    assert np.all(np.asarray(res.regime) == Regime.STICK)
    np.testing.assert_allclose(np.asarray(res.theta_f) - theta0, travel, rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.asarray(res.t_stop), t_stop, rtol=0, atol=1e-8)
    # and the default tolerance is still well within 1e-6 rad
    default = np.asarray(swing(P, theta0, omega0, d, 0.0, 0.3).theta_f) - theta0
    np.testing.assert_allclose(default, travel, rtol=0, atol=1e-6)


# -- the independent reference ---------------------------------------------------------------


def test_random_cases_cover_all_regimes(batch):
    cases, _, refs = batch
    kinds = [r.kind for r in refs]
    assert kinds.count("stick") >= 50 and kinds.count("creep") >= 50 and kinds.count("static") >= 10
    assert sum(r.n_stops > 0 for r in refs) >= 10  # reversals
    assert np.sum(cases["d"] > cases["d0"] - 1e-4) >= 30  # weak grips
    assert np.sum(cases["sigma_k_static"] != cases["sigma_k"]) >= 30
    assert np.sum(cases["transmission"] != 1.0) >= 30


def test_matches_reference(batch):
    """max |d theta_f| <= 1e-5 rad (measured: ~5e-7) and the same regime over random cases."""
    cases, res, refs = batch
    theta = np.asarray(res.theta_f)
    regime = np.asarray(res.regime)
    err = []
    for i, ref in enumerate(refs):
        if ref.kind == "creep" and abs(ref.theta_f - ref.theta_star) > 1.01e-7:
            # still creeping at the reference's horizon: compare with its closed-form target
            assert regime[i] == Regime.CREEP, i
            assert abs(theta[i] - ref.theta_star) <= 1e-9, i
            # and the reference was approaching it from behind
            assert (
                np.sign(ref.theta_star - ref.theta_f)
                == np.sign(ref.theta_star - cases["theta0"][i])
                or ref.n_stops
            )
            continue
        err.append(abs(theta[i] - ref.theta_f))
        expect = {"stick": Regime.STICK, "creep": Regime.CREEP, "static": Regime.STATIC}[ref.kind]
        if regime[i] != expect:
            # creep vs overshoot-and-stick at theta*: both end within NEAR of theta*
            assert {regime[i], expect} == {Regime.STICK, Regime.CREEP}, i
            assert (
                abs(theta[i] - ref.theta_star) <= NEAR and abs(ref.theta_f - ref.theta_star) <= NEAR
            ), i
    assert len(err) >= 0.8 * N_RANDOM
    assert max(err) <= 1e-5, max(err)


def test_stop_time_matches_reference(batch):
    """Stop times to 1e-4 s (measured: 2e-5 s), where the stop time is well conditioned.

    A stop close to theta* comes after a slow approach (theta' ~ 0 for a long time), so its
    time is ill-conditioned; those (within 1e-2 rad of theta*) are left out.
    """
    _, res, refs = batch
    t, regime = np.asarray(res.t_stop), np.asarray(res.regime)
    clear = lambda r: math.isnan(r.theta_star) or abs(r.theta_f - r.theta_star) > 1e-2  # noqa: E731
    stick = [
        i
        for i, r in enumerate(refs)
        if r.kind == "stick" and regime[i] == Regime.STICK and clear(r)
    ]
    assert len(stick) >= 50
    assert max(abs(t[i] - refs[i].t_end) for i in stick) <= 1e-4


def test_reference_is_self_consistent(batch):
    """The reference's LSODA agrees with DOP853 (both rtol 1e-12) on the non-creeping cases."""
    cases, _, refs = batch
    picked = [i for i, r in enumerate(refs) if r.kind == "stick"][:12]
    for i in picked:
        other = reference_swing(**{k: float(v[i]) for k, v in cases.items()}, method="DOP853")
        assert abs(other.theta_f - refs[i].theta_f) <= 1e-9


# -- invariants ------------------------------------------------------------------------------


def test_energy_never_increases_while_sliding(batch):
    _, _, refs = batch
    assert all(r.energy_ok for r in refs)
    # traces: a reversal (upswing against gravity), a creep, a plain stop
    theta0 = np.array([0.0, 0.5, -1.0])
    omega0 = np.array([15.0, -3.0, 6.0])
    d = np.array([0.0188, 0.0185, 0.0175])
    g_p, alpha = np.array([9.8, 9.8, 4.0]), np.array([0.0, 1.0, -2.0])
    res = swing(P, theta0, omega0, d, g_p, alpha, trace=True, max_steps=600)
    assert np.all(np.asarray(res.regime) <= Regime.CREEP)
    G = P.mass * g_p * P.r
    th, om = np.asarray(res.trace_theta), np.asarray(res.trace_omega)
    E = 0.5 * J * om**2 + G[:, None] * np.cos(th + alpha[:, None])
    scale = G + 0.5 * J * omega0**2
    assert np.all(np.diff(E, axis=1) <= 1e-9 * scale[:, None])
    assert np.all(np.diff(E, axis=1).min(axis=1) < -1e-3 * scale)  # friction does dissipate
    assert np.asarray(res.trace_t).shape == (3, 601)


def test_final_state_is_static(batch):
    cases, res, _ = batch
    theta, regime = np.asarray(res.theta_f), np.asarray(res.regime)
    G = cases["mass"] * cases["g_p"] * cases["r"]
    C = cases["sigma_k"] * (cases["d0"] - cases["d"])
    Cthr = np.maximum(C, cases["sigma_k_static"] * (cases["d0"] - cases["d"]))
    tau = np.abs(G * np.sin(theta + cases["alpha"]))
    rest = np.isin(regime, [Regime.STICK, Regime.STATIC])
    assert np.all(tau[rest] <= Cthr[rest] * (1 + 1e-9) + 1e-15)
    creep = regime == Regime.CREEP
    np.testing.assert_allclose(tau[creep], C[creep], rtol=1e-9)
    assert np.all(regime <= Regime.STATIC)


def test_mirrored_inputs_give_mirrored_angle(batch):
    cases, res, _ = batch
    neg = swing(
        _params(cases),
        -cases["theta0"],
        -cases["omega0"],
        cases["d"],
        cases["g_p"],
        -cases["alpha"],
    )
    np.testing.assert_allclose(np.asarray(neg.theta_f), -np.asarray(res.theta_f), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.asarray(neg.regime), np.asarray(res.regime))


def test_batched_equals_per_element_calls(batch):
    cases, res, _ = batch
    for i in (0, 7, 42):
        one = swing(_params(cases, i), *(float(cases[k][i]) for k in COND_KEYS))
        assert float(one.theta_f) == pytest.approx(float(res.theta_f[i]), abs=1e-12)
        assert int(one.regime) == int(res.regime[i])


def test_vmap_equals_loop():
    theta0 = jnp.array([0.1, -0.4, 1.0, 0.0])
    omega0 = jnp.array([3.0, -8.0, 15.0, 0.0])
    d, g_p, alpha = jnp.array([0.0179, 0.0175, 0.0186, 0.0183]), 9.7, np.deg2rad(-169)
    with jax.enable_x64(True):
        f = jax.jit(jax.vmap(lambda a, b, c: swing_core(P, a, b, c, g_p, alpha).theta_f))
        vm = np.asarray(
            f(
                jnp.asarray(theta0, jnp.float64),
                jnp.asarray(omega0, jnp.float64),
                jnp.asarray(d, jnp.float64),
            )
        )
    loop = [
        float(rest_angle(P, float(a), float(b), float(c), g_p, alpha))
        for a, b, c in zip(theta0, omega0, d, strict=True)
    ]
    np.testing.assert_allclose(vm, loop, rtol=0, atol=1e-12)


def test_broadcasting_rules():
    out = rest_angle(P, 0.0, 5.0, 0.0179, 9.7, 0.2)
    assert out.shape == () and out.dtype == jnp.float64
    grid = rest_angle(
        P, 0.1, np.linspace(1, 10, 4), np.array([[0.0171], [0.0179], [0.0187]]), 9.7, 0.2
    )
    assert grid.shape == (3, 4)
    assert float(grid[1, 2]) == pytest.approx(
        float(rest_angle(P, 0.1, 7.0, 0.0179, 9.7, 0.2)), abs=1e-12
    )
    mus = P.replace(mu=np.array([[0.004], [0.006], [0.008]]))
    res = swing(mus, 0.1, np.linspace(1, 10, 4), 0.0179, 9.7, 0.2)
    assert res.theta_f.shape == res.regime.shape == res.t_stop.shape == (3, 4)
    one = rest_angle(P.replace(mu=0.008), 0.1, 4.0, 0.0179, 9.7, 0.2)
    assert float(res.theta_f[2, 1]) == pytest.approx(float(one), abs=1e-12)


def test_no_retrace_for_new_values_of_the_same_shape():
    rng = np.random.default_rng(3)

    def args():
        return rng.uniform(-1, 1, 5), rng.uniform(-20, 20, 5), 0.018, 9.7, rng.uniform(-3, 3, 5)

    swing(P, *args())  # a shape's first run: the plain loop (cold start, see _pack_this_time)
    swing(P, *args())  # its second: the packed kernel
    n = _swing_jit._cache_size()
    swing(P, *args())
    swing(P.replace(mu=0.007), *args())
    assert _swing_jit._cache_size() == n


def test_experiment2_static_equilibrium():
    alpha = np.deg2rad(-169.0)
    assert static_equilibrium(alpha) == pytest.approx(np.deg2rad(-11.0), abs=1e-12)
    assert static_equilibrium(alpha, theta_ref=6.0) == pytest.approx(
        np.deg2rad(-11.0) + 2 * np.pi, abs=1e-12
    )
    # released at rest from 24 deg with a weak grip: slides back towards -11 deg
    d = 0.01889
    th = float(rest_angle(P, np.deg2rad(24.0), 0.0, d, 9.7, alpha))
    lo, hi = rest_band(P, d, 9.7, alpha)
    assert lo - 1e-9 <= th <= hi + 1e-9
    assert hi - lo < np.deg2rad(2.0) and abs(th - np.deg2rad(-11.0)) < np.deg2rad(1.0)
    assert th > np.deg2rad(-11.0)  # it stops on the side it came from


def test_not_held_and_invalid_lanes():
    res = swing(P, [0.0, 0.0, np.nan, 0.0], 5.0, [0.018, P.d0, 0.018, 0.02], 9.7, 0.0)
    assert list(np.asarray(res.regime)) == [
        Regime.STICK,
        Regime.NOT_HELD,
        Regime.INVALID,
        Regime.NOT_HELD,
    ]
    assert np.isfinite(res.theta_f[0]) and np.all(np.isnan(np.asarray(res.theta_f[1:])))
    with pytest.raises(NotHeldError, match="d0"):
        rest_angle(P, 0.0, 5.0, P.d0, 9.7, 0.0)
    with pytest.raises(InvalidInputError, match="finite"):
        rest_angle(P, 0.0, np.nan, 0.018, 9.7, 0.0)
    with pytest.raises(InvalidInputError, match=">= 0"):
        rest_angle(P, 0.0, 1.0, -0.001, 9.7, 0.0)


@pytest.mark.parametrize("options, words", [
    ({"rtol": float("nan")}, r"rtol must be a tolerance in \(0, 1\), got nan"),
    ({"rtol": 0.0}, "rtol must be a tolerance"),
    ({"atol": -1e-8}, r"atol must be a tolerance in \(0, 1\), got -1e-08"),
    ({"max_steps": 0}, r"max_steps must be an integer in \[1, 1000000\], got 0"),
    ({"max_steps": 10**12}, "got 1000000000000"),
    ({"max_steps": 2.5}, "got 2.5"),
    ({"h_max": 0.0}, r"h_max must be a step bound > 0 s \(inf: none\), got 0.0"),
    ({"trace": "yes"}, "trace must be True or False, got 'yes'"),
])
def test_bad_integrator_settings_raise_instead_of_running(options, words):
    """A NaN tolerance ran (to a wrong angle), a budget of 10^12 steps allocated a trace of
    that size: each is refused with what is allowed, by swing and by rest_angle alike."""
    with pytest.raises(InvalidInputError, match=words):
        swing(P, 0.0, 5.0, 0.018, 9.7, 0.0, **options)
    if "trace" not in options:
        with pytest.raises(InvalidInputError, match=words):
            rest_angle(P, 0.0, 5.0, 0.018, 9.7, 0.0, **options)
    with pytest.raises(InvalidInputError, match=r"unknown option\(s\) \['rtl'\] of rest_angle"):
        rest_angle(P, 0.0, 5.0, 0.018, 9.7, 0.0, rtl=1e-6)


# -- derivatives -----------------------------------------------------------------------------

_SMOOTH = dict(  # away from regime switches: a plain stop, a stop against gravity, a creep
    theta0=np.array([0.2, -0.3, 0.0]),
    omega0=np.array([6.0, 9.0, 4.0]),
    d=np.array([0.0178, 0.0176, 0.0186]),
    g_p=np.array([0.0, 9.7, 9.7]),
    alpha=np.array([0.0, 2.5, 1.0]),
)


def test_derivatives_match_finite_differences():
    """d theta_f / d (omega0, d, mu, sigma_k, sigma_k_static) by jax.jvp vs central differences.

    Five groups of the three cases: group k carries the tangent (and the finite-difference step)
    of argument k only, so one jvp and two plain calls give all 15 derivatives.
    """
    opts = dict(rtol=1e-11, atol=1e-13)
    rep = lambda x: np.tile(np.asarray(x, float), 5)  # noqa: E731
    x0 = [
        rep(_SMOOTH["omega0"]),
        rep(_SMOOTH["d"]),
        rep([P.mu] * 3),
        rep([P.sigma_k] * 3),
        rep([1.2 * P.sigma_k] * 3),
    ]
    group = np.repeat(np.arange(5), 3)
    tangents = tuple((group == k).astype(float) for k in range(5))
    cond = {k: rep(_SMOOTH[k]) for k in ("theta0", "g_p", "alpha")}

    def theta_f(omega0, d, mu, sk, sks):
        params = P.replace(mu=mu, sigma_k=sk, sigma_k_static=sks)
        return swing_core(params, cond["theta0"], omega0, d, cond["g_p"], cond["alpha"], **opts)

    with jax.enable_x64(True):
        f = jax.jit(theta_f)
        regime = np.asarray(f(*x0).regime)
        assert list(regime[:3]) == [Regime.STICK, Regime.STICK, Regime.CREEP]
        _, deriv = jax.jit(lambda *x: jax.jvp(lambda *y: theta_f(*y).theta_f, x, tangents))(*x0)
        step = [1e-4 * np.abs(x) * t for x, t in zip(x0, tangents, strict=True)]
        hi = np.asarray(f(*(x + h for x, h in zip(x0, step, strict=True))).theta_f)
        lo = np.asarray(f(*(x - h for x, h in zip(x0, step, strict=True))).theta_f)
    deriv = np.asarray(deriv)
    fd = (hi - lo) / (2 * sum(step))
    np.testing.assert_allclose(deriv, fd, rtol=1e-5, atol=1e-7 * np.max(np.abs(fd)))
    # theta_f really depends on omega0 where the object sticks, not where it creeps into theta*
    assert np.all(np.abs(deriv[:2]) > 1e-3) and deriv[2] == 0.0
    assert np.all(np.abs(deriv[3:6]) > 1.0)  # and on d (rad/m) everywhere
    np.testing.assert_array_equal(deriv[12:], 0.0)  # the static level only decides


def test_creep_angle_is_the_closed_form():
    G = P.mass * 9.7 * P.r
    C = P.sigma_k * (P.d0 - 0.0186)
    res = swing(P, 0.0, 4.0, 0.0186, 9.7, 1.0)
    assert int(res.regime) == Regime.CREEP
    star = math.pi - math.asin(C / G) - 1.0
    assert float(res.theta_f) == pytest.approx(star, abs=1e-12)


def test_near_degenerate_creep_finishes_at_loose_tolerance():
    # gravity barely beats friction (C/G = 0.997): tolerance-limited steps used to hover near
    # theta* until max_steps (found by the friction fitter at rtol 1e-4)
    from jaxpivot import ObjectParams, Regime, swing

    args = (0.27067715707242035, -17.115860818323203, 0.0179, 5.95960485560399,
            -1.2444845037813161)
    loose = swing(ObjectParams.paper(), *args, rtol=1e-4, max_steps=4000)
    tight = swing(ObjectParams.paper(), *args, rtol=1e-10)
    assert int(loose.regime) in (Regime.STICK, Regime.CREEP)
    assert int(loose.n_steps) < 400
    assert abs(float(loose.theta_f) - float(tight.theta_f)) < 2e-3
