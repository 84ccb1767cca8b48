"""Out-of-core sweeps (jaxpivot.sweeps.store): chunking, the Zarr layout, resume after a kill."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams
from jaxpivot.sweeps.grid import sweep
from jaxpivot.sweeps.store import chunk_blocks, chunk_shape_for, done_count

P = ObjectParams.paper()
AXES = {"omega0": np.linspace(-21, 0, 30), "d": np.array(PAPER_FINGER_DISTANCES),
        "mu": [0.005, 0.00568]}  # fmt: skip
FIXED = {"theta0": float(np.radians(6)), "g_p": 9.8, "alpha": float(np.radians(-90))}
CHUNK = 20  # lanes per chunk: (2, 5, 2) blocks, 15 chunks
ROOT = Path(__file__).resolve().parents[1]


def store_bytes(root: Path) -> dict[str, bytes]:
    """Every file of a store, by relative path."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}  # fmt: skip


@pytest.fixture(scope="module")
def in_memory():
    return sweep(P, AXES, FIXED, theta_d=0.0)


@pytest.fixture(scope="module")
def full_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("full") / "sweep.zarr"
    return sweep(P, AXES, FIXED, theta_d=0.0, store=path, chunk_lanes=CHUNK)


@pytest.mark.parametrize("shape, lanes, chunk", [
    ((30, 5, 2), 20, (2, 5, 2)), ((30, 5, 2), 7, (1, 3, 2)), ((30, 5, 2), 1000, (30, 5, 2)),
    ((100,), 33, (33,)), ((4, 1000), 10, (1, 10)), ((3, 4), 1, (1, 1))])  # fmt: skip
def test_chunk_shape_is_trailing_axes_then_a_slab(shape, lanes, chunk):
    assert chunk_shape_for(shape, lanes) == chunk
    blocks = chunk_blocks(shape, chunk)
    seen = np.zeros(shape, int)
    for b in blocks:
        seen[b] += 1
        assert np.prod([s.stop - s.start for s in b]) <= lanes
    assert (seen == 1).all()  # the chunks tile the grid exactly once


def test_bad_chunk_lanes_raise():
    with pytest.raises(InvalidInputError, match="chunk_lanes"):
        chunk_shape_for((3,), 0)


def test_store_equals_in_memory_and_describes_itself(full_store, in_memory):
    assert full_store.complete and full_store.computed == full_store.n_chunks == 15
    res = full_store.load()
    assert res.theta_f.tobytes() == in_memory.theta_f.tobytes()  # same bits, chunk by chunk
    np.testing.assert_array_equal(res.regime, in_memory.regime)
    np.testing.assert_array_equal(res.success, in_memory.success)
    group = zarr.open_group(str(full_store.path), mode="r")
    theta = group["theta_f"]
    assert theta.chunks == (2, 5, 2) and theta.metadata.dimension_names == ("omega0", "d", "mu")
    assert theta.attrs["units"] == "rad" and group["axis_omega0"].attrs["units"] == "rad/s"
    np.testing.assert_array_equal(group["axis_d"][:], AXES["d"])
    meta = group.attrs["jaxpivot_sweep"]
    assert meta["fixed"]["g_p"] == 9.8 and meta["theta_d"] == 0.0 and meta["axes"][0] == "omega0"
    assert meta["params"]["mu"] == P.mu and meta["units"]["d"] == "m"


def test_rerun_computes_nothing_and_a_lost_chunk_is_recomputed(full_store, tmp_path):
    again = sweep(P, AXES, FIXED, theta_d=0.0, store=full_store.path, chunk_lanes=CHUNK)
    assert again.computed == 0 and again.complete
    # a chunk written but not marked done (a kill between the two) is computed again
    copy = tmp_path / "copy.zarr"
    subprocess.run(["cp", "-r", str(full_store.path), str(copy)], check=True)
    group = zarr.open_group(str(copy), mode="r+")
    group["theta_f"][4:6] = 0.0
    group["done"][2] = False
    (copy / "theta_f" / "c" / "0" / "0" / "0.abc.partial").write_bytes(b"junk")
    redo = sweep(P, AXES, FIXED, theta_d=0.0, store=copy, chunk_lanes=CHUNK)
    assert redo.computed == 1 and redo.complete
    assert store_bytes(copy) == store_bytes(full_store.path)  # the .partial is gone too


