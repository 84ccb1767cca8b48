"""Compiling the stop model ahead, and every batch run in calls of one compiled stop kernel
(issues 15, 29): same results, one compilation."""

from __future__ import annotations

import subprocess
import sys
import threading

import jax
import numpy as np
import pytest
from swing_cases import random_swings

from jaxpivot.errors import InvalidInputError
from jaxpivot.kernels import pending as _pending
from jaxpivot.pivot import _stop_kernels as kernels
from jaxpivot.pivot import _stop_model as _model
from jaxpivot.pivot import stop
from jaxpivot.pivot.forcing import Forcing
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.pivot.stop import _stop_jit, stop_swing, stop_trace
from jaxpivot.sweeps.ahead import compile_ahead

P = ObjectParams.paper()
K = 4096  # a table size no other test uses, so its kernels start uncompiled here


def _forcing(K=K):
    return Forcing.line_brake(9.7, np.deg2rad(-169), (0.0, 1.5), 0.0, 0.08, K=K)


def _cases(n):
    return np.linspace(0.2, 0.5, n), np.linspace(0.0172, 0.0186, n), np.full(n, 0.01)


@pytest.fixture()
def cold(monkeypatch):
    """The kernel record of a fresh process (compiled programs stay in JAX's cache), with the
    kernel store off: these tests count ``_stop_jit``'s own compilations (the store's are
    tested in tests/test_kernel_store.py)."""
    from jaxpivot import cache

    monkeypatch.setattr(cache, "_KERNELS", [None])
    kernels.reset()
    yield
    kernels.reset()


def test_a_batch_of_any_size_runs_in_the_one_compiled_kernel(cold):
    """The stop's three kernels are compiled once (KERNEL_LANES lanes each) and every batch
    runs in calls of them, its lanes sorted on the host after the start: a small batch, a
    large one and a permuted one give the results of their lanes run one at a time."""
    fo = _forcing()
    th, d, tr = _cases(300)
    stop_swing(P, th, d, fo, tr)  # compiles the kernels of this table
    n_compiled = lambda: sum(f._cache_size() for f in (  # noqa: E731
        _model._start_jit, _stop_jit, _model._final_jit))
    before = n_compiled()
    th, d, tr = _cases(3000)
    tr = tr + np.linspace(0.0, 0.05, 3000)[::-1]  # releases out of order: sorted on the host
    big = stop_swing(P, th.reshape(30, 100), d.reshape(30, 100), fo, tr.reshape(30, 100))
    for _ in range(130):  # a warm process (a sweep, many plans) compiles no bucket of its own
        small = stop_swing(P, th[:5], d[:5], fo, tr[:5])
    perm = np.random.default_rng(1).permutation(3000)
    shuffled = stop_swing(P, th[perm], d[perm], fo, tr[perm])
    assert n_compiled() == before  # nothing compiled beyond the three kernels
    assert big.theta_f.shape == (30, 100)
    one = [stop_swing(P, th[i], d[i], fo, tr[i]) for i in (0, 4, 1234, 2999)]
    got = np.asarray(big.theta_f).ravel()
    np.testing.assert_allclose(got[[0, 4, 1234, 2999]], [float(r.theta_f) for r in one],
                               rtol=0, atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.asarray(small.theta_f), got[:5], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(shuffled.theta_f), got[perm], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.asarray(shuffled.regime), np.asarray(big.regime).ravel()[perm])
    assert np.all(np.isfinite(got))
    assert kernels.is_compiled(fo.size, stop._options({}))


