"""Cold start: the first answer of a fresh process, beside the floor of importing the stack.

    .venv/bin/python benchmarks/coldstart.py              # 3 runs of each measurement
    .venv/bin/python benchmarks/coldstart.py --runs 1     # quicker
    .venv/bin/python benchmarks/coldstart.py --compiles exp2   # what a cold plan compiles

Every measurement runs in a fresh subprocess (``python -c ...``, wall time of the whole process)
and is repeated ``--runs`` times; the table gives medians and the ratio to the floor measured in
the same run (issue 15):

* floor: ``import jax, pinocchio, ompl, casadi, matplotlib`` and one tiny ``jnp`` operation;
* ``jaxpivot plan SCENE`` with the persistent compilation cache off (``JAXPIVOT_XLA_CACHE=off``);
* the same with the cache filled by one earlier run (a fresh folder per measurement);
* the README's library example (a plan of exp2 and a robust action), cache off;
* the first ``rest_angle`` on 10k values, and the first ``solve_action`` (default method), cache
  off;
* ``plan`` with the cache filled and ``--no-figures`` (what the three PNG figures cost);
* ``plan_task('exp2')`` from the library, cache off, with the stop model compiled ahead on a
  background thread (the default) and without (``compile_ahead=False``).

``--compiles SCENE`` plans one scene in-process with ``jax_log_compiles`` on and lists every XLA
compilation: the kernel, its argument shapes, and the compile time, summed per kernel.

``--stages SCENE`` runs ``jaxpivot plan SCENE --out DIR --force`` in fresh processes with the
persistent cache filled (``--runs`` of them; ``--cache off`` for none) and splits each into
stages: the imports, ``plan_task``, each figure (drawing and saving), the other files, the replay
page, and the process's start and exit; wall and CPU seconds (the CPU of the whole process, its
background compilation threads included), medians, and what JAX traced and lowered meanwhile.

jaxpivot is byte-compiled first (``__pycache__``, as a wheel install is; ``--no-bytecode``
skips it: a checkout under ``PYTHONDONTWRITEBYTECODE=1`` then compiles its modules in every
process).

Every table gives CPU seconds beside the wall time (the children's user + system time): the
machine may be shared, and the CPU time is what a busy machine pays.
"""

from __future__ import annotations

import argparse
import collections
import logging
import os
import re
import statistics
import tempfile
import time

from _coldstart_common import FLOOR, ensure_bytecode, run_python
from _coldstart_common import env_for as _env

EXAMPLE = (
    "import numpy as np, jaxpivot as jp; plan = jp.plan_task(jp.load_scene('exp2')); "
    "params = jp.ObjectParams.paper(); "
    "jp.solve_action(params, np.deg2rad(24), 0.0, 9.7, np.deg2rad(-169), "
    "method=jp.Robust(n_samples=64))"
)
REST = (
    "import numpy as np, jaxpivot as jp; p = jp.ObjectParams.paper(); "
    "jp.rest_angle(p, 0.4, -np.linspace(0, 21, 10_000), 0.0179, 9.7, np.deg2rad(-169))"
)
SOLVE = (
    "import numpy as np, jaxpivot as jp; p = jp.ObjectParams.paper(); "
    "jp.solve_action(p, np.deg2rad(24), 0.0, 9.7, np.deg2rad(-169))"
)
LIBPLAN = "import jaxpivot as jp; jp.plan_task('exp2', compile_ahead={ahead})"
PLAN = ("from jaxpivot.cli.app import main; "
        "main(['plan', '{scene}', '--out', '{out}', '--force'{extra}])")  # fmt: skip


STORE_OFF = "import jaxpivot.cache as c; c.kernel_folder = lambda: None; "


def _run(code: str, env: dict) -> tuple[float, float]:
    """(wall, CPU) seconds of ``python -c code`` in a fresh process; raises if it fails."""
    return run_python(["-c", code], env)[:2]


def measure(runs: int, scenes) -> list[tuple[str, list[tuple[float, float]]]]:
    """(name, (wall, CPU) per run) per measurement, ``runs`` each, interleaved run by run."""
    rows: dict[str, list[tuple[float, float]]] = collections.defaultdict(list)
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(runs):
            rows["floor"].append(_run(FLOOR, _env(None)))
            for scene in scenes:
                out = os.path.join(tmp, f"{scene}_{k}")
                plan = PLAN.format(scene=scene, out=out, extra="")
                bare = PLAN.format(scene=scene, out=out, extra=", '--no-figures'")
                rows[f"plan {scene}, cache off"].append(_run(plan, _env(None)))
                cache = os.path.join(tmp, f"cache_{scene}_{k}")
                _run(plan, _env(cache))  # fills the cache
                rows[f"plan {scene}, cache filled"].append(_run(plan, _env(cache)))
                rows[f"plan {scene} --no-figures, filled"].append(_run(bare, _env(cache)))
                if scene == "exp2":  # what the kernel store saves (the same filled cache)
                    rows["plan exp2, filled, kernel store off"].append(
                        _run(STORE_OFF + plan, _env(cache)))
            for ahead in (True, False):
                rows[f"plan_task exp2, ahead {'on' if ahead else 'off'}, cache off"].append(
                    _run(LIBPLAN.format(ahead=ahead), _env(None)))
            rows["README example, cache off"].append(_run(EXAMPLE, _env(None)))
            rows["first rest_angle (10k), cache off"].append(_run(REST, _env(None)))
            rows["first solve_action, cache off"].append(_run(SOLVE, _env(None)))
    return list(rows.items())


