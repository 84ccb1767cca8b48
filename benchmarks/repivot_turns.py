"""Re-pivots at turned poses (jaxpivot.task.repivot_turn) against the stop pose's alone.

Per scene, on the default plan (``plan_task(scene)``), ``n`` draws of ``NoiseModel.paper()``
(seed fixed), success on the true angle within delta, the full strategy at simulate's defaults
(at most two re-pivots, the default trigger):

* ``turned``: the defaults, the bins' re-pivots tried at the stop pose and at turned poses;
* ``stop pose only``: the same corrections with no turned pose to try (the baseline: re-pivots
  before turned poses existed), on the same draws.

For each: the success rate, the bins planned and those with a motion, how many use a turned
pose, and simulate's wall time on a fresh corrections object (``planning``: every bin's motion
planned in that call; kernels warm: a first simulate of each variant ran before) and once more
with the motions cached (``cached``). Ratio: turned / stop pose only, planning time.

Run: ``.venv/bin/python benchmarks/repivot_turns.py [--n 1000] [--seed 321]
[--scenes exp1,exp2,exp3]``. A few minutes per scene on 2 cores: run it alone.
"""

from __future__ import annotations

import argparse
import time

from jaxpivot.action.noise import NoiseModel
from jaxpivot.sim.braking_correction import BrakingCorrections
from jaxpivot.sim.execution import simulate
from jaxpivot.task.algorithm1 import plan_task
from jaxpivot.task.repivot import repivot_context


def _corrections(plan, noise, turned: bool) -> BrakingCorrections:
    ctx = repivot_context(plan, noise=noise)
    piv = plan.pivots[-1]
    cp = BrakingCorrections(plan, ctx, float(piv.theta_d), float(plan.delta), piv.q_stop)
    if not turned:
        cp.turns = []  # nothing to turn to: the stop pose's re-pivots alone
    return cp


def _run(plan, noise, n, seed, turned):
    cp = _corrections(plan, noise, turned)
    t0 = time.perf_counter()
    res = simulate(plan, noise, n=n, seed=seed, corrective=True, corrections=cp)
    planning = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(plan, noise, n=n, seed=seed, corrective=True, corrections=cp)
    cached = time.perf_counter() - t0
    motions = [m for m in cp.motions.values() if not isinstance(m, str)]
    return {"rate": res.success_rate, "bins": len(cp.motions), "planned": len(motions),
            "turned": sum(m.turn is not None for m in motions), "planning": planning,
            "cached": cached}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=321)
    ap.add_argument("--scenes", default="exp1,exp2,exp3")
    args = ap.parse_args()
    noise = NoiseModel.paper()
    print(f"n = {args.n}, seed {args.seed}, NoiseModel.paper(), simulate's defaults\n")
    print("| scene | variant | full strategy | bins (with a motion, turned) | planning s | "
          "cached s | planning ratio |")
    print("|---|---|---:|---|---:|---:|---:|")
    for name in args.scenes.split(","):
        plan = plan_task(name)
        for turned in (False, True):  # warm-up: every kernel either variant uses
            _run(plan, noise, min(args.n, 200), args.seed, turned)
        base = _run(plan, noise, args.n, args.seed, False)
        new = _run(plan, noise, args.n, args.seed, True)
        for label, r in (("stop pose only", base), ("turned (default)", new)):
            ratio = r["planning"] / base["planning"]
            print(f"| {name} | {label} | {100 * r['rate']:.1f} % | {r['bins']} ({r['planned']}, "
                  f"{r['turned']}) | {r['planning']:.1f} | {r['cached']:.1f} | {ratio:.2f} |",
                  flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