def test_the_host_table_is_the_traced_one(cold):
    """The kernel takes the forcing table made on the host (numpy) as an input; the same stop
    with the table made inside the program (a traced Forcing, as the fits run it) agrees to
    1e-12."""
    fo = Forcing.line_brake(9.7, np.deg2rad(-150), (0.4, 1.2), 2.5, 0.3, K=64)
    host = _model.prepare(fo, 2)
    assert all(isinstance(x, np.ndarray) for x in jax.tree_util.tree_leaves(host))
    with jax.enable_x64(True):
        traced = jax.jit(lambda f: _model.prepare(f, 2))(fo)
    for a, b in zip(jax.tree_util.tree_leaves(host), jax.tree_util.tree_leaves(traced),
                    strict=True):  # fmt: skip
        np.testing.assert_allclose(a, np.asarray(b), rtol=1e-13, atol=1e-13)
    th, d, tr = _cases(40)
    res = stop_swing(P, th, d, fo, tr, substeps=2)
    with jax.enable_x64(True):
        core = jax.jit(lambda f: stop.stop_core(P, th, d, f, tr, substeps=2).theta_f)(fo)
    np.testing.assert_allclose(np.asarray(res.theta_f), np.asarray(core), rtol=0, atol=1e-12)


def test_every_lane_bucket_is_the_same_kernel():
    opts = stop._options({})
    keys = {kernels.stop_key(n, 1024, opts) for n in (1, 256, 2048, 4096, 65536)}
    assert keys == {("stop", kernels.KERNEL_LANES, 1024, tuple(sorted(opts.items())))}


def test_compile_ahead_compiles_what_the_call_then_uses(cold):
    fo = _forcing()
    opts = dict(substeps=2)  # options no other test uses: a kernel not yet compiled
    before = _stop_jit._cache_size()
    ahead = compile_ahead(P, table_size=K, trace=True, **opts)
    ahead.wait()
    assert ahead.done() and len(ahead.keys) == 2
    assert _stop_jit._cache_size() == before + 1
    th, d, tr = _cases(5)
    res = stop_swing(P, th, d, fo, tr, substeps=2)  # runs in the kernel compiled ahead
    assert _stop_jit._cache_size() == before + 1
    assert np.all(np.isfinite(np.asarray(res.theta_f)))
    again = compile_ahead(P, table_size=K, **opts)  # already done: nothing new started
    assert again.futures == ahead.futures
    t, theta, _ = stop_trace(P, 0.3, 0.018, fo, 0.01, substeps=2)
    assert t.size == theta.size > 10


def test_a_failed_compilation_is_raised_where_its_kernel_is_waited_for():
    key = ("test", "failing job")
    started = threading.Event()

    def job():
        started.set()
        raise RuntimeError("compile failed")

    _pending.submit(key, job)
    started.wait(5)
    with pytest.raises(RuntimeError, match="compile failed"):
        _pending.wait(key)
    _pending.wait(("test", "never submitted"))  # returns at once
    _pending.forget()
    assert key not in _pending.keys()


@pytest.mark.parametrize("kw, match", [
    (dict(lanes=300), "not lane buckets"),
    (dict(lanes=0), "not lane buckets"),
    (dict(table_size=1000), "not a table bucket"),
    (dict(rtl=1e-6), "unknown option"),
])  # fmt: skip
def test_compile_ahead_refuses_bad_input(kw, match):
    with pytest.raises(InvalidInputError, match=match):
        compile_ahead(P, **kw)


def test_compile_ahead_needs_object_params():
    with pytest.raises(InvalidInputError, match="ObjectParams"):
        compile_ahead({"mu": 1.0})


