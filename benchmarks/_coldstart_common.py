"""What ``coldstart.py`` and ``coldstart_stages.py`` share: the floor's code and how a fresh
Python process is run and timed (wall and CPU seconds). Both import it; neither imports the
other's names, so the two scripts form no import circle."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time

FLOOR = ("import jax, jax.numpy as jnp, pinocchio, ompl, casadi, matplotlib; "
         "jnp.ones(3).sum().block_until_ready()")  # fmt: skip


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def run_python(argv: list[str], env: dict) -> tuple[float, float, str]:
    """(wall s, CPU s, stdout) of ``python *argv`` in a fresh process; raises if it fails."""
    cpu, t = _children_cpu(), time.perf_counter()
    done = subprocess.run([sys.executable, *argv], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)[:80]}... failed:\n{done.stderr[-2000:]}")
    return wall, _children_cpu() - cpu, done.stdout


def ensure_bytecode(enabled: bool = True) -> str:
    """Compile jaxpivot's sources to bytecode (``__pycache__``), as installing the wheel does
    (pip byte-compiles what it installs), so that the measured processes read it; returns a
    line saying so. A checkout run with ``PYTHONDONTWRITEBYTECODE=1`` (this sandbox sets it)
    has none, and every fresh process then compiles jaxpivot's modules itself: measured
    0.20 s -> 0.40 s for the CLI's planning modules alone. ``enabled=False``
    (``--no-bytecode``) leaves the tree as it is."""
    import compileall
    from pathlib import Path

    import jaxpivot

    pkg = Path(jaxpivot.__file__).resolve().parent
    if not enabled:
        flag = os.environ.get("PYTHONDONTWRITEBYTECODE", "")
        return f"bytecode: as found (PYTHONDONTWRITEBYTECODE={flag!r})"
    ok = compileall.compile_dir(str(pkg), quiet=1)
    return (f"bytecode: compiled for {pkg} ({'ok' if ok else 'some files failed'}), as a "
            "wheel install has")


def env_for(cache: str | None) -> dict:
    """The environment of a measured process: no progress bar, the persistent compilation
    cache in folder ``cache`` (None: off)."""
    env = dict(os.environ, JAXPIVOT_PROGRESS="0")
    env["JAXPIVOT_XLA_CACHE"] = cache or "off"
    return env


if __name__ == "__main__":  # `make bench` runs every script: this one is a library of the two
    print("_coldstart_common.py holds what coldstart.py and coldstart_stages.py share; "
          "nothing to do")  # fmt: skip
