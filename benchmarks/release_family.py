"""The release speed as part of the action (issue 28): the timing family against the optimum alone.

Each scene is planned at the library's defaults (the family: the time-optimal rest-to-rest
timing and cruises capped at 0.9 and 0.8 of its peak speed, ``speed_shares``) and with the
time optimum alone (``action_options={"speed_shares": (1.0,)}``: the action space before
issue 28, the release during the optimum's braking only), side by side in one process. For
each: the chosen member's share, d, the planned rest angle, the planner's estimate, the
simulated single shot (``simulate``, ``NoiseModel.paper()``, success on the true angle within
delta) and the warm planning time (median of ``--repeat`` calls after ``--warmup`` calls, so
that the stop kernels of every lane bucket are compiled).

Run: ``.venv/bin/python benchmarks/release_family.py [--scenes exp1,exp2] [--n 1000]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from jaxpivot.action.noise import NoiseModel
from jaxpivot.sim.execution import simulate
from jaxpivot.task.algorithm1 import plan_task

VARIANTS = {"family": None, "optimum": {"speed_shares": (1.0,)}}


def measure(scene: str, options, n: int, seed: int, warmup: int, repeat: int) -> dict:
    """Plan ``scene`` with action ``options`` (warm-up calls, then timed ones) and simulate."""
    for _ in range(warmup):
        plan_task(scene, action_options=options)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        plan = plan_task(scene, action_options=options)
        times.append(time.perf_counter() - t0)
    piv = plan.pivots[0]
    res = simulate(plan, NoiseModel.paper(), n=n, seed=seed)
    return {"share": piv.action.info.get("speed_share", 1.0), "d_mm": piv.d * 1e3,
            "theta_f_deg": math.degrees(piv.theta_f), "theta_d_deg": math.degrees(piv.theta_d),
            "estimate": piv.action.success_probability, "single": res.success_rate,
            "warm_s": statistics.median(times)}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="exp1,exp2,exp3")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=321)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    print("| scene | action space | share | d mm | θ_f (θ_d) deg | estimate | single shot "
          "| warm s |\n|---|---|---:|---:|---:|---:|---:|---:|")
    for scene in a.scenes.split(","):
        out = {k: measure(scene, v, a.n, a.seed, a.warmup, a.repeat) for k, v in VARIANTS.items()}
        for k, r in out.items():
            print(f"| {scene} | {k} | {r['share']:.2f} | {r['d_mm']:.2f} | "
                  f"{r['theta_f_deg']:.2f} ({r['theta_d_deg']:.0f}) | {r['estimate']:.3f} | "
                  f"{100 * r['single']:.1f} % | {r['warm_s']:.3f} |", flush=True)
        ratio = out["family"]["warm_s"] / out["optimum"]["warm_s"]
        print(f"| {scene} | warm family ÷ optimum | | | | | | {ratio:.2f} |", flush=True)


if __name__ == "__main__":
    main()
