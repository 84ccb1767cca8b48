"""The kernel store (issue 15): compiled kernels serialised to disk, keyed so that a changed
program, machine or source is never served from an old entry; a loaded kernel gives the traced
path's results bit for bit; damaged or incomplete entries are never used."""

from __future__ import annotations

import os
import random
import subprocess
import sys
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxpivot import cache
from jaxpivot.kernels import store

ROOT = Path(__file__).resolve().parents[1]
TRACES = [0]


@partial(jax.jit, static_argnames=("c",))
def _toy(x, *, c):
    TRACES[0] += 1  # runs once per trace
    return jnp.cumsum(jnp.sin(x) * c)


@pytest.fixture()
def folder(tmp_path, monkeypatch):
    """The store on, in a folder of its own; no executable loaded yet."""
    monkeypatch.setattr(cache, "_KERNELS", [tmp_path / "kernels"])
    store.forget()
    yield tmp_path / "kernels"
    store.forget()


def _fresh_c() -> float:
    """A static option no earlier process compiled (so XLA's cache cannot serve it)."""
    return 1.0 + random.random()


def test_a_stored_kernel_is_loaded_without_tracing_and_gives_the_same_results(folder):
    x, c = np.linspace(0.0, 1.0, 16), _fresh_c()
    first = store.call(_toy, "toy", (x,), {"c": c})
    assert [p.suffix for p in folder.iterdir()] == [".exe"]
    store.forget()  # as a fresh process: nothing in memory
    traces = TRACES[0]
    loaded = store.call(_toy, "toy", (x,), {"c": c})
    assert TRACES[0] == traces  # not traced again
    assert isinstance(next(iter(store._LOADED.values())), jax.stages.Compiled)
    np.testing.assert_array_equal(np.asarray(loaded), np.asarray(first))
    np.testing.assert_array_equal(np.asarray(loaded), np.asarray(_toy(x, c=c)))


def test_the_store_is_off_without_the_persistent_cache(monkeypatch, tmp_path):
    monkeypatch.setattr(cache, "_KERNELS", [None])
    assert cache.enable_compilation_cache("off") is None and cache.kernel_folder() is None
    x = np.linspace(0.0, 1.0, 8)
    before = dict(store._LOADED)  # what other tests of this process loaded stays as it was
    np.testing.assert_array_equal(np.asarray(store.call(_toy, "toy", (x,), {"c": 1.5})),
                                  np.asarray(_toy(x, c=1.5)))  # fmt: skip
    assert store._LOADED == before  # the call loaded and built nothing


@jax.enable_x64(True)  # float64 arguments stay float64 (as under the pivot side's kernels)
def test_a_changed_option_shape_dtype_source_or_version_gets_another_key(monkeypatch):
    x = np.linspace(0.0, 1.0, 16)
    base = store.entry_key("toy", (x,), {"c": 1.5})
    assert store.entry_key("toy", (x,), {"c": 1.5}) == base  # deterministic
    others = [store.entry_key("toy", (x,), {"c": 1.25}),  # a static option
              store.entry_key("toy", (x[:8],), {"c": 1.5}),  # a shape
              store.entry_key("toy", (x.astype(np.float32),), {"c": 1.5}),  # a dtype
              store.entry_key("toy", (0.5,), {"c": 1.5}),  # a weak-typed scalar ...
              store.entry_key("toy", (np.float32(0.5),), {"c": 1.5}),  # ... and a strong one
              store.entry_key("other", (x,), {"c": 1.5})]  # fmt: skip
    with jax.enable_x64(False):
        others.append(store.entry_key("toy", (x.astype(np.float32),), {"c": 1.5}))  # x64 off
    platform = store._platform
    for name, value in (("_sources_digest", lambda: "an edited module"),
                        ("_platform", lambda: ("jaxpivot-9.9",))):  # fmt: skip
        with monkeypatch.context() as m:
            platform.cache_clear()  # (it holds the sources' digest)
            m.setattr(store, name, value)
            others.append(store.entry_key("toy", (x,), {"c": 1.5}))
        platform.cache_clear()
    with monkeypatch.context() as m:
        m.setenv("XLA_FLAGS", "--xla_cpu_use_thunk_runtime=false")
        store._platform.cache_clear()
        others.append(store.entry_key("toy", (x,), {"c": 1.5}))
    store._platform.cache_clear()
    assert len(set(others)) == len(others) and base not in others


