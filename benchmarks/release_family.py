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
lane bucket are compiled; the variants' calls interleaved, one of each per round, so that a
change of the machine's load falls on all of them alike; also the process's CPU time per
call, all threads, which a loaded machine inflates far less than the wall time), and each
variant's warm time over the optimum alone's. The optimum alone is "today's" action space
of issue 28's speed goal: on a scene whose split may turn its pivot pose
(``pivot_orientation_tolerance_deg`` > 0, exp3) also with the tolerance set to 0 (no
pivot-pose search).

Run: ``.venv/bin/python benchmarks/release_family.py [--scenes exp1,exp2] [--n 1000]
[--widened]``.
"""

from __future__ import annotations

import argparse
import dataclasses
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


def _scenes(scene: str):
    """(the scene as shipped, the same without the pivot-pose search: tolerance 0)."""
    from jaxpivot.task.scene import load_scene

    sc = load_scene(scene)
    off = dataclasses.replace(sc, integration=dataclasses.replace(
        sc.integration, pivot_orientation_tolerance=0.0))  # fmt: skip
    return sc, off


def measure(scene: str, runs: dict, n: int, seed: int, warmup: int, repeat: int) -> dict:
    """Plan ``scene`` with each variant's (scene, action options) of ``runs`` (warm-up calls,
    then timed ones, one call of each variant per round) and simulate each's last plan."""
    for _ in range(warmup):
        for sc, options in runs.values():
            plan_task(sc, action_options=options)
    times: dict = {k: [] for k in runs}
    cpu: dict = {k: [] for k in runs}
    plans: dict = {}
    for _ in range(repeat):
        for k, (sc, options) in runs.items():
            t0, c0 = time.perf_counter(), time.process_time()
            plans[k] = plan_task(sc, action_options=options)
            times[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    return {k: {**_row(plans[k], times[k], n, seed), "cpu_s": statistics.median(cpu[k])}
            for k in runs}  # fmt: skip


def _row(plan, times, n: int, seed: int) -> dict:
    """The chosen pivot's figures, the simulated single shot and the median warm time."""
    piv = plan.pivots[0]
    res = simulate(plan, NoiseModel.paper(), n=n, seed=seed)
    info = piv.action.info
    return {"share": info.get("speed_share", 1.0), "brake": info.get("brake_share", 1.0),
            "run_up_mm": 1e3 * info.get("run_up", 0.0), "d_mm": piv.d * 1e3,
            "theta_f_deg": math.degrees(piv.theta_f), "theta_d_deg": math.degrees(piv.theta_d),
            "estimate": piv.action.success_probability, "single": res.success_rate,
            "warm_s": statistics.median(times), "times": times}  # fmt: skip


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
          "| single shot | warm s | warm CPU s |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"
          "---:|")
    for scene in a.scenes.split(","):
        shipped, off = _scenes(scene)
        runs = {k: (shipped, v) for k, v in variants(a).items()}
        if shipped.integration.pivot_orientation_tolerance > 0:  # today's: no pose search
            runs["optimum, tolerance 0"] = (off, VARIANTS["optimum"])
        out = measure(scene, runs, a.n, a.seed, a.warmup, a.repeat)
        base = "optimum, tolerance 0" if "optimum, tolerance 0" in out else "optimum"
        for k, r in out.items():
            print(f"| {scene} | {k} | {r['share']:.2f} | {r['brake']:.2f} | "
                  f"{r['run_up_mm']:.0f} | {r['d_mm']:.2f} | "
                  f"{r['theta_f_deg']:.2f} ({r['theta_d_deg']:.0f}) | {r['estimate']:.3f} | "
                  f"{100 * r['single']:.1f} % | {r['warm_s']:.3f} | {r['cpu_s']:.3f} |",
                  flush=True)  # fmt: skip
        for k in out:
            if k != base:
                ratio = out[k]["warm_s"] / out[base]["warm_s"]
                cpu = out[k]["cpu_s"] / out[base]["cpu_s"]
                print(f"| {scene} | warm {k} ÷ {base} | | | | | | | | {ratio:.2f} | {cpu:.2f} |",
                      flush=True)
        print("  (timed calls, s: " + "; ".join(
            f"{k} " + ", ".join(f"{t:.2f}" for t in r["times"]) for k, r in out.items())
            + ")", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
