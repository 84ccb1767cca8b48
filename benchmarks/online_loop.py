"""The on-line estimation loop (``execute_online``) with its station pivots as real motions
under the braking stop model, learning against not learning (issue 28, part 4), on the demo's
scenes.

Per scene: the default plan (``plan_task(scene)``), its 8 stations (``stations_along``), the
true object ``mismatched(nominal)`` (mu x 1.3, sigma_k x 0.8), ``NoiseModel.paper()``, the
default ``accept`` (delta / 2), ``n`` runs (seed fixed). For ``learn=True`` and
``learn=False`` under the braking model, and for comparison the paper's instantaneous loop
(``stop_model="instantaneous"``, ``learn=True``, the demo's finger distances and action
solver, as ``jaxpivot demo`` runs it): success on the true angle within delta after the
first station and after the last, mean pivots, the share of station pivots made on a
re-pivot motion (not the path's braking), the runs refused at some station (no landing
release), and the wall time.

Run: ``.venv/bin/python benchmarks/online_loop.py [--n 30] [--scenes exp1,exp2,exp3]``.
Slow (about a second per run and station pivot on a loaded 2-core machine): run it alone.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from jaxpivot.action.noise import NoiseModel
from jaxpivot.arm.robot import shared_robot
from jaxpivot.cli.demo import _online_distances
from jaxpivot.sim.executor import execute_online, mismatched, stations_along
from jaxpivot.sim.online_braking import REPIVOT
from jaxpivot.task.algorithm1 import plan_task


def _row(name, label, res, seconds) -> str:
    first = float(np.mean(np.abs(res.theta[:, 1] - res.theta_d) <= res.delta))
    piv = res.pivoted
    repiv = float((res.motion == REPIVOT).sum() / max(piv.sum(), 1))
    stuck = float(np.mean(res.infeasible.any(axis=1)))
    return (f"| {name} | {label} | {100 * first:.1f} % | {100 * res.success_rate:.1f} % | "
            f"{res.pivots.mean():.2f} | {100 * repiv:.0f} % | {100 * stuck:.0f} % | "
            f"{seconds:.0f} s |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenes", default="exp1,exp2,exp3")
    args = ap.parse_args()
    print("| scene | loop | success after station 1 | success after the last | mean pivots "
          "| pivots on a re-pivot motion | runs refused at a station | wall |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for name in args.scenes.split(","):
        plan = plan_task(name)
        sc = plan.scene_data
        robot = shared_robot(sc.robot, sc.arm)
        st = stations_along(plan, robot)
        nominal = sc.object.params
        true = mismatched(nominal)
        kw = dict(noise=NoiseModel.paper(), n=args.n, seed=args.seed, delta=sc.integration.delta)
        for label, extra in (("braking, learn", dict(plan=plan, learn=True)),
                             ("braking, nominal", dict(plan=plan, learn=False)),
                             ("instantaneous, learn", dict(
                                 learn=True, method=sc.integration.action_method,
                                 d_set=_online_distances(plan, sc, robot, st),
                                 omega_max=sc.integration.omega_max))):  # fmt: skip
            t0 = time.perf_counter()
            res = execute_online(st, sc.theta0, sc.theta_d, nominal, true, **kw, **extra)
            print(_row(name, label, res, time.perf_counter() - t0), flush=True)
            if label.startswith("braking"):
                med = np.nanmedian(np.abs(res.sigma_k[:, -1] / true.sigma_k - 1))
                print(f"<!-- {name} {label}: median |sigma_k/true - 1| at the end "
                      f"{100 * med:.1f} % (prior "
                      f"{100 * abs(nominal.sigma_k / true.sigma_k - 1):.1f} %)"
                      f"; theta0 {math.degrees(sc.theta0):.1f} deg -->", flush=True)


if __name__ == "__main__":
    main()
