"""Tests of jaxpivot.action.solve (grid, refine, robust) and jaxpivot.action.robust."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxpivot.action import _search
from jaxpivot.action.noise import NoiseModel
from jaxpivot.action.robust import success_probability
from jaxpivot.action.solve import _search_jit, solve_action, solve_actions
from jaxpivot.errors import InfeasibleActionError, InvalidInputError, NotHeldError
from jaxpivot.pivot.dynamics import rest_angle
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams

P = ObjectParams.paper()
DELTA = 0.05
# the paper's experiments (sec. VI-B): g_p m/s^2, alpha, theta0, theta_d (rad)
SCENARIOS = {
    "exp1": (9.8, math.radians(-90), math.radians(6), 0.0),
    "exp2": (9.7, math.radians(-169), math.radians(24), 0.0),
    "exp3": (9.8, math.radians(-70), math.radians(70), math.radians(90)),
}


def task(name):
    g, a, t0, td = SCENARIOS[name]
    return t0, td, g, a


@pytest.fixture(scope="module")
def solved():
    return {
        (m, s): solve_action(P, *task(s), method=m)
        for m in ("refine", "grid", "robust")
        for s in SCENARIOS
    }


@pytest.mark.parametrize("method", ["refine", "grid", "robust"])
@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_scenarios_land_within_delta(solved, method, scenario):
    a = solved[(method, scenario)]
    t0, td, g, al = task(scenario)
    assert a.feasible and a.method == method
    assert np.sign(a.omega0) == np.sign(td - t0) and abs(a.omega0) <= 21.0
    assert a.d in PAPER_FINGER_DISTANCES
    th = float(rest_angle(P, t0, a.omega0, a.d, g, al))
    assert abs(th - td) <= DELTA
    assert th == pytest.approx(a.theta_f, abs=1e-6)
    assert a.interval[0] <= a.omega0 <= a.interval[1] and a.margin > 0
    if method == "refine":
        assert abs(th - td) <= 1e-4


def test_exp1_needs_the_tightest_fingers(solved):
    # with one lumped sigma_k, at the paper's 1.79 cm the object cannot rest near 0 deg
    assert solved[("refine", "exp1")].d == 0.0171
    a = solve_action(P, *task("exp1"), d_set=[0.0179])
    assert not a.feasible and a.margin == 0
    assert math.degrees(a.theta_f) == pytest.approx(-52.69, abs=0.05)  # the rest band's edge
    assert "nearest theta_f" in a.reason and "0.0179" in a.reason
    with pytest.raises(InfeasibleActionError, match="nearest"):
        a.raise_if_infeasible()
    b = solve_action(P, *task("exp1"), d_set=[0.0179], method="grid")
    assert not b.feasible and b.theta_f == pytest.approx(a.theta_f, abs=1e-6)


def random_tasks(n, seed=0):
    rng = np.random.default_rng(seed)
    t0 = rng.uniform(-np.pi, np.pi, n)
    return (
        t0,
        t0 + rng.uniform(-1.5, 1.5, n),
        rng.uniform(0, 9.81, n),
        rng.uniform(-np.pi, np.pi, n),
    )


def test_grid_and_refine_agree_on_random_tasks():
    t0, td, g, al = random_tasks(128)
    grid = solve_actions(P, t0, td, g, al, method="grid", grid_step=0.15)
    ref = solve_actions(P, t0, td, g, al, method="refine")
    assert 20 < grid.feasible.sum() < 108  # a mix
    # they agree, except where refine finds a success interval narrower than the grid step
    # (a jump of theta_f(omega0) just past theta_d - delta: a real but fragile success)
    differ = grid.feasible != ref.feasible
    assert differ.sum() <= 2
    assert np.all(ref.feasible[differ])
    assert np.all((ref.interval_hi - ref.interval_lo)[differ] < 0.15)
    for a in (grid, ref):
        th = np.asarray(rest_angle(P, t0, a.omega0, a.d, g, al))
        assert np.all(np.abs(th - td)[a.feasible] <= DELTA)
        np.testing.assert_allclose(th, a.theta_f, atol=1e-6)
    # refine hits theta_d within 1e-4 wherever its success interval holds an exact hit
    err = np.abs(ref.theta_f - td)
    assert np.mean(err[ref.feasible] <= 1e-4) > 0.8
    (odd,) = np.nonzero(ref.feasible & (err > 1e-4))
    if odd.size:
        u = np.linspace(0.0, 1.0, 64)
        w = ref.interval_lo[odd, None] + (ref.interval_hi - ref.interval_lo)[odd, None] * u
        th = np.asarray(
            rest_angle(P, t0[odd, None], w, ref.d[odd, None], g[odd, None], al[odd, None])
        )
        e = th - td[odd, None]
        assert np.all((e > 0).all(axis=1) | (e < 0).all(axis=1))  # no sign change: no hit
    # infeasible tasks report the nearest theta_f: never nearer than what the grid saw
    inf = ~ref.feasible
    assert np.all(np.abs(ref.theta_f - td)[inf] > DELTA)


def test_refine_derivative_matches_finite_differences():
    t0, td, g, al = task("exp2")
    with jax.enable_x64(True):
        w = jnp.array([11.0, 13.0, 15.0, 16.5], dtype=jnp.float64)
        d = jnp.array([0.0183, 0.0179, 0.0171, 0.0171], dtype=jnp.float64)

        def e(w):
            return _search.oriented_error(
                P, t0, td, -1.0, g, al, d, w, dict(rtol=1e-10, atol=1e-12, max_steps=20000)
            )[0]

        _, de = jax.jvp(e, (w,), (jnp.ones_like(w),))
        h = 1e-5
        fd = (e(w + h) - e(w - h)) / (2 * h)
    np.testing.assert_allclose(np.asarray(de), np.asarray(fd), rtol=1e-4)
    assert np.all(np.asarray(de) > 0)


def test_robust_at_least_as_likely_as_refine_on_fresh_samples(solved):
    for s in SCENARIOS:
        rob, ref = solved[("robust", s)], solved[("refine", s)]
        assert 0 < rob.success_probability <= 1
        fresh = [
            success_probability(P, *task(s), a.d, a.omega0, n_samples=1920, seed=12345)
            for a in (rob, ref)
        ]
        # same fresh draws for both (common random numbers); 0.015 ~ one standard error
        assert fresh[0] >= fresh[1] - 0.015, (s, fresh)


def test_robust_noise_model_changes_choice_and_validates():
    t0, td, g, al = task("exp3")
    quiet = solve_action(
        P,
        t0,
        td,
        g,
        al,
        method="robust",
        noise=NoiseModel(finger_distance=0.0, speed=0.0, theta0=0.0),
    )
    assert quiet.success_probability == 1.0
    with pytest.raises(InvalidInputError, match="finger_distance"):
        NoiseModel(finger_distance=-1.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(theta0=math.nan), "theta0"),
        (dict(d_set=[0.0171, 0.019]), "d0"),
        (dict(omega_max=0.0), "omega_max"),
        (dict(delta=-0.1), "delta"),
        (dict(method="magic"), "method"),
        (dict(d_range=(0.018, 0.017)), "d_range"),
        (dict(seed="a"), "seed must be an integer, got 'a'"),
        (dict(d_range=(0.015, 0.018), n_d=10**9), r"n_d \(finger distances searched in "
                                                   r"d_range\) must be an integer in \[1, 1000\]"),
        (dict(d_range=(0.015, 0.018), n_d=2.5), "got 2.5"),
        (dict(seed=1.5, method="robust"), "seed must be an integer, got 1.5"),
    ],
)
def test_bad_input_raises(kwargs, match):
    t0, td, g, al = task("exp2")
    args = dict(theta0=t0, theta_d=td, g_p=g, alpha=al)
    args.update({k: kwargs.pop(k) for k in list(kwargs) if k in args})
    with pytest.raises(InvalidInputError, match=match):
        solve_action(P, args["theta0"], args["theta_d"], args["g_p"], args["alpha"], **kwargs)


def test_d_at_d0_is_not_held_error():
    with pytest.raises(NotHeldError, match="0.0189"):
        solve_action(P, *task("exp2"), d_set=[0.0189])


def test_batch_never_raises_and_keeps_shape():
    t0, td, g, al = task("exp2")
    theta0 = np.array([[t0, math.nan], [t0, t0]])
    theta_d = np.array([[td, td], [td, math.radians(-120)]])
    a = solve_actions(P, theta0, theta_d, g, al)
    assert a.shape == (2, 2)
    np.testing.assert_array_equal(a.status, [[0, 2], [0, 1]])
    np.testing.assert_array_equal(a.feasible, [[True, False], [True, False]])
    assert a.action(1).reason == "invalid input" and a.action(3).reason == "infeasible"
    assert a.omega0[0, 0] == pytest.approx(solve_action(P, t0, td, g, al).omega0, abs=1e-9)


def test_array_params_match_single_solves():
    t0, td, g, al = task("exp3")
    sig = np.array([11.0, 11.976])
    a = solve_actions(P.replace(sigma_k=sig), t0, td, g, al)
    for i, s in enumerate(sig):
        b = solve_action(P.replace(sigma_k=float(s)), t0, td, g, al)
        assert a.omega0[i] == pytest.approx(b.omega0, abs=1e-8) and a.d[i] == b.d


def test_continuous_range_and_custom_set():
    t0, td, g, al = task("exp2")
    a = solve_action(P, t0, td, g, al, d_range=(0.0170, 0.0180), n_d=5)
    assert a.feasible and 0.0170 <= a.d <= 0.0180
    b = solve_action(P, t0, td, g, al, d_set=[0.0183])
    assert b.feasible and b.d == 0.0183


def test_no_retrace_for_new_values_of_the_same_shape():
    t0, td, g, al = task("exp2")
    solve_action(P, t0, td, g, al)
    n = _search_jit._cache_size()
    solve_action(
        P.replace(mu=0.006), t0 + 0.01, td - 0.02, g - 0.1, al + 0.01, omega_max=20.0, delta=0.04
    )
    assert _search_jit._cache_size() == n


def test_cli_action(capsys):
    from jaxpivot.cli.app import main

    assert main(["action", "--scenario", "exp2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["feasible"] and abs(out["error"]) <= 1e-4
    assert main(["action", "--scenario", "exp1", "--d-set", "0.0179"]) == 1
    assert "infeasible" in capsys.readouterr().err
    assert main(["action", "--scenario", "exp1", "--omega-max", "-1"]) == 2
    assert main(["action", "--theta0-deg", "6"]) == 2
    assert "missing" in capsys.readouterr().err


def test_infeasible_reason_prints_no_negative_zero():
    # the nearest action of this task is omega0 = -0.0 (the object slides away from theta_d under
    # gravity whatever the push); its reason must read "omega0=0.000", not "-0.000"
    a = solve_action(P, 0.0, -0.0601, 9.81, np.deg2rad(-90), d_set=[0.0187])
    assert not a.feasible and a.omega0 == 0.0
    assert "omega0=0.000 rad/s" in a.reason and "-0.000" not in a.reason
