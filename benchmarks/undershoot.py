"""A release that aims short of theta_d (``undershoot``, issue 18 D) against the default aim.

Each scene is planned twice (undershoot 0 = the default, and ``--undershoot-deg``), then both
plans are executed ``--n`` times in simulation on the same draws (``simulate``, the paper's
noise with the camera's calibration bias, success on the true angle, the camera's view in
brackets): the robust single shot and the full strategy (at most one corrective re-pivot where
the perceived miss exceeds delta / 2, as the demo). Printed per scene: the planned rest angle,
both rates, and the ratio of the full strategy's success with the undershoot to the default's.

Run: ``.venv/bin/python benchmarks/undershoot.py [--n 1000] [--undershoot-deg 12]`` (about
two minutes).
"""

from __future__ import annotations

import argparse
import math
import time

from jaxpivot.action.noise import NoiseModel
from jaxpivot.sim.execution import simulate
from jaxpivot.task.algorithm1 import plan_task
from jaxpivot.task.scene import load_scene

SCENES = ("exp1", "exp2", "exp3")


def rates(scene, undershoot: float, n: int, seed: int) -> dict:
    """Plan ``scene`` with ``undershoot`` (rad) and simulate its single shot and full strategy."""
    t0 = time.perf_counter()
    plan = plan_task(scene, undershoot=undershoot)
    t_plan = time.perf_counter() - t0
    delta = scene.integration.delta
    kw = dict(n=n, seed=seed, scene=scene, repivot_threshold=delta / 2)
    single = simulate(plan, NoiseModel.paper(), **kw)
    full = simulate(plan, NoiseModel.paper(), corrective=True, **kw)
    return {"theta_f": math.degrees(plan.pivots[-1].theta_f), "d": plan.pivots[-1].d,
            "single": (single.success_rate, single.perceived_success_rate),
            "full": (full.success_rate, full.perceived_success_rate), "plan_s": t_plan}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="simulated executions per plan")
    ap.add_argument("--undershoot-deg", type=float, default=12.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    u = math.radians(args.undershoot_deg)
    print(f"n = {args.n}, seed {args.seed}; success on the true angle (camera-perceived)")
    print(f"{'scene':6s} {'undershoot':>10s} {'theta_f':>8s} {'d mm':>6s} {'single shot':>16s} "
          f"{'full strategy':>16s} {'full / default':>14s}")  # fmt: skip
    for name in SCENES:
        scene = load_scene(name)
        base = rates(scene, 0.0, args.n, args.seed)
        aimed = rates(scene, u, args.n, args.seed)
        for label, r in (("0 deg", base), (f"{args.undershoot_deg:g} deg", aimed)):
            s, f = r["single"], r["full"]
            print(f"{name:6s} {label:>10s} {r['theta_f']:8.2f} {r['d'] * 1e3:6.2f} "
                  f"{s[0]:7.1%} ({s[1]:5.1%}) {f[0]:7.1%} ({f[1]:5.1%}) "
                  f"{f[0] / max(base['full'][0], 1e-9):14.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
