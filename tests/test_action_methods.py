"""Action methods as objects (jaxpivot.action.methods), the action status, and the input checks
of the action solvers: objects equal to their names, options that do not apply, bad values."""

import dataclasses
import math

import numpy as np
import pytest

from jaxpivot.action.methods import Grid, QLearning, Refine, Robust, resolve_method
from jaxpivot.action.noise import NoiseModel, noise_scales
from jaxpivot.action.qlearning import learn
from jaxpivot.action.robust import success_probability
from jaxpivot.action.solve import _search_jit, solve_action, solve_actions
from jaxpivot.action.types import ActionStatus
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.params import ObjectParams

P = ObjectParams.paper()
EXP2 = (math.radians(24), 0.0, 9.7, math.radians(-169))  # theta0, theta_d, g_p, alpha
EXP3 = (math.radians(70), math.radians(90), 9.8, math.radians(-70))
FIELDS = ("d", "omega0", "theta_f", "feasible", "margin", "interval", "success_probability")


def same(a, b):
    return all(getattr(a, f) == getattr(b, f) for f in FIELDS)


@pytest.mark.parametrize(
    "obj, name, kwargs",
    [
        (Refine(), "refine", {}),
        (Grid(), "grid", {}),
        (Grid(grid_step=0.1), "grid", dict(grid_step=0.1)),
        (Refine(grid_step=1.0, max_iter=12), "refine", dict(grid_step=1.0, max_iter=12)),
        (Robust(), "robust", {}),
        (Robust(NoiseModel.paper().replace(speed=0.1), 32), "robust",
         dict(noise=NoiseModel.paper().replace(speed=0.1), n_samples=32)),
    ],
)  # fmt: skip
def test_objects_equal_their_names(obj, name, kwargs):
    a = solve_action(P, *EXP3, method=obj, seed=3)
    b = solve_action(P, *EXP3, method=name, seed=3, **kwargs)
    assert a.feasible and a.method == name and same(a, b)


def test_qlearning_object_equals_name_and_learn():
    a = solve_action(P, *EXP2, method=QLearning(omega_step=0.5, patience=20), seed=4)
    b = solve_action(P, *EXP2, method="qlearning", omega_step=0.5, patience=20, seed=4)
    c = learn(P, *EXP2, seed=4, method=QLearning(omega_step=0.5), patience=20).action
    assert a.feasible and a.method == "qlearning"
    for x in (b, c):
        assert same(a, x) and a.episodes == x.episodes
    # keywords on an object replace its fields
    assert resolve_method(QLearning(epsilon=0.3), patience=5) == QLearning(0.3, patience=5)


def test_defaults_are_todays():
    assert (Refine().grid_step, Refine().max_iter, Grid().grid_step) == (1.5, 16, 0.05)
    r = Robust()
    assert r.noise == NoiseModel.paper() and (r.n_samples, r.n_cand, r.n_final) == (64, 5, 4)
    assert noise_scales(r.noise) == (0.0005, 0.05, NoiseModel.paper().reading_std)
    q = QLearning()
    assert (q.epsilon, q.omega_step, q.learning_rate, q.q_init) == (0.1, 0.1, 0.5, 0.99)
    assert (q.batch, q.max_episodes, q.patience) == (32, None, 100)
    assert q.episode_budget(10) == 120 and QLearning(max_episodes=7).episode_budget(10) == 7
    assert resolve_method("robust", n_samples=None, grid_step=None) == Robust()  # None: default


@pytest.mark.parametrize(
    "method, option, value",
    [
        ("refine", "epsilon", 0.3),
        ("grid", "noise", NoiseModel.paper()),
        ("grid", "max_iter", 3),
        ("qlearning", "grid_step", 0.5),
        ("qlearning", "n_samples", 10),
        ("robust", "omega_step", 0.5),
        (Refine(), "n_samples", 10),
    ],
)
def test_an_option_that_does_not_apply_raises(method, option, value):
    name = method if isinstance(method, str) else method.name
    for fn in (solve_action, solve_actions):
        with pytest.raises(InvalidInputError, match=rf"{option}.*{name!r}.*takes") as err:
            fn(P, *EXP2, method=method, **{option: value})
        # the message lists what the method does take
        fields = [f.name for f in dataclasses.fields(resolve_method(method))]
        assert all(f in str(err.value) for f in fields)