def test_an_entry_of_another_key_is_not_served(folder):
    x, c = np.linspace(0.0, 1.0, 16), _fresh_c()
    store.call(_toy, "toy", (x,), {"c": c})
    store.forget()
    traces = TRACES[0]
    other = store.call(_toy, "toy", (x,), {"c": 2 * c})  # its own entry, traced
    assert TRACES[0] == traces + 1 and len(list(folder.iterdir())) == 2
    np.testing.assert_array_equal(np.asarray(other), np.asarray(_toy(x, c=2 * c)))


def test_a_damaged_entry_is_removed_and_the_traced_kernel_runs(folder):
    x, c = np.linspace(0.0, 1.0, 16), _fresh_c()
    path = folder / f"toy-{store.entry_key('toy', (x,), {'c': c})}.exe"
    folder.mkdir(parents=True)
    path.write_bytes(b"not an executable")
    out = store.call(_toy, "toy", (x,), {"c": c})
    np.testing.assert_array_equal(np.asarray(out), np.asarray(_toy(x, c=c)))
    assert path.read_bytes() != b"not an executable"  # replaced by a good entry
    store.forget()
    assert store._load(path, (x,)) is not None


def test_an_executable_that_xlas_cache_served_is_compiled_afresh_and_kept(folder):
    """XLA's persistent cache serves the second compilation of a program; such an executable
    does not serialise completely on this jaxlib: the store notices, compiles the program once
    more under a key XLA's cache has not seen, and keeps that one (a fresh process loads it
    without tracing; the same bits)."""
    x, c = np.linspace(0.0, 1.0, 16), _fresh_c()
    want = np.asarray(store.call(_toy, "toy", (x,), {"c": c}))
    for p in folder.iterdir():
        p.unlink()
    store.forget()
    jax.clear_caches()  # the next compilation comes from the persistent cache (conftest)
    from jax.experimental import serialize_executable as se

    seen = []
    real = se.serialize
    with pytest.MonkeyPatch.context() as m:
        m.setattr(se, "serialize", lambda compiled: seen.append(compiled) or real(compiled))
        out = store.call(_toy, "toy", (x,), {"c": c})
    assert len(seen) == 2  # the served executable, then the fresh one
    np.testing.assert_array_equal(np.asarray(out), want)
    assert [p.suffix for p in folder.iterdir()] == [".exe"]
    store.forget()
    traces = TRACES[0]
    np.testing.assert_array_equal(np.asarray(store.call(_toy, "toy", (x,), {"c": c})), want)
    assert TRACES[0] == traces  # loaded, not traced


_STOP = """
import sys, numpy as np
from jaxpivot.cache import enable_compilation_cache
enable_compilation_cache(sys.argv[1])
from jaxpivot.pivot.forcing import Forcing
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.pivot.stop import _stop_jit, stop_swing
from jaxpivot.pivot._stop_model import _final_jit, _start_jit
fo = Forcing.line_brake(9.7, np.deg2rad(-169), (0.0, 1.5), 0.0, 0.08, K=1024)
res = stop_swing(ObjectParams.paper(), np.linspace(0.2, 0.5, 300), np.linspace(0.0172, 0.0186,
                 300), fo, np.full(300, 0.01))
np.save(sys.argv[2], np.stack([np.asarray(x, float) for x in res]))
print("traced", _stop_jit._cache_size() + _start_jit._cache_size() + _final_jit._cache_size())
"""