def test_a_swing_batch_runs_plain_first_then_packed_with_the_same_results(monkeypatch):
    from jaxpivot.kernels import store
    from jaxpivot.pivot import dynamics
    from jaxpivot.pivot.dynamics import _swing_jit, rest_angle

    monkeypatch.setattr(store, "kernel_folder", lambda: None)  # the jitted function itself
    monkeypatch.setattr(dynamics, "_SEEN", set())  # no batch run yet (a fresh process)
    _swing_jit.clear_cache()

    args = random_swings(777, 3, weak_every=8, omega_max=21.0)
    before = _swing_jit._cache_size()
    first = np.asarray(rest_angle(P, *args))  # plain loop
    second = np.asarray(rest_angle(P, *args))  # packed: a second program
    third = np.asarray(rest_angle(P, *args))  # packed again: nothing new
    assert _swing_jit._cache_size() == before + 2
    np.testing.assert_allclose(first, second, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(second, third)


def test_tasks_of_different_reach_share_one_compiled_search(cold):
    """Refine's coarse grid has a multiple of 8 points (``COARSE_MULTIPLE``): three reaches
    (5, 7 and 8 points at its 1.5 rad/s) run in one compiled search, not three; each lands as
    a task solved alone does. (A paper-model plan of exp3 compiled 7 searches of ~6 s.)"""
    from jaxpivot.action.solve import _search_jit, solve_action

    d_set = [0.0171, 0.0177, 0.0183]  # a distance count no other test uses: compiled here
    n = _search_jit._cache_size()
    hits = [solve_action(P, np.deg2rad(6.0), 0.0, 9.8, np.deg2rad(-90.0), d_set=d_set,
                         omega_max=w) for w in (6.0, 9.0, 10.5)]  # exp1's task  # fmt: skip
    assert _search_jit._cache_size() == n + 1
    for w, a in zip((6.0, 9.0, 10.5), hits, strict=True):
        assert a.feasible and abs(a.omega0) <= w
        assert abs(a.theta_f) <= 1e-6  # refine's exact hit of theta_d = 0


def test_one_task_with_one_element_coefficients_runs_in_the_scalar_search(cold):
    """An estimator's coefficients come as (1,) arrays: one task with them runs in the
    compiled search of scalar coefficients (it compiled a kernel of its own) and gives its
    answer."""
    from jaxpivot.action.solve import _search_jit, solve_actions

    task = (np.deg2rad(6.0), 0.0, 9.8, np.deg2rad(-90.0))
    d_set = [0.0170, 0.0176, 0.0182]  # a distance count no other test uses
    scalar = solve_actions(P, *task, d_set=d_set)
    n = _search_jit._cache_size()
    arrays = solve_actions(P.replace(mu=np.array([P.mu]), sigma_k=np.array([P.sigma_k])), *task,
                           d_set=d_set)  # fmt: skip
    assert _search_jit._cache_size() == n
    assert bool(arrays.feasible.all()) and arrays.omega0.shape == (1,)
    np.testing.assert_array_equal(arrays.omega0.ravel(), scalar.omega0.ravel())  # same run
    np.testing.assert_array_equal(arrays.d.ravel(), scalar.d.ravel())


def test_a_one_shot_plan_compiles_the_stop_model_once():
    """A fresh process planning exp3 (the split plan: the most stop-model calls of the three,
    of every size, the turned pivot candidates' included) compiles each of the stop's kernels
    once, and its plan is the one of a warm process."""
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json, jaxpivot as jp\n"
        "from jaxpivot.pivot._stop_model import _final_jit, _start_jit, _stop_jit\n"
        "p = jp.plan_task('exp3')\n"
        "n = [f._cache_size() for f in (_start_jit, _stop_jit, _final_jit)]\n"
        "print(json.dumps([n, p.pivots[0].d,"
        " p.pivots[0].stop.t_release, p.pivots[0].theta_f]))\n"
    )
    env = dict(os.environ, JAXPIVOT_XLA_CACHE="off", JAXPIVOT_PROGRESS="0")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=600, check=True)  # fmt: skip
    n_stop, d, t_release, theta_f = json.loads(out.stdout.strip().splitlines()[-1])
    assert n_stop == [1, 1, 1]  # each of the stop's three kernels once
    import jaxpivot as jp

    warm = jp.plan_task("exp3").pivots[0]
    assert d == pytest.approx(warm.d, abs=1e-12)
    assert t_release == pytest.approx(warm.stop.t_release, abs=1e-12)
    assert theta_f == pytest.approx(warm.theta_f, abs=1e-12)


@pytest.mark.parametrize("kw", [dict(method="robustt"), dict(strategy_order="fastest"),
                                dict(cos_phi_range=(0.9, 0.5)), dict(h=-0.3)])  # fmt: skip