def test_learn_refuses_other_methods_options():
    with pytest.raises(InvalidInputError, match="grid_step"):
        learn(P, *EXP2, grid_step=0.5)
    with pytest.raises(InvalidInputError, match="QLearning"):
        learn(P, *EXP2, method=Refine())


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Robust(n_samples=0), "n_samples"),
        (lambda: Robust(n_samples=-5), "n_samples"),
        (lambda: Robust(n_samples=2.5), "n_samples"),
        (lambda: Robust(n_samples=math.nan), "n_samples"),
        (lambda: Robust(n_samples=10**9), r"Robust.n_samples must be in \[1, 1000000\]"),
        (lambda: success_probability(P, *EXP3, 0.0175, 12.0, n_samples=10**9),
         r"n_samples must be an integer in \[1, 1000000\], got 1000000000"),
        (lambda: success_probability(P, *EXP3, 0.0175, 12.0, seed="s"), "seed must be an integer"),
        (lambda: Robust(n_cand=0), "n_cand"),
        (lambda: Robust(noise="paper"), "NoiseModel"),
        (lambda: Robust(noise=NoiseModel.paper().replace(friction=0.1)), "friction"),
        (lambda: QLearning(epsilon=1.5), r"epsilon.*\[0, 1\]"),
        (lambda: QLearning(epsilon=-0.1), "epsilon"),
        (lambda: QLearning(epsilon=math.nan), "epsilon"),
        (lambda: QLearning(learning_rate=0.0), "learning_rate"),
        (lambda: QLearning(q_init=1.0), "q_init"),
        (lambda: QLearning(batch=0), "batch"),
        (lambda: QLearning(max_episodes=0), "max_episodes"),
        (lambda: QLearning(patience=-1), "patience"),
        (lambda: QLearning(omega_step="x"), "omega_step"),
        (lambda: Refine(grid_step=0.0), "grid_step"),
        (lambda: Refine(grid_step=math.inf), "grid_step"),
        (lambda: Refine(max_iter=True), "max_iter"),
        (lambda: Grid(grid_step=-0.05), "grid_step"),
        (lambda: resolve_method("magic"), "method"),
        (lambda: resolve_method(42), "method"),
    ],
)
def test_bad_option_values_raise_at_construction(make, match):
    with pytest.raises(InvalidInputError, match=match):
        make()


def test_values_are_normalised():
    q = QLearning(epsilon=np.float32(0.25), batch=np.int64(8), patience=4.0)
    assert type(q.epsilon) is float and type(q.batch) is int and type(q.patience) is int


def test_robust_noise_fields_used_and_friction_refused():
    t0, td, g, al = EXP3
    base = success_probability(P, t0, td, g, al, 0.0175, 12.0, n_samples=64, noise=None)
    other = NoiseModel.paper().replace(direction=0.2, theta_f=0.3)  # not sampled here
    assert success_probability(P, t0, td, g, al, 0.0175, 12.0, n_samples=64, noise=other) == base
    wider = NoiseModel.paper().replace(speed=0.3)
    assert success_probability(P, t0, td, g, al, 0.0175, 12.0, n_samples=64, noise=wider) != base
    with pytest.raises(InvalidInputError, match="friction"):
        success_probability(P, t0, td, g, al, 0.0175, 12.0, noise=wider.replace(friction=0.1))
    with pytest.raises(InvalidInputError, match="n_samples"):
        success_probability(P, t0, td, g, al, 0.0175, 12.0, n_samples=0)


def test_negative_g_p_is_an_input_error():
    t0, td, g, al = EXP2
    with pytest.raises(InvalidInputError, match=r"g_p.*>= 0"):
        solve_action(P, t0, td, -9.7, al)
    a = solve_actions(P, t0, td, np.array([g, -g, g]), al)
    np.testing.assert_array_equal(a.status, [0, 2, 0])
    assert not a.feasible[1] and a.action(1).reason == "invalid input"
    assert a.omega0[0] == a.omega0[2] == solve_action(P, t0, td, g, al).omega0


def test_action_status_codes():
    assert [int(s) for s in ActionStatus] == [0, 1, 2]
    assert [s.reason for s in ActionStatus] == ["", "infeasible", "invalid input"]
    a = solve_actions(P, *EXP2)
    assert a.status == ActionStatus.FEASIBLE and ActionStatus(int(a.status)).reason == ""


def test_method_object_shares_the_compiled_search():
    solve_action(P, *EXP2, method="refine")
    n = _search_jit._cache_size()
    solve_action(P, EXP2[0] + 0.01, *EXP2[1:], method=Refine())
    assert _search_jit._cache_size() == n


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--method", "robust", "--samples", "0"], "--samples"),
        (["--method", "robust", "--samples", "-5"], "--samples"),
        (["--grid-step", "0"], "--grid-step"),
        (["--method", "refine", "--samples", "10"], "--samples"),
        (["--method", "qlearning", "--grid-step", "0.2"], "--grid-step"),
        (["--g-p", "-9.7"], "--g-p"),
    ],
)
def test_cli_bad_method_options_exit_2(capsys, argv, match):
    from jaxpivot.cli.app import main

    assert main(["action", "--scenario", "exp2", *argv]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