def test_the_stop_kernel_from_the_store_matches_the_traced_kernel_bit_for_bit(tmp_path):
    env = dict(os.environ, JAX_PLATFORMS="cpu", JAXPIVOT_PROGRESS="0")
    runs = []
    for k in range(2):  # the first fills a fresh cache (XLA's and the store), the second loads
        out = tmp_path / f"stop{k}.npy"
        done = subprocess.run([sys.executable, "-c", _STOP, str(tmp_path / "cache"), str(out)],
                              capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
        assert done.returncode == 0, done.stderr
        runs.append((done.stdout.split()[-1], np.load(out)))
    assert [r[0] for r in runs] == ["0", "0"]  # _stop_jit's own cache never used: the store ran
    names = sorted(p.name.rsplit("-", 1)[0] for p in (tmp_path / "cache").rglob("stop*.exe"))
    assert names == ["stop", "stop-final", "stop-start"]  # the stop's kernels, one entry each
    from jaxpivot.pivot.forcing import Forcing
    from jaxpivot.pivot.params import ObjectParams
    from jaxpivot.pivot.stop import stop_swing

    with pytest.MonkeyPatch.context() as m:  # the traced path, in this process
        m.setattr(cache, "_KERNELS", [None])
        fo = Forcing.line_brake(9.7, np.deg2rad(-169), (0.0, 1.5), 0.0, 0.08, K=1024)
        res = stop_swing(ObjectParams.paper(), np.linspace(0.2, 0.5, 300),
                         np.linspace(0.0172, 0.0186, 300), fo, np.full(300, 0.01))  # fmt: skip
    traced = np.stack([np.asarray(x, float) for x in res])
    for _, got in runs:
        np.testing.assert_array_equal(got, traced)


def test_inside_a_callers_transformation_the_jitted_function_runs(folder):
    x = np.linspace(0.0, 1.0, 16)
    outer = jax.jit(lambda v: store.call(_toy, "toy", (v,), {"c": 1.5}))
    np.testing.assert_allclose(np.asarray(outer(x)), np.asarray(_toy(x, c=1.5)), rtol=1e-6)
    assert not folder.exists() and not store._LOADED  # nothing stored for a tracer


def test_an_unwritable_store_runs_the_compiled_kernel_and_stores_nothing(tmp_path, monkeypatch):
    """The store's folder cannot be made (a file stands where it should be): the call still
    gives the jitted function's results, nothing is written, and a second call in the same
    process reuses the compiled kernel (not traced again)."""
    blocker = tmp_path / "kernels"
    blocker.write_text("not a folder")
    monkeypatch.setattr(cache, "_KERNELS", [blocker / "sub"])
    store.forget()
    try:
        x, c = np.linspace(0.0, 1.0, 8), _fresh_c()
        got = store.call(_toy, "toy", (x,), {"c": c})
        np.testing.assert_array_equal(np.asarray(got), np.asarray(_toy(x, c=c)))
        assert blocker.read_text() == "not a folder" and sorted(tmp_path.iterdir()) == [blocker]
        traces = TRACES[0]
        again = store.call(_toy, "toy", (x,), {"c": c})
        assert TRACES[0] == traces
        np.testing.assert_array_equal(np.asarray(again), np.asarray(got))
    finally:
        store.forget()


def test_an_executable_that_cannot_serialise_is_marked_and_still_runs(folder, monkeypatch):
    """jaxlib refuses to serialise some executables (e.g. "`LessThan` is not serializable"
    for one XLA's persistent cache served): the call still gives the jitted function's
    results, a ``.skip`` marker is left and a fresh process does not try again."""
    from jax.experimental import serialize_executable as se

    def refuse(compiled):
        raise jax.errors.JaxRuntimeError("UNIMPLEMENTED: `LessThan` is not serializable.")

    monkeypatch.setattr(se, "serialize", refuse)
    x, c = np.linspace(0.0, 1.0, 16), _fresh_c()
    out = store.call(_toy, "toy", (x,), {"c": c})
    np.testing.assert_array_equal(np.asarray(out), np.asarray(_toy(x, c=c)))
    assert [p.suffix for p in folder.iterdir()] == [".skip"]
    store.forget()
    monkeypatch.setattr(se, "serialize", lambda compiled: pytest.fail("tried again"))
    store.call(_toy, "toy", (x,), {"c": c})


def test_the_grip_check_runs_through_the_store(folder):
    """``hold_margin`` (a plan's grip check) is a stored kernel too: a cached process loads
    it instead of tracing and lowering it; the loaded kernel gives the jitted one's bits."""
    from jaxpivot.pivot import stop
    from jaxpivot.pivot.forcing import Forcing
    from jaxpivot.pivot.params import ObjectParams

    fo = Forcing.line_brake(9.7, np.deg2rad(-169), (0.0, 1.5), 0.0, 0.08, K=96)
    P = ObjectParams.paper()
    first = stop.hold_margin(P, np.linspace(-0.4, 0.4, 5), 0.0172, fo)
    assert [p.name.rsplit("-", 1)[0] for p in folder.iterdir()] == ["hold"]
    store.forget()  # as a fresh process
    loaded = stop.hold_margin(P, np.linspace(-0.4, 0.4, 5), 0.0172, fo)
    assert isinstance(next(iter(store._LOADED.values())), jax.stages.Compiled)
    with pytest.MonkeyPatch.context() as m:  # the store off: the jitted function itself
        m.setattr(cache, "_KERNELS", [None])
        plain = stop.hold_margin(P, np.linspace(-0.4, 0.4, 5), 0.0172, fo)
    for got in (first, loaded):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(plain))


