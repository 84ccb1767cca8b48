"""The stop's calls on host threads (``jaxpivot.kernels.threads``): the same results whatever
the thread count, errors and interrupts handed to the caller, bad settings refused."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from jaxpivot.errors import InvalidInputError
from jaxpivot.kernels import threads
from jaxpivot.pivot.forcing import Forcing
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.pivot.stop import stop_swing

P = ObjectParams.paper()


def _batch(n=1100):
    """A batch of several 256-lane calls (releases spread, so the calls' loops differ)."""
    fo = Forcing.line_brake(9.7, np.deg2rad(-169), (0.0, 1.5), 0.0, 0.08, K=64)
    th = np.linspace(0.2, 0.5, n)
    d = np.linspace(0.0172, 0.0186, n)
    tr = np.linspace(0.0, 0.06, n)[::-1].copy()
    return fo, th, d, tr


@pytest.mark.parametrize("text", ["0", "-2", "two", "1.5"])
def test_a_bad_thread_setting_is_refused(monkeypatch, text):
    monkeypatch.setenv("JAXPIVOT_THREADS", text)
    with pytest.raises(InvalidInputError, match="JAXPIVOT_THREADS must be a whole number >= 1"):
        threads.thread_count()


def test_the_thread_count_is_the_setting_or_the_cores(monkeypatch):
    monkeypatch.setenv("JAXPIVOT_THREADS", " 3 ")
    assert threads.thread_count() == 3
    monkeypatch.delenv("JAXPIVOT_THREADS")
    cores = len(os.sched_getaffinity(0))
    assert threads.thread_count() == max(1, min(cores, threads.MAX_THREADS))


def test_a_stop_batch_gives_the_same_bits_on_one_thread_and_on_several(monkeypatch):
    """Each call is the same executable on the same lanes, so the thread count changes no bit
    (both computed in this run)."""
    fo, th, d, tr = _batch()
    monkeypatch.setenv("JAXPIVOT_THREADS", "1")
    one = stop_swing(P, th, d, fo, tr)
    monkeypatch.setenv("JAXPIVOT_THREADS", "3")
    names = set()
    real = threads.map_calls

    def spy(fn, items):
        def named(x):
            names.add(threading.current_thread().name)
            return fn(x)

        return real(named, items)

    monkeypatch.setattr(threads, "map_calls", spy)
    many = stop_swing(P, th, d, fo, tr)
    assert len(names) >= 2, names  # the calls did run on worker threads
    assert all(n.startswith("jaxpivot-calls") for n in names)
    for a, b in zip(one, many, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert np.isfinite(np.asarray(one.theta_f)).all()


def test_results_come_back_in_order_with_the_callers_64_bit_setting(monkeypatch):
    import jax
    import jax.numpy as jnp

    monkeypatch.setenv("JAXPIVOT_THREADS", "2")
    with jax.enable_x64(True):
        out = threads.map_calls(lambda x: jnp.asarray(x, float) * 2, range(7))
    assert [float(x) for x in out] == [0, 2, 4, 6, 8, 10, 12]
    assert all(x.dtype == jnp.float64 for x in out)
    with jax.enable_x64(False):
        out = threads.map_calls(lambda x: jnp.asarray(x, float), range(3))
    assert all(x.dtype == jnp.float32 for x in out)


def test_an_error_is_raised_in_the_caller_and_the_calls_not_started_are_cancelled(monkeypatch):
    monkeypatch.setenv("JAXPIVOT_THREADS", "2")
    gate, started = threading.Event(), []

    def fn(x):
        started.append(x)
        if x == 0:
            raise ValueError("call 0 failed")
        gate.wait(10)
        return x

    with pytest.raises(ValueError, match="call 0 failed"):
        threads.map_calls(fn, range(20))
    gate.set()
    # the failing call, the one the other worker held, at most one the first worker took
    # before the cancel: never the other 17
    assert len(started) <= 3, started


def test_batches_of_any_size_share_one_pool_and_a_new_count_replaces_it(monkeypatch):
    monkeypatch.setenv("JAXPIVOT_THREADS", "3")
    threads.map_calls(lambda x: x, range(2))
    pool = threads._POOL[2]
    for n in (5, 2, 7):  # batches smaller and larger than the pool
        assert threads.map_calls(lambda x: x * 2, range(n)) == [2 * x for x in range(n)]
        assert threads._POOL[2] is pool
    monkeypatch.setenv("JAXPIVOT_THREADS", "2")
    threads.map_calls(lambda x: x, range(2))
    assert threads._POOL[2] is not pool and threads._POOL[1] == 2
    assert pool._shutdown  # the old pool's idle threads end


def test_a_forked_child_gets_a_pool_of_its_own(monkeypatch):
    monkeypatch.setenv("JAXPIVOT_THREADS", "2")
    pool = threads._pool(2)
    assert threads._pool(2) is pool
    monkeypatch.setattr(os, "getpid", lambda: -1)  # what a child sees: another pid
    child = threads._pool(2)
    assert child is not pool
    assert threads.map_calls(lambda x: x + 1, [1, 2]) == [2, 3]


def test_the_batched_rnea_gives_the_same_torques_on_one_thread_and_on_two(monkeypatch):
    """``timing.torque``'s RNEA over a pool of Pinocchio datas: each sample alone, so the
    thread count changes no bit; and each is the per-sample RNEA."""
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.timing import torque

    robot = shared_robot()
    rng = np.random.default_rng(4)
    q, qd, qdd = (rng.uniform(-1, 1, (300, robot.nq)) for _ in range(3))
    monkeypatch.setenv("JAXPIVOT_THREADS", "1")
    one = torque._rnea(robot, q, qd, qdd)
    monkeypatch.setenv("JAXPIVOT_THREADS", "2")
    two = torque._rnea(robot, q, qd, qdd)
    assert torque._POOLS[id(robot.pin_model)][2] == 2  # the pool was made for two threads
    np.testing.assert_array_equal(one, two)
    ref = np.array([robot.inverse_dynamics(*x) for x in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(two, ref, rtol=0, atol=1e-9)
