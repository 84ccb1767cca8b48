"""Two safety nets a plausible one-line bug would switch off silently (issue 31 §2), each made
to fire:

* the kernel store's key covers the source of the pivot physics: an entry built before a
  physics module changed is never served after (kills the key that hashes only the top level
  of the package);
* the carrying grip is checked from the segment's start to the release, not after it: a grip
  that slips during the approach but would hold from the release on is refused (kills the
  check over the swing's window, ``t_start=t_release``).
"""

from __future__ import annotations

import copy
import inspect
import json
import os
import shutil
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import jaxpivot
from jaxpivot.arm.robot import shared_robot
from jaxpivot.kernels import store
from jaxpivot.pivot import dynamics
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.pivot.stop import hold_margin, hold_torque
from jaxpivot.task import braking
from jaxpivot.task._context import CandidateFailed

PKG = Path(jaxpivot.__file__).resolve().parent

# One process of a copy of the package: the store on in folder argv[2], a toy kernel through
# it; prints how often the kernel was traced (0: served from the store) and the entry's key.
_STORE_RUN = r"""
import importlib, json, sys
from functools import partial
from pathlib import Path
import jax, jax.numpy as jnp, numpy as np
import jaxpivot
from jaxpivot import cache

src, folder, store_name = sys.argv[1:4]
assert Path(jaxpivot.__file__).resolve().parent == Path(src).resolve() / "jaxpivot"
store = importlib.import_module(store_name)
cache.enable_compilation_cache(folder)
traces = [0]

@partial(jax.jit, static_argnames=("c",))
def toy(x, *, c):
    traces[0] += 1
    return jnp.cumsum(jnp.sin(x) * c)

x = np.linspace(0.0, 1.0, 16)
out = store.call(toy, "toy", (x,), {"c": 1.5})
np.testing.assert_allclose(np.asarray(out), np.cumsum(np.sin(x) * 1.5), rtol=1e-6)
print(json.dumps({"traces": traces[0], "key": store.entry_key("toy", (x,), {"c": 1.5})}))
"""


def _store_run(src: Path, folder: Path) -> dict:
    env = dict(os.environ, JAX_PLATFORMS="cpu", JAXPIVOT_PROGRESS="0", PYTHONPATH=str(src))
    argv = [sys.executable, "-c", _STORE_RUN, str(src), str(folder), store.__name__]
    done = subprocess.run(argv, capture_output=True, text=True, cwd=src, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_an_entry_built_before_a_physics_source_changed_is_not_served(tmp_path):
    """A copy of the package fills the store; after an edit of a source file of the pivot
    physics (jaxpivot/pivot/dynamics.py, wherever the store's own module lives) a fresh process
    traces the kernel again instead of loading the old entry. Kills the key that hashes only
    ``jaxpivot/*.py``."""
    src = tmp_path / "src"
    shutil.copytree(PKG, src / "jaxpivot", ignore=shutil.ignore_patterns("__pycache__"))
    folder = tmp_path / "cache"
    first = _store_run(src, folder)
    assert first["traces"] == 1 and len(list(folder.rglob("toy-*.exe"))) == 1
    again = _store_run(src, folder)  # the control: unchanged sources are served, not traced
    assert again == {"traces": 0, "key": first["key"]}
    physics = src / Path(inspect.getfile(dynamics)).resolve().relative_to(PKG.parent)
    physics.write_text(physics.read_text() + "\nEDITED_PHYSICS = 1.0  # an upgrade's change\n")
    after = _store_run(src, folder)
    assert after["traces"] == 1  # the old entry was not served: the kernel was traced again
    assert after["key"] != first["key"]


class _Bump:
    """A joint trajectory (duration s; ``sample(t)`` -> q, qd, qdd rad, rad/s, rad/s^2, (M, n))
    at rest at ``q0`` except in [t_on, t_off], where it moves by ``step`` (rad, (n,)) on a
    quintic rest-to-rest profile."""

    def __init__(self, q0, step, t_on: float, t_off: float, duration: float):
        self.q0, self.step = np.asarray(q0, float), np.asarray(step, float)
        self.t_on, self.t_off, self.duration = t_on, t_off, duration

    def sample(self, times):
        t = np.asarray(times, float)
        h = self.t_off - self.t_on
        u = np.clip((t - self.t_on) / h, 0.0, 1.0)
        moving = ((t > self.t_on) & (t < self.t_off)).astype(float)
        s = 10 * u**3 - 15 * u**4 + 6 * u**5
        sd = (30 * u**2 - 60 * u**3 + 30 * u**4) / h * moving
        sdd = (60 * u - 180 * u**2 + 120 * u**3) / h**2 * moving
        return tuple(self.q0 + x[:, None] * self.step if k == 0 else x[:, None] * self.step
                     for k, x in enumerate((s, sd, sdd)))  # fmt: skip


@pytest.fixture(scope="module")
def baxter():
    return shared_robot("baxter", "right")


def test_a_grip_that_slips_before_the_release_but_holds_after_it_is_refused(baxter):
    """The braking stage's grip check (``braking._hold``) covers the carry, from the segment's
    start to the release. A fast approach (0 to 0.25 s) and rest from then on, released at
    0.35 s; the carrying grip is chosen between the two windows' largest torques: it slips
    during the approach and would hold from the release on. The check refuses it; and a
    grip that slips only after the release (the arm at rest until it moves at 0.25 s, released
    at 0.15 s) is accepted, with the margin of the carry alone. Kills the check over the swing's
    window (``hold_margin(..., t_start=t_release)``)."""
    params, theta0 = ObjectParams.paper(), 0.1
    step = np.zeros(baxter.nq)
    step[:2] = (0.4, 0.3)  # rad: the shoulder's two joints
    early = _Bump(baxter.neutral, step, 0.0, 0.25, 0.5)
    carry = braking.forcing_table(baxter, early, 0.0, dt=braking.CARRY_DT)
    t_release = 0.35
    before = float(hold_torque(params, theta0, carry, t_stop=t_release)[0])
    after = float(hold_torque(params, theta0, carry, t_start=t_release)[0])
    assert before > 2.0 * after  # the approach needs the grip most
    slope = max(float(params.static_coefficient), float(params.sigma_k))
    robot = copy.copy(baxter)
    robot.d_hold = float(params.d0) - 0.5 * (before + after) / slope  # friction between the two
    assert float(hold_margin(params, theta0, robot.d_hold, carry, t_start=t_release)) > 0.0
    assert float(hold_margin(params, theta0, robot.d_hold, carry, t_stop=t_release)) < 0.0
    ctx = types.SimpleNamespace(robot=robot, params=params)  # what the check reads of a context
    with pytest.raises(CandidateFailed, match="carrying grip slips"):
        braking._hold(ctx, early, theta0, t_release)

    late = _Bump(baxter.neutral, step, 0.25, 0.5, 0.5)  # at rest through the carry
    carry = braking.forcing_table(baxter, late, 0.0, dt=braking.CARRY_DT)
    held = float(hold_torque(params, theta0, carry, t_stop=0.15)[0])
    swing = float(hold_torque(params, theta0, carry, t_start=0.15)[0])
    assert swing > 2.0 * held
    robot.d_hold = float(params.d0) - 0.5 * (held + swing) / slope
    margin = braking._hold(ctx, late, theta0, 0.15)
    assert margin == pytest.approx(slope * (float(params.d0) - robot.d_hold) - held, rel=1e-9)
