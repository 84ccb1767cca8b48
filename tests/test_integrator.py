"""Tests of the integrator's records and loops (jaxpivot.pivot._integrator, _runner).

The lanes are independent: packing stragglers into smaller batches, running in chunks or
recording a trace must give every lane exactly the result of the plain batched loop.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference import random_cases

from jaxpivot.pivot import _integrator as ig
from jaxpivot.pivot import _runner
from jaxpivot.pivot.dynamics import _broadcast, _setup
from jaxpivot.pivot.params import PARAM_FIELDS, ObjectParams

N = 2 * _runner.CHUNK + 300  # chunked (more than two chunks' worth) and packed
MAX_STEPS = 4000


def _start(n, seed=0):
    c = random_cases(np.random.default_rng(seed), n)
    p = ObjectParams(**{k: c[k] for k in PARAM_FIELDS})
    conds = (c["theta0"], c["omega0"] * p.transmission, c["d"], c["g_p"], c["alpha"])
    shape, conds, p = _broadcast(p, *conds)
    lanes, start, _ = _setup(p, *conds, np.inf)
    return lanes, start


@pytest.fixture(scope="module")
def finals():
    """The final State of N random lanes by the plain loop, packing, chunking and tracing."""
    step = partial(ig.step, rtol=1e-6, atol=1e-8, h_max=np.inf, max_steps=MAX_STEPS)
    with jax.enable_x64(True):
        lanes, start = _start(N)
        plain = jax.jit(lambda s, c: _runner._loop(step, s, c, MAX_STEPS))(start, lanes)
        packed = jax.jit(lambda s, c: _runner.run(step, s, c, MAX_STEPS, N))(start, lanes)
        chunked = jax.jit(lambda s, c: _runner.run_chunked(step, s, c, MAX_STEPS, N))(start, lanes)
        traced, bufs = jax.jit(lambda s, c: _runner.run_traced(step, s, c, 60))(
            jax.tree_util.tree_map(lambda x: x[:64], start),
            jax.tree_util.tree_map(lambda x: x[:64], lanes))
    return start, plain, packed, chunked, traced, bufs


def test_state_is_a_pytree_of_lanes(finals):
    start, plain, *_ = finals
    assert isinstance(plain, ig.State) and plain._fields == ig.State._fields
    for name in ig.State._fields:
        a, b = getattr(start, name), getattr(plain, name)
        assert a.shape == b.shape == (N,) and a.dtype == b.dtype, name
    assert start.theta.dtype == jnp.float64 and start.regime.dtype == start.n.dtype == jnp.int32
    # every lane finished: stuck, crept, or done from the start (no lane still running)
    assert not np.any(np.asarray(ig.live(plain, MAX_STEPS)))
    assert np.all(np.asarray(plain.regime) >= 0)


def test_packing_and_chunking_do_not_change_any_lane(finals):
    _, plain, packed, chunked, *_ = finals
    for name in ig.State._fields:
        ref = np.asarray(getattr(plain, name))
        for other in (packed, chunked):
            np.testing.assert_array_equal(np.asarray(getattr(other, name)), ref, err_msg=name)


def test_trace_ends_where_the_loop_ends(finals):
    start, plain, _, _, traced, (t, theta, omega) = finals
    done = np.asarray(traced.regime) >= 0  # lanes that finished within the traced 60 steps
    assert done.sum() > 32
    for name in ("theta", "t", "regime", "n"):
        np.testing.assert_array_equal(np.asarray(getattr(traced, name))[done],
                                      np.asarray(getattr(plain, name))[:64][done], err_msg=name)
    assert t.shape == theta.shape == omega.shape == (64, 61)
    np.testing.assert_array_equal(np.asarray(theta)[:, 0], np.asarray(start.theta)[:64])
    np.testing.assert_array_equal(np.asarray(theta)[:, -1], np.asarray(traced.theta))
    assert np.all(np.diff(np.asarray(t), axis=1) >= 0)  # time never runs backwards


def test_idle_lanes_do_not_change(finals):
    """A step leaves finished lanes exactly as they are (only live lanes advance)."""
    _, plain, *_ = finals
    with jax.enable_x64(True):
        lanes, _ = _start(N)
        again = ig.step(plain, lanes, rtol=1e-6, atol=1e-8, h_max=np.inf, max_steps=MAX_STEPS)
    for name in ig.State._fields:
        np.testing.assert_array_equal(np.asarray(getattr(again, name)),
                                      np.asarray(getattr(plain, name)), err_msg=name)
