"""Compiled action searches: refine's coarse grid rounded up to a multiple of 8 points.

    .venv/bin/python benchmarks/search_kernels.py             # 2 runs of each variant
    .venv/bin/python benchmarks/search_kernels.py --runs 1

Refine's coarse grid has spacing at most ``grid_step`` over ``[0, omega_max]``; a search kernel
is compiled per grid length, and ``omega_max`` (the arm's reach) differs per segment. The
library rounds the point count up to a multiple of ``COARSE_MULTIPLE`` (8). The baseline, in
the same run, is the exact count (``COARSE_MULTIPLE = 1``, set in the measured process).

Each variant plans the paper's three scenes with the paper's instantaneous stop
(``plan_task(scene, stop_model="paper")``, the gripper at exp3's split pose in the path's
orientation, as ``tests/test_task.py`` plans them) in one fresh process with the persistent
compilation cache off, and reports the wall time per scene, the searches compiled and the
plans' (theta_f, d, omega0), which must agree between the variants.
"""

from __future__ import annotations

import argparse
import json
import statistics

from _coldstart_common import env_for, run_python

CODE = """
import dataclasses, json, sys, time
import jaxpivot as jp
from jaxpivot.action import solve
solve.COARSE_MULTIPLE = int(sys.argv[1])
rows = []
for name in ("exp1", "exp2", "exp3"):
    s = jp.load_scene(name)
    s = dataclasses.replace(s, integration=dataclasses.replace(
        s.integration, pivot_orientation_tolerance=0.0))
    t = time.perf_counter()
    p = jp.plan_task(s, stop_model="paper").pivot
    rows.append([name, time.perf_counter() - t, p.theta_f, p.d, p.omega0])
print(json.dumps({"rows": rows, "searches": solve._search_jit._cache_size()}))
"""


def measure(multiple: int, runs: int) -> dict:
    """Median wall s per scene and of the process, the searches compiled, the plans."""
    out = []
    for _ in range(runs):
        wall, cpu, stdout = run_python(["-c", CODE, str(multiple)], env_for(None))
        res = json.loads(stdout.strip().splitlines()[-1])
        out.append((wall, cpu, res))
    med = statistics.median
    per_scene = [med([r[2]["rows"][i][1] for r in out]) for i in range(3)]
    return {"process": med([r[0] for r in out]), "cpu": med([r[1] for r in out]),
            "scenes": per_scene, "searches": out[0][2]["searches"],
            "plans": [row[2:] for row in out[0][2]["rows"]]}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=2, help="fresh processes per variant")
    args = ap.parse_args()
    exact, rounded = measure(1, args.runs), measure(8, args.runs)
    print(f"plan_task(stop_model='paper') on exp1-exp3, one fresh process, cache off, "
          f"medians of {args.runs}")  # fmt: skip
    print(f"{'coarse grid':24s} {'exp1 s':>7s} {'exp2 s':>7s} {'exp3 s':>7s} {'process s':>9s} "
          f"{'CPU s':>6s} {'searches':>8s}")  # fmt: skip
    for label, r in (("exact count (baseline)", exact), ("multiple of 8", rounded)):
        print(f"{label:24s} " + " ".join(f"{x:7.2f}" for x in r["scenes"])
              + f" {r['process']:9.2f} {r['cpu']:6.1f} {r['searches']:8d}")
    print(f"ratio (baseline / rounded), whole process: {exact['process'] / rounded['process']:.2f}")
    same = all(abs(a - b) <= 1e-6 * max(1.0, abs(a))
               for pa, pb in zip(exact["plans"], rounded["plans"], strict=True)
               for a, b in zip(pa, pb, strict=True))  # fmt: skip
    print(f"plans (theta_f rad, d m, omega0 rad/s) agree to 1e-6: {same}")
    for name, pa, pb in zip(("exp1", "exp2", "exp3"), exact["plans"], rounded["plans"],
                            strict=True):  # fmt: skip
        print(f"  {name}: exact {[round(x, 6) for x in pa]}  rounded {[round(x, 6) for x in pb]}")


if __name__ == "__main__":
    main()
