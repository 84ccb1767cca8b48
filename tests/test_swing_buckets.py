"""The public swing runs a concrete batch in its lane bucket (``jaxpivot.pivot.batching``):
batches of different sizes share one compiled program, a single case of any shape the 0-d one,
and every lane's result is the one it gets on its own."""

from __future__ import annotations

import numpy as np
import pytest
from swing_cases import random_swings

from jaxpivot.errors import InvalidInputError
from jaxpivot.kernels import store
from jaxpivot.pivot import dynamics
from jaxpivot.pivot.batching import chunked_bucket, to_lanes
from jaxpivot.pivot.params import ObjectParams

P = ObjectParams.paper()


@pytest.fixture
def fresh(monkeypatch):
    """The swing's jitted programs emptied and its first-run record cleared (a fresh process,
    the compilation cache still warm), the kernel store off (the jitted function itself)."""
    monkeypatch.setattr(store, "kernel_folder", lambda: None)
    monkeypatch.setattr(dynamics, "_SEEN", set())
    dynamics._swing_jit.clear_cache()
    yield
    dynamics._swing_jit.clear_cache()


def _cases(n, seed):
    """Random swings of the paper's object, every 8th a weak grip that creeps."""
    return random_swings(n, seed, weak_every=8, omega_max=21.0)


def _one_by_one(params, cases):
    """Each lane's swing on its own (the 0-d program), (theta_f, regime) arrays."""
    out = [dynamics.swing(params, *(c[i] for c in cases)) for i in range(len(cases[0]))]
    return (np.array([float(r.theta_f) for r in out]),
            np.array([int(r.regime) for r in out]))  # fmt: skip


def test_batches_of_one_bucket_share_one_program_with_each_lanes_own_result(fresh):
    results = {n: dynamics.swing(P, *_cases(n, n)) for n in (5, 37, 200)}  # all in 256 lanes
    assert dynamics._swing_jit._cache_size() == 1  # under 512 lanes no packing: one loop
    for n, got in results.items():
        assert got.theta_f.shape == got.regime.shape == (n,)
        theta, regime = _one_by_one(P, _cases(n, n))
        np.testing.assert_allclose(np.asarray(got.theta_f), theta, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(np.asarray(got.regime), regime)
    assert dynamics._swing_jit._cache_size() == 2  # and the 0-d program


def test_a_single_case_of_any_shape_runs_in_the_0d_program(fresh):
    shapes = [(), (1,), (1, 1)]
    got = [dynamics.rest_angle(P, np.full(s, 0.4), 3.0, 0.0179, 9.7, -2.9) for s in shapes]
    assert [g.shape for g in got] == shapes
    assert len({float(np.ravel(g)[0]) for g in got}) == 1
    assert dynamics._swing_jit._cache_size() == 1


def test_a_broadcast_batch_with_a_batched_parameter_keeps_its_shape(fresh):
    theta0, omega0 = np.linspace(-0.5, 0.5, 3)[:, None], np.array([-9.0, -3.0, 3.0, 9.0])
    mu = np.array([0.004, 0.006, 0.008, 0.01])
    got = dynamics.swing(P.replace(mu=mu), theta0, omega0, 0.0178, 9.7, -2.9)
    assert got.theta_f.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            one = dynamics.swing(P.replace(mu=float(mu[j])), float(theta0[i, 0]),
                                 float(omega0[j]), 0.0178, 9.7, -2.9)  # fmt: skip
            assert abs(float(got.theta_f[i, j]) - float(one.theta_f)) <= 1e-12


def test_inputs_that_do_not_broadcast_are_an_input_error():
    with pytest.raises(InvalidInputError, match=r"broadcast together.*\(3,\), \(4,\)"):
        dynamics.swing(P, np.zeros(3), np.zeros(4), 0.018, 9.7, 0.0)


def test_the_bucket_rule():
    assert [chunked_bucket(n, 2048) for n in (2, 256, 257, 1000, 4096, 4097, 10_000)] == \
        [256, 256, 512, 1024, 4096, 6144, 10240]  # fmt: skip
    vals, lanes = to_lanes([np.arange(3.0), np.ones((2, 3)), 7.0], (2, 3), chunk=2048, dead=0)
    assert lanes == 256 and [np.shape(v) for v in vals] == [(256,), (256,), ()]
    np.testing.assert_array_equal(vals[0][:6], [0, 1, 2, 0, 1, 2])
    assert np.isnan(vals[0][6:]).all() and (vals[1][6:] == 1.0).all() and vals[2] == 7.0
    assert to_lanes([np.ones(1), 2.0], (1,), chunk=2048)[1] == 1
    # the first ``full`` values fill the lanes even where they hold one value (the swing's five
    # conditions: one signature per bucket); later one-value inputs stay 0-d
    vals, _ = to_lanes([np.arange(3.0), 2.0, 7.0], (3,), chunk=2048, dead=0, full=2)
    assert [np.shape(v) for v in vals] == [(256,), (256,), ()] and (vals[1] == 2.0).all()
    with pytest.raises(ValueError, match="dead < full"):
        to_lanes([np.arange(3.0), 2.0], (3,), chunk=2048, dead=1, full=1)
