"""Tests of jaxpivot.action.qlearning: the paper's tabular Q-learning of the pivoting action."""

import math

import numpy as np
import pytest

from jaxpivot.action.qlearning import _step, learn
from jaxpivot.action.solve import solve_action, solve_actions
from jaxpivot.pivot.dynamics import rest_angle, swing
from jaxpivot.pivot.params import ObjectParams

P = ObjectParams.paper()
SCENARIOS = {
    "exp1": (math.radians(6), 0.0, 9.8, math.radians(-90)),
    "exp2": (math.radians(24), 0.0, 9.7, math.radians(-169)),
    "exp3": (math.radians(70), math.radians(90), 9.8, math.radians(-70)),
}


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_scenarios_succeed_and_resimulate(scenario):
    t0, td, g, al = SCENARIOS[scenario]
    out = learn(P, t0, td, g, al, seed=3)
    a = out.action
    assert a.feasible and a.method == "qlearning"
    assert np.sign(a.omega0) == np.sign(td - t0)
    th = float(rest_angle(P, t0, a.omega0, a.d, g, al))
    assert abs(th - td) <= 0.05 and th == pytest.approx(a.theta_f, abs=1e-9)
    i = a.info
    assert 1 <= i["episodes_to_first_success"] <= i["episodes_to_stable"] <= a.episodes
    assert a.rollouts == a.episodes <= 2 * i["n_actions"] + 100
    assert 0 <= i["time_to_first_success"] <= i["time_to_stable"] <= i["wall_time"]
    # the greedy action's value rose above the optimistic start
    assert out.result.q.max() > 0.99


def test_seeded_and_reproducible():
    t0, td, g, al = SCENARIOS["exp2"]
    a, b = (learn(P, t0, td, g, al, seed=11).action for _ in range(2))
    assert (a.d, a.omega0, a.episodes) == (b.d, b.omega0, b.episodes)
    assert a.info["episodes_to_first_success"] == b.info["episodes_to_first_success"]


def test_mirroring_is_exact():
    rng = np.random.default_rng(4)
    t0, w, al = rng.uniform(-2, 2, 64), rng.uniform(0, 21, 64), rng.uniform(-np.pi, np.pi, 64)
    a = swing(P, t0, w, 0.0175, 9.8, al)
    b = swing(P, -t0, -w, 0.0175, 9.8, -al)
    np.testing.assert_allclose(np.asarray(b.theta_f), -np.asarray(a.theta_f), atol=1e-9)
    np.testing.assert_array_equal(np.asarray(a.regime), np.asarray(b.regime))


def test_sequential_batch_one_and_solve_action_dispatch():
    t0, td, g, al = SCENARIOS["exp3"]
    a = solve_action(
        P,
        t0,
        td,
        g,
        al,
        method="qlearning",
        batch=1,
        omega_step=0.5,
        d_set=[0.0171, 0.0175],
        patience=10,
    )
    assert a.feasible and a.info["n_actions"] == 2 * 43
    assert abs(float(rest_angle(P, t0, a.omega0, a.d, g, al)) - td) <= 0.05


def test_infeasible_explores_everything_and_reports_nearest():
    t0, td, g, al = SCENARIOS["exp1"]
    a = learn(P, t0, td, g, al, d_set=[0.0179], omega_step=0.5).action
    assert not a.feasible and "nearest" in a.reason
    assert math.degrees(a.theta_f) == pytest.approx(-52.69, abs=0.05)
    assert 2 * 43 + 100 <= a.episodes < 2 * 43 + 100 + 32  # the budget, in batches of 32


def test_agrees_with_grid_on_random_tasks():
    rng = np.random.default_rng(7)
    n = 48
    t0 = rng.uniform(-np.pi, np.pi, n)
    td, g, al = (
        t0 + rng.uniform(-1.5, 1.5, n),
        rng.uniform(0, 9.81, n),
        rng.uniform(-np.pi, np.pi, n),
    )
    q = solve_actions(P, t0, td, g, al, method="qlearning", omega_step=0.25, batch=64, patience=64)
    grid = solve_actions(P, t0, td, g, al, method="grid", grid_step=0.25)  # the same action set
    assert 5 < grid.feasible.sum() < n - 5
    np.testing.assert_array_equal(q.feasible, grid.feasible)
    th = np.asarray(rest_angle(P, t0, q.omega0, q.d, g, al))
    assert np.all(np.abs(th - td)[q.feasible] <= 0.05)


def test_no_retrace_for_new_values_of_the_same_shape():
    t0, td, g, al = SCENARIOS["exp2"]
    learn(P, t0, td, g, al, seed=1, omega_step=0.3)  # this shape is traced at most once here
    n = _step._cache_size()
    assert n >= 1
    learn(
        P.replace(mu=0.006),
        t0 + 0.02,
        td,
        g - 0.2,
        al + 0.01,
        seed=2,
        epsilon=0.2,
        learning_rate=0.3,
        omega_step=0.3,
    )
    assert _step._cache_size() == n