def test_the_action_search_and_the_swing_run_through_the_store(folder):
    """``solve_action`` (its search and the robust Monte Carlo) and ``rest_angle`` are stored
    kernels: a cached process loads them instead of tracing and lowering them (the README's
    library example: 3.1 -> 0.45 s and 0.45 -> 0.1 s with the cache filled); the loaded
    kernels give the jitted ones' bits."""
    from jaxpivot.action.methods import Robust
    from jaxpivot.action.solve import solve_action
    from jaxpivot.pivot.dynamics import rest_angle
    from jaxpivot.pivot.params import ObjectParams

    P = ObjectParams.paper()
    omega = -np.linspace(0.0, 21.0, 50)

    def both():
        a = solve_action(P, 0.42, 0.0, 9.7, -2.95, method=Robust(n_samples=32))
        th = rest_angle(P, 0.42, omega, 0.0179, 9.7, -2.95)
        return np.array([a.d, a.omega0, a.theta_f, a.success_probability]), np.asarray(th)

    plain = _through_the_store(folder, both, ["action-hits", "action-search", "swing"])
    assert np.isfinite(plain[0]).all() and plain[0][3] > 0.5


def _through_the_store(folder, run, names: list[str]):
    """``run()`` with the store on (its kernels ``names`` built), again as a fresh process
    would (the executables from the store), and with the store off (the jitted functions):
    the three give the same bits; returns the last."""
    first = run()
    assert sorted({p.name.rsplit("-", 1)[0] for p in folder.iterdir()}) == names
    store.forget()  # as a fresh process
    loaded = run()
    assert all(isinstance(e, jax.stages.Compiled) for e in store._LOADED.values())
    with pytest.MonkeyPatch.context() as m:  # the store off: the jitted functions themselves
        m.setattr(cache, "_KERNELS", [None])
        plain = run()
    for got in (first, loaded):
        for x, y in zip(got, plain, strict=True):
            np.testing.assert_array_equal(x, y)
    return plain


def test_a_fit_runs_its_kernel_through_the_store(folder):
    """The friction fit's swing-and-Jacobian kernel is stored too (the on-line loop's update,
    which fits through the stop model, no longer traces it in a cached process: exp1's
    learning run 15.1 -> 7.6-8.2 s); the loaded kernel gives the jitted one's bits."""
    from jaxpivot.fit.estimation import fit_friction
    from jaxpivot.fit.synthetic import simulate_trials
    from jaxpivot.pivot.params import ObjectParams

    trials = simulate_trials(ObjectParams.paper(), 12, seed=5)

    def fitted():
        res = fit_friction(trials, ObjectParams.paper())
        return (np.array([float(res.params.mu), float(res.params.sigma_k),
                          res.stderr["mu"], res.stderr["sigma_k"]]),)  # fmt: skip

    plain = _through_the_store(folder, fitted, ["fit-impulse"])
    assert np.isfinite(plain[0]).all()