def test_bad_planner_input_is_refused_before_anything_compiles_ahead(kw):
    import jaxpivot as jp

    _pending.forget()  # the finished compilations ahead (they stay compiled)
    before = set(_pending.keys())  # empty unless an earlier test's job still runs
    with pytest.raises(InvalidInputError):
        jp.plan_task("exp1", **kw)
    assert set(_pending.keys()) == before


def test_a_plan_submits_its_stop_kernel_ahead():
    import jaxpivot as jp

    _pending.forget()
    before = set(_pending.keys())
    jp.plan_task("exp1")
    new = set(_pending.keys()) - before
    assert new and all(k[0] in ("stop", "swing trace") for k in new)


def test_a_traced_swing_runs_in_the_cheap_compile_kernel_with_the_default_kernels_results(cold):
    """The traced swing (``stop_trace``'s final swing, run once per plan) is compiled with
    ``kernels.options.CHEAP_COMPILE`` (XLA's elemental emitters, ~3x less compile time): it
    runs there and not in the default-compiled ``_swing_jit``, and gives that program's
    results."""
    from jaxpivot.kernels.options import CHEAP_COMPILE
    from jaxpivot.pivot import dynamics

    cases = [(0.3, 5.0, 0.0172, 9.81, -2.9), (-0.4, -8.0, 0.018, 9.7, 0.4),
             (1.0, 0.0, 0.0186, 9.81, 1.2)]
    plain_before = dynamics._swing_jit._cache_size()
    cheap_before = dynamics._swing_trace_jit._cache_size()
    for case in cases:
        got = dynamics.swing(P, *case, trace=True, max_steps=1000)
        opts = dict(rtol=1e-6, atol=1e-8, max_steps=1000, h_max=2e-3, trace=True, pack=True)
        args = [np.float64(x) for x in case]
        with jax.enable_x64(True):
            ref = dynamics._swing_jit.lower(P, *args, **opts).compile()(P, *args)
        for field in ("theta_f", "t_stop", "trace_t", "trace_theta", "trace_omega"):
            np.testing.assert_allclose(np.asarray(getattr(got, field)),
                                       np.asarray(getattr(ref, field)), rtol=0,
                                       atol=1e-12)  # fmt: skip
        assert int(got.n_steps) == int(ref.n_steps) and int(got.regime) == int(ref.regime)
    assert dynamics._swing_trace_jit._cache_size() == cheap_before + 1
    assert dynamics._swing_jit._cache_size() == plain_before  # lower().compile(): no cache entry
    assert dict(dynamics._swing_trace_jit._jit_info.compiler_options_kvs) == CHEAP_COMPILE


def test_the_planner_path_imports_no_scipy():
    """The timing law's spline and the release's Monte Carlo draws are computed without scipy
    (its import is 0.45-0.6 CPU s of a cold plan; benchmarks/RESULTS.md, "Cold start, fourth
    round")."""
    code = ("import sys, jaxpivot.timing.law, jaxpivot.action.release, jaxpivot.task.algorithm1; "
            "print(sorted(m for m in sys.modules if m == 'scipy' or m.startswith('scipy.')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)  # fmt: skip
    assert done.stdout.strip() == "[]", done.stdout[:300]


def test_the_release_draws_normal_quantiles_are_scipys():
    from scipy.special import ndtri

    from jaxpivot.action._release_mc import _unit_draws

    n, seed = 300, 11
    u0, z = _unit_draws(n, seed)
    rng = np.random.default_rng(seed)
    u = (np.stack([rng.permutation(n) for _ in range(5)]) + rng.uniform(size=(5, n))) / n
    np.testing.assert_array_equal(u0, u[0])
    np.testing.assert_allclose(z, ndtri(np.clip(u[1:], 1e-12, 1 - 1e-12)), rtol=1e-14,
                               atol=1e-14)  # fmt: skip
    assert _unit_draws(n, seed)[1] is z and not z.flags.writeable