def test_a_store_of_another_sweep_is_refused(full_store, tmp_path):
    with pytest.raises(InvalidInputError, match="fixed"):
        sweep(P, AXES, dict(FIXED, g_p=9.0), theta_d=0.0, store=full_store.path,
              chunk_lanes=CHUNK)  # fmt: skip
    with pytest.raises(InvalidInputError, match="chunk_shape"):
        sweep(P, AXES, FIXED, theta_d=0.0, store=full_store.path, chunk_lanes=10)
    with pytest.raises(InvalidInputError, match="axis values"):
        sweep(P, dict(AXES, mu=[0.005, 0.006]), FIXED, theta_d=0.0, store=full_store.path,
              chunk_lanes=CHUNK)  # fmt: skip
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(InvalidInputError, match="not a jaxpivot sweep store"):
        sweep(P, AXES, FIXED, store=tmp_path / "other")
    with pytest.raises(InvalidInputError, match="processes"):
        sweep(P, AXES, FIXED, processes=2)


# the sweep of the interrupted run, slowed to ~0.15 s a chunk so the kill lands half-way
_SLOW = """
import sys, time, numpy as np
import jaxpivot.sweeps.store as store
from jaxpivot.pivot.params import ObjectParams, PAPER_FINGER_DISTANCES
from jaxpivot.sweeps.grid import sweep
run = store.run_lanes
def slow(*a, **k):
    out = run(*a, **k)
    time.sleep(0.15)
    return out
store.run_lanes = slow
axes = {"omega0": np.linspace(-21, 0, 30), "d": np.array(PAPER_FINGER_DISTANCES),
        "mu": [0.005, 0.00568]}
fixed = {"theta0": float(np.radians(6)), "g_p": 9.8, "alpha": float(np.radians(-90))}
sweep(ObjectParams.paper(), axes, fixed, theta_d=0.0, store=sys.argv[1], chunk_lanes=20)
"""


def test_killed_half_way_and_resumed_gives_the_same_bytes(full_store, tmp_path):
    path = tmp_path / "killed.zarr"
    env = dict(os.environ, PYTHONPATH=str(ROOT), JAXPIVOT_PROGRESS="0")
    proc = subprocess.Popen([sys.executable, "-c", _SLOW, str(path)], env=env)
    deadline = time.monotonic() + 120
    done = 0
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if (path / "done" / "zarr.json").exists() and (path / "zarr.json").exists():
                done = sum(1 for _ in (path / "done" / "c").glob("*")) if (
                    path / "done" / "c").exists() else 0
                if done >= 7:
                    break
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    n_done = done_count(path)
    assert 7 <= n_done < 15  # really half-way
    resumed = sweep(P, AXES, FIXED, theta_d=0.0, store=path, chunk_lanes=CHUNK)
    assert resumed.computed == 15 - n_done and resumed.complete
    assert store_bytes(path) == store_bytes(full_store.path)


def test_cli_sweep_store_and_its_one_line_errors(full_store, tmp_path, capsys):
    from jaxpivot.cli.app import main

    base = ["sweep", "--axis", "omega0=-21:0:30", "--axis", "d=" + ",".join(
        str(d) for d in PAPER_FINGER_DISTANCES), "--axis", "mu=0.005,0.00568", "--theta0-deg",
        "6", "--alpha-deg", "-90", "--g-p", "9.8", "--theta-d-deg", "0"]  # fmt: skip
    store = tmp_path / "cli.zarr"
    assert main(base + ["--store", str(store), "--chunk-lanes", str(CHUNK)]) == 0
    assert "15 chunks of 2 x 5 x 2; computed 15" in capsys.readouterr().out
    res = zarr.open_group(str(store), mode="r")["theta_f"][...]
    np.testing.assert_allclose(res, full_store.load().theta_f, rtol=0, atol=1e-15)  # deg->rad
    assert main(base + ["--store", str(store), "--chunk-lanes", str(CHUNK)]) == 0
    assert "computed 0" in capsys.readouterr().out  # resumed: nothing left to do
    assert main(base + ["--processes", "2"]) == 2
    assert "--processes: needs --store" in capsys.readouterr().err
    assert main(base + ["--store", str(store), "--chunk-lanes", "7"]) == 2
    err = capsys.readouterr().err
    assert "holds a different sweep" in err and len(err.strip().splitlines()) == 1


def test_overwrite_replaces_a_store_but_never_another_folder(full_store, tmp_path):
    path = tmp_path / "o.zarr"
    sweep(P, AXES, FIXED, store=path, chunk_lanes=CHUNK)
    res = sweep(P, AXES, dict(FIXED, g_p=9.0), store=path, chunk_lanes=CHUNK, overwrite=True)
    assert res.computed == 15 and "success" not in res.open()
    assert res.open().attrs["jaxpivot_sweep"]["fixed"]["g_p"] == 9.0
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("keep")
    with pytest.raises(InvalidInputError, match="not a jaxpivot sweep store"):
        sweep(P, AXES, FIXED, store=tmp_path / "mine", overwrite=True)
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "keep"
