"""The release's continuous finger distance beside the paper's five distances, same run.

    .venv/bin/python benchmarks/release_range.py              # 7 repeats
    .venv/bin/python benchmarks/release_range.py --repeats 3

* continuous: ``solve_release(..., d_range=(6.5 mm, 48.2 mm))`` (Baxter's right hand; the
  search runs up to the holding limit) with ``NoiseModel.paper()``, on exp1's task (g_p 9.81,
  alpha -90 deg, 6 -> 0 deg) and a 64-sample ``Forcing.line_brake`` table (0.8 m/s braked to
  rest in 0.1 s straight down).
* baseline: the same call with the paper's five distances (``d_set`` only).
* Compile time (first call) apart; warm figures are medians of ``--repeats`` calls, the two
  alternating; ratio = baseline time / continuous time (below 1: the continuous search is
  slower). Also printed: rollouts per call and each choice's success estimate (256 draws).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

from jaxpivot.action.noise import NoiseModel
from jaxpivot.action.release import solve_release
from jaxpivot.pivot.forcing import Forcing
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams

DELTA = math.radians(2.86)


def _call(d_range):
    f = Forcing.line_brake(9.81, -math.pi / 2, (0.0, -0.8), 0.0, 0.1, K=64)
    t0 = time.perf_counter()
    a = solve_release(ObjectParams.paper(), math.radians(6.0), 0.0, f,
                      d_set=PAPER_FINGER_DISTANCES, window=(0.0, 0.1), delta=DELTA,
                      noise=NoiseModel.paper(), d_range=d_range)  # fmt: skip
    return time.perf_counter() - t0, a


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    print(f"cpus {os.cpu_count()}, load {os.getloadavg()[0]:.2f}")
    rows = {"paper set": None, "continuous": (0.0065, 0.0482)}
    first = {k: _call(v)[0] for k, v in rows.items()}
    times = {k: [] for k in rows}
    acts = {}
    for _ in range(args.repeats):
        for k, v in rows.items():
            dt, acts[k] = _call(v)
            times[k].append(dt)
    base = statistics.median(times["paper set"])
    print(f"{'search':12s} {'first [s]':>10s} {'median [s]':>11s} {'ratio':>6s} "
          f"{'rollouts':>9s} {'d [mm]':>7s} {'P(hit)':>7s}")
    for k in rows:
        med = statistics.median(times[k])
        a = acts[k]
        print(f"{k:12s} {first[k]:10.3f} {med:11.3f} {base / med:6.2f} {a.rollouts:9d} "
              f"{a.d * 1e3:7.2f} {a.success_probability:7.3f}")


if __name__ == "__main__":
    main()
