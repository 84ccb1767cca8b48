"""The release speed as part of the action (issue 28): the timing family against the optimum alone.

Each scene is planned at the library's defaults (the family: the time-optimal rest-to-rest
timing and cruises capped at 0.9 and 0.8 of its peak speed, ``speed_shares``), with the
time optimum alone (``action_options={"speed_shares": (1.0,)}``: the action space before
issue 28, the release during the optimum's braking only) and with the widened family
(``--widened``: every cruise also braked at ``--brakes`` of the limits' room,
``brake_shares``, and the longer run-ups ``--run-ups`` m, ``run_up``), side by side in one
process. For each: the chosen member's share, braking share and run-up, d, the planned rest
angle, the planner's estimate, the simulated single shot (``simulate``,
``NoiseModel.paper()``, success on the true angle within delta) and the warm planning time
(median of ``--repeat`` calls after ``--warmup`` calls, so that the stop kernels of every
lane bucket are compiled), and each variant's warm time over the optimum alone's.

Run: ``.venv/bin/python benchmarks/release_family.py [--scenes exp1,exp2] [--n 1000]
[--widened]``.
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


def variants(a) -> dict:
    """The action spaces measured: the defaults, the optimum alone, and with ``--widened``
    the family with gentler brakings and run-ups."""
    out = dict(VARIANTS)
    if a.widened:
        out["widened"] = {"brake_shares": tuple(float(x) for x in a.brakes.split(",")),
                          "run_up": tuple(float(x) for x in a.run_ups.split(","))}
    return out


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
    info = piv.action.info
    return {"share": info.get("speed_share", 1.0), "brake": info.get("brake_share", 1.0),
            "run_up_mm": 1e3 * info.get("run_up", 0.0), "d_mm": piv.d * 1e3,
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
    ap.add_argument("--widened", action="store_true", help="also the widened family")
    ap.add_argument("--brakes", default="1.0,0.7", help="its brake_shares")
    ap.add_argument("--run-ups", default="0.05,0.1", help="its run_up lengths, m")
    a = ap.parse_args()
    print("| scene | action space | share | brake | run-up mm | d mm | θ_f (θ_d) deg | estimate "
          "| single shot | warm s |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for scene in a.scenes.split(","):
        out = {k: measure(scene, v, a.n, a.seed, a.warmup, a.repeat)
               for k, v in variants(a).items()}  # fmt: skip
        for k, r in out.items():
            print(f"| {scene} | {k} | {r['share']:.2f} | {r['brake']:.2f} | "
                  f"{r['run_up_mm']:.0f} | {r['d_mm']:.2f} | "
                  f"{r['theta_f_deg']:.2f} ({r['theta_d_deg']:.0f}) | {r['estimate']:.3f} | "
                  f"{100 * r['single']:.1f} % | {r['warm_s']:.3f} |", flush=True)
        for k in out:
            if k != "optimum":
                ratio = out[k]["warm_s"] / out["optimum"]["warm_s"]
                print(f"| {scene} | warm {k} ÷ optimum | | | | | | | | {ratio:.2f} |",
                      flush=True)


if __name__ == "__main__":
    main()
