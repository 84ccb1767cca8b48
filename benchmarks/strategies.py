"""Our planner's choices beside the paper's, on the three Baxter scenes (issue 18 A).

Configurations, each planned on every scene with each of ``--seeds`` seeds, back to back
(rotating order, so that load drifts hit them alike), after one warm-up plan:

* ``ours``: the defaults (strategy_order="ours", waypoint_retry="alone", split_rule="success");
* ``paper order``: strategy_order="paper", the other choices ours;
* ``paper``: Algorithms 1 and 2 as written: strategy_order="paper", waypoint_retry="union",
  split_rule="eq12".

Per scene and configuration: the strategy taken (per seed, "-" when no plan), the success
estimate of the (first) pivot's action (the robust solver's Monte-Carlo probability; median),
the plan's duration (s, to the last rest; median) and the planning time (s, median), and the
ratios ours / that configuration of the duration and the planning time. The stop model is the
planner's default (braking) unless ``--stop-model`` says otherwise.

Run: ``.venv/bin/python benchmarks/strategies.py [--seeds 3] [--stop-model braking]``. Slow
(about half a minute per plan): run it alone.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from jaxpivot.errors import TaskInfeasibleError
from jaxpivot.task.algorithm1 import plan_task
from jaxpivot.task.algorithm2 import _success_estimate

SCENES = ("exp1", "exp2", "exp3")
CONFIGS = {
    "ours": {},
    "paper order": {"strategy_order": "paper"},
    "paper": {"strategy_order": "paper", "waypoint_retry": "union", "split_rule": "eq12"},
}


def one_plan(scene: str, seed: int, stop_model: str, options: dict) -> dict:
    """Plan once; the strategy, success estimate, duration and planning time (nan: no plan)."""
    t0 = time.perf_counter()
    try:
        plan = plan_task(scene, seed=seed, stop_model=stop_model, **options)
    except TaskInfeasibleError as e:
        return {"strategy": "-", "success": math.nan, "duration": math.nan,
                "time": time.perf_counter() - t0, "why": str(e)}  # fmt: skip
    return {"strategy": str(plan.strategy), "success": _success_estimate(plan.pivot),
            "duration": plan.duration, "time": time.perf_counter() - t0}  # fmt: skip


def _median(values) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return statistics.median(finite) if finite else math.nan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--stop-model", default="braking", choices=("braking", "impulse", "paper"))
    args = ap.parse_args()
    seeds = list(range(1, args.seeds + 1))
    one_plan("exp1", 1, args.stop_model, {})  # warm-up: compile the JAX parts
    names = list(CONFIGS)
    rows = {(s, c): [] for s in SCENES for c in names}
    for scene in SCENES:
        for k, seed in enumerate(seeds):
            for c in names[k % len(names):] + names[: k % len(names)]:
                rows[scene, c].append(one_plan(scene, seed, args.stop_model, CONFIGS[c]))
    print(f"stop model {args.stop_model}, seeds {seeds}; medians over the seeds that planned\n")
    print("| scene | config | strategy per seed | success est. | duration s | plan s "
          "| duration ours/x | plan time ours/x |")
    print("|---|---|---|---:|---:|---:|---:|---:|")
    failures = []
    for scene in SCENES:
        ours = rows[scene, "ours"]
        d0, t0 = _median([r["duration"] for r in ours]), _median([r["time"] for r in ours])
        for c in names:
            rs = rows[scene, c]
            d, t = _median([r["duration"] for r in rs]), _median([r["time"] for r in rs])
            print(f"| {scene} | {c} | {', '.join(r['strategy'] for r in rs)} | "
                  f"{_median([r['success'] for r in rs]):.3f} | {d:.3f} | {t:.2f} | "
                  f"{d0 / d:.3f} | {t0 / t:.2f} |")
            failures += [(scene, c, r["why"]) for r in rs[:1] if "why" in r]
    for scene, c, why in failures:
        print(f"\n{scene}, {c}, no plan (first seed): {why}")


if __name__ == "__main__":
    main()