def print_table(rows) -> None:
    floor = statistics.median(w for w, _ in dict(rows)["floor"])
    print(f"{'measurement':<38} {'median s':>9} {'x floor':>8} {'+ s':>7} {'CPU s':>6}  "
          "runs (wall)")
    for name, runs in rows:
        med = statistics.median(w for w, _ in runs)
        cpu = statistics.median(c for _, c in runs)
        print(f"{name:<38} {med:>9.2f} {med / floor:>8.2f} {med - floor:>7.2f} {cpu:>6.2f}  "
              + " ".join(f"{w:.2f}" for w, _ in runs))  # fmt: skip


class _Compiles(logging.Handler):
    """Collects (kernel, shapes, seconds) from JAX's compile log lines."""

    START = re.compile(r"Compiling (\S+) with global shapes and types \((.*?)\)\. Argument")
    DONE = re.compile(r"Finished XLA compilation of (\S+) in ([0-9.eE+-]+) sec")

    def __init__(self):
        super().__init__()
        self.shapes: dict[str, str] = {}
        self.rows: list[tuple[str, str, float]] = []

    def emit(self, record):
        msg = record.getMessage()
        if m := self.START.search(msg):
            self.shapes[m.group(1)] = m.group(2)
        elif m := self.DONE.search(msg):
            name = m.group(1)
            self.rows.append((name, self.shapes.pop(name, "?"), float(m.group(2))))


def compiles(scene: str) -> None:
    """Plan ``scene`` cold in this process and list what XLA compiled."""
    import jax

    handler = _Compiles()
    for name in ("jax._src.interpreters.pxla", "jax._src.dispatch", "jax._src.compiler"):
        log = logging.getLogger(name)
        log.addHandler(handler)
        log.setLevel(logging.DEBUG)
    jax.config.update("jax_log_compiles", True)
    from jaxpivot.task.algorithm1 import plan_task

    t = time.perf_counter()
    plan_task(scene)
    wall = time.perf_counter() - t
    per = collections.defaultdict(lambda: [0, 0.0, set()])
    for name, shapes, secs in handler.rows:
        per[name][0] += 1
        per[name][1] += secs
        dims = sorted(set(re.findall(r"\w+\[[0-9,]+\]", shapes)), key=len)
        per[name][2].add(" ".join(dims[-3:]) or "scalars")
    total = sum(r[2] for r in handler.rows)
    print(f"cold plan_task({scene!r}): {wall:.2f} s wall, {len(handler.rows)} XLA compilations, "
          f"{total:.2f} s compiling")  # fmt: skip
    print(f"{'kernel':<40} {'count':>5} {'compile s':>9}  array shapes (per compilation)")
    for name, (count, secs, shapes) in sorted(per.items(), key=lambda kv: -kv[1][1])[:25]:
        print(f"{name[:40]:<40} {count:>5} {secs:>9.2f}  {' | '.join(sorted(shapes))[:90]}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="fresh processes per measurement")
    ap.add_argument("--scenes", default="exp1,exp2,exp3")
    ap.add_argument("--compiles", metavar="SCENE", help="list a cold plan's compilations")
    ap.add_argument("--stages", metavar="SCENE", help="split `jaxpivot plan SCENE` in stages")
    ap.add_argument("--cache", choices=("filled", "off"), default="filled",
                    help="--stages: with the persistent cache filled (default) or off")
    ap.add_argument("--no-bytecode", action="store_true",
                    help="do not byte-compile jaxpivot first (a checkout without __pycache__)")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"{os.cpu_count()} CPU cores, load average {load:.1f}")
    print(ensure_bytecode(not args.no_bytecode))
    if args.compiles:
        os.environ["JAXPIVOT_PROGRESS"] = "0"
        compiles(args.compiles)
        return
    if args.stages:
        from coldstart_stages import stages

        stages(args.stages, args.runs, args.cache == "filled")
        return
    print_table(measure(args.runs, [s for s in args.scenes.split(",") if s]))


if __name__ == "__main__":
    main()
