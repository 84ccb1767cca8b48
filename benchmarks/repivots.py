"""The full strategy's corrective re-pivots: the instantaneous eq. 6 model against real
re-pivot motions under the braking stop model (issue 28, part 4), on the three Baxter scenes.

Per scene, on the default plan (``plan_task(scene)``), ``n`` draws of ``NoiseModel.paper()``
(seed fixed), success on the true angle within delta:

* ``single``: the first shot alone;
* ``instant``: at most one re-pivot with the instantaneous model (eq. 6 at the stop pose),
  re-pivot threshold delta/2, as the demo's full-strategy column computed it;
* ``braking``: at most ``--repivots`` re-pivots (default 2: at most 3 pivots), each a planned
  motion (grip, back-off, return with a release during its braking) under the braking model,
  threshold delta/2; ``bins``: the perceived-angle bins some draw needed, of which
  ``planned`` got a motion (the others: no re-pivot lands from there).

Times: simulate's wall time, ``cold`` (first call on the plan: every re-pivot bin's motion is
planned, kernels compile in this process for the instant model's first call) and ``warm``
(the same call again: the motions are cached with the plan), and the ratio warm braking /
warm instant.

Run: ``.venv/bin/python benchmarks/repivots.py [--n 1000] [--repivots 2] [--scenes exp1,exp2]``.
Slow (a plan and a cold braking simulate take minutes per scene): run it alone.
"""

from __future__ import annotations

import argparse
import time

from jaxpivot.action.noise import NoiseModel
from jaxpivot.pivot.params import PAPER_TOLERANCE, ObjectParams
from jaxpivot.sim.correction import plan_corrections
from jaxpivot.sim.execution import simulate
from jaxpivot.task.algorithm1 import plan_task


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def one_scene(name: str, n: int, repivots: int, seed: int) -> dict:
    """Success rates and simulate times of one scene (see the module docstring)."""
    plan = plan_task(name)
    noise, thr = NoiseModel.paper(), plan.delta / 2
    single = simulate(plan, noise, n=n, seed=seed)
    instant_cp = plan_corrections(plan, plan.scene_data, params=plan.params, delta=plan.delta,
                                  instantaneous=True)  # fmt: skip

    def instant():
        return simulate(plan, noise, n=n, seed=seed, corrective=True, max_repivots=1,
                        repivot_threshold=thr, corrections=instant_cp)  # fmt: skip

    def braking():
        return simulate(plan, noise, n=n, seed=seed, corrective=True, max_repivots=repivots,
                        repivot_threshold=thr)  # fmt: skip

    inst, inst_cold = _timed(instant)
    _, inst_warm = _timed(instant)
    brk, brk_cold = _timed(braking)
    _, brk_warm = _timed(braking)
    cp = plan_corrections(plan, params=ObjectParams.paper(), delta=PAPER_TOLERANCE,
                          noise=noise)  # simulate's, no scene given: the paper's object
    planned = sum(not isinstance(m, str) for m in cp.motions.values())
    return {"scene": name, "single": single.success_rate, "instant": inst.success_rate,
            "braking": brk.success_rate, "repivot_rate": brk.repivot_rate,
            "bins": len(cp.motions), "planned": planned, "inst_cold": inst_cold,
            "inst_warm": inst_warm, "brk_cold": brk_cold, "brk_warm": brk_warm}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--repivots", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenes", default="exp1,exp2,exp3")
    args = ap.parse_args()
    print(f"n = {args.n}, seed {args.seed}, NoiseModel.paper(), threshold delta/2, braking: "
          f"at most {args.repivots} re-pivots\n")
    print("| scene | single | instant (1 re-pivot) | braking | re-pivoted | bins (planned) "
          "| instant cold / warm s | braking cold / warm s | warm braking / instant |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in args.scenes.split(","):
        r = one_scene(name, args.n, args.repivots, args.seed)
        print(f"| {name} | {100 * r['single']:.1f} % | {100 * r['instant']:.1f} % | "
              f"{100 * r['braking']:.1f} % | {100 * r['repivot_rate']:.1f} % | "
              f"{r['bins']} ({r['planned']}) | {r['inst_cold']:.2f} / {r['inst_warm']:.2f} | "
              f"{r['brk_cold']:.1f} / {r['brk_warm']:.2f} | "
              f"{r['brk_warm'] / r['inst_warm']:.1f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
