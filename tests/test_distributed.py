"""A stored sweep filled by local jax.distributed processes equals the single-process one."""

from pathlib import Path

import numpy as np
import pytest

from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams
from jaxpivot.sweeps.distributed import DistributedSweepError, free_port, launch
from jaxpivot.sweeps.grid import sweep

P = ObjectParams.paper()
AXES = {"omega0": np.linspace(-21, 0, 24), "d": np.array(PAPER_FINGER_DISTANCES)}
FIXED = {"theta0": float(np.radians(6)), "g_p": 9.8, "alpha": float(np.radians(-90))}


def store_bytes(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}  # fmt: skip


def test_two_processes_give_the_same_array_as_one(tmp_path):
    one = sweep(P, AXES, FIXED, theta_d=0.0, store=tmp_path / "one.zarr", chunk_lanes=25)
    two = sweep(P, AXES, FIXED, theta_d=0.0, store=tmp_path / "two.zarr", chunk_lanes=25,
                processes=2)  # fmt: skip
    assert two.complete and two.computed == two.n_chunks == one.n_chunks == 5
    a, b = one.load(), two.load()
    assert a.theta_f.tobytes() == b.theta_f.tobytes()
    np.testing.assert_array_equal(a.regime, b.regime)
    assert store_bytes(one.path) == store_bytes(two.path)
    in_memory = sweep(P, AXES, FIXED, theta_d=0.0)
    assert in_memory.theta_f.tobytes() == b.theta_f.tobytes()


def test_a_failing_worker_is_reported(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(DistributedSweepError, match=r"worker \d exited.*not a jaxpivot sweep"):
        launch(tmp_path / "empty", 2, timeout_s=120)


def test_bad_process_counts_raise(tmp_path):
    with pytest.raises(InvalidInputError, match="1..64"):
        launch(tmp_path, 0)
    with pytest.raises(InvalidInputError, match="integer >= 1"):
        sweep(P, AXES, FIXED, store=tmp_path / "s", processes=1.5)
    assert 1024 <= free_port() < 65536
