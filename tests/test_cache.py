"""The persistent compilation cache (``jaxpivot.cache``): opt-in, version-keyed, and a hit
gives the same bytes as a fresh compilation; a changed program misses instead of reusing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jaxlib
import pytest

from jaxpivot._version import __version__
from jaxpivot.cache import cache_folder, enable_compilation_cache
from jaxpivot.errors import InvalidInputError

# one fresh process: enable the cache at ROOT (or not), count hits/misses, print the result
_CHILD = r"""
import json, sys
import jax, numpy as np
events = {"hits": 0, "misses": 0}
def on(name, **kw):
    if name.endswith("/cache_hits"): events["hits"] += 1
    if name.endswith("/cache_misses"): events["misses"] += 1
jax.monitoring.register_event_listener(on)
import jaxpivot as jp
from jaxpivot._x64 import x64
from jaxpivot.pivot.dynamics import _swing_jit
root, rtol = sys.argv[1], float(sys.argv[2])
where = jp.enable_compilation_cache(root)
p = jp.ObjectParams.paper()
omega = -np.linspace(0, 21, 300)
lanes = [np.full_like(omega, x) for x in (0.4, 0.0179, 9.7, -2.9)]
# the jitted swing itself (jp.swing would load it from the kernel store once that is filled)
run = x64(lambda: _swing_jit(p, lanes[0], omega, *lanes[1:], rtol=rtol, atol=1e-8,
                             max_steps=4000, h_max=float("inf"), trace=False, pack=False))
th = run().theta_f
print(json.dumps({"where": str(where), "theta": np.asarray(th).tobytes().hex(), **events}))
"""


def _child(root, rtol=1e-6) -> dict:
    env = dict(os.environ)
    env.pop("JAXPIVOT_XLA_CACHE", None)
    out = subprocess.run([sys.executable, "-c", _CHILD, str(root), str(rtol)], env=env,
                         capture_output=True, text=True, timeout=300, check=True)  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_filled_cache_is_hit_and_gives_the_same_bytes(tmp_path):
    off = _child("off")
    assert off["where"] == "None" and off["hits"] == 0
    first = _child(tmp_path)
    assert first["misses"] >= 1 and first["hits"] == 0
    folder = Path(first["where"])
    assert folder.parent == tmp_path and any(folder.iterdir())  # entries were written
    again = _child(tmp_path)
    assert again["misses"] == 0 and again["hits"] >= first["misses"]  # everything came from disk
    assert again["theta"] == first["theta"] == off["theta"]


def test_a_changed_program_misses_instead_of_reusing_an_entry(tmp_path):
    _child(tmp_path, rtol=1e-6)
    other = _child(tmp_path, rtol=1e-3)  # a static option: a different compiled program
    assert other["misses"] >= 1
    assert other["theta"] == _child("off", rtol=1e-3)["theta"] != _child("off")["theta"]


def test_the_folder_is_keyed_by_versions(tmp_path):
    name = cache_folder(tmp_path).name
    assert name == f"jaxpivot-{__version__}-jax-{jax.__version__}-jaxlib-{jaxlib.__version__}"


def test_off_and_bad_folders(tmp_path, monkeypatch):
    monkeypatch.setenv("JAXPIVOT_XLA_CACHE", "off")
    assert enable_compilation_cache() is None
    assert enable_compilation_cache("none") is None
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(InvalidInputError, match="cannot create the compilation cache folder"):
        enable_compilation_cache(blocker)
