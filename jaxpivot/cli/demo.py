"""``jaxpivot demo``: the main job — plan the paper's three experiments and report.

Plans exp1, exp2 and exp3 (robots/baxter/scenes), prints a table (scene, strategy, d*, omega0*,
|v*|, predicted theta_f, duration, planning time), writes each plan's files to
``--out/<scene>/`` and, where the simulation module is present, the simulated success rates
under the paper's error sources for three policies and a Fig.-6-style box plot.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

SCENES = ("exp1", "exp2", "exp3")


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("demo", help="plan the paper's three experiments and report",
                       description=__doc__.split("\n\n")[1])  # fmt: skip
    p.add_argument("--out", default="demo_out", help="output folder (default demo_out)")
    p.add_argument("--scenes", default=",".join(SCENES), help="comma-separated scene names")
    p.add_argument("--n", type=int, default=1000, help="simulated executions per policy")
    p.add_argument("--seed", type=int, default=0, help="simulation seed")
    p.add_argument("--no-sim", action="store_true", help="skip the simulated success rates")
    return p


def run(args) -> int:
    import numpy as np

    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.cli.plan import format_plan
    from jaxpivot.task.algorithm1 import plan_task
    from jaxpivot.task.output import write_plan
    from jaxpivot.task.scene import load_scene

    out = Path(args.out)
    rows, plans = [], {}
    for name in [s.strip() for s in args.scenes.split(",") if s.strip()]:
        scene = load_scene(name)
        t0 = time.perf_counter()
        plan = plan_task(scene)
        dt = time.perf_counter() - t0
        plans[name] = (scene, plan)
        robot = shared_robot(scene.robot, scene.arm)
        write_plan(plan, robot, out / name)
        p = plan.pivot
        rows.append((name, plan.strategy, p.d * 1000, p.omega0, p.speed,
                     np.rad2deg(p.theta_f), np.rad2deg(p.theta_d), plan.duration, dt))  # fmt: skip
        print(format_plan(plan, dt), file=sys.stderr)
    head = ("scene", "strategy", "d* [mm]", "omega0* [rad/s]", "|v*| [m/s]", "theta_f [deg]",
            "theta_d [deg]", "duration [s]", "planning [s]")  # fmt: skip
    print(_table(head, rows))
    summary = {"plans": [dict(zip(head, r, strict=True)) for r in rows]}
    if not args.no_sim:
        sim_rows = _simulate(plans, args, out)
        if sim_rows:
            print()
            keys = list(sim_rows[0])
            print(_table(keys, [tuple(r[k] for k in keys) for r in sim_rows]))
            summary["simulation"] = sim_rows
    out.mkdir(parents=True, exist_ok=True)
    (out / "demo.json").write_text(json.dumps(summary, indent=2, default=float))
    print(f"\noutputs in {out}/", file=sys.stderr)
    return 0


def _simulate(plans, args, out):
    """Success rates under NoiseModel.paper() for three policies (issue 9): the paper's
    (Q-learning action, single shot), the robust choice (single shot), and the full strategy
    (robust + at most one corrective re-pivot where the perceived error exceeds delta/2)."""
    from jaxpivot.sim import execution as sim
    from jaxpivot.task.algorithm1 import plan_task

    entries = []
    for _name, (scene, plan) in plans.items():
        entries.append({"scene": scene, "robust": plan,
                        "paper": plan_task(scene, method="qlearning")})  # fmt: skip
    delta = min(scene.integration.delta for scene, _ in plans.values())
    rows, results = sim.success_table(entries, n=args.n, seed=args.seed, return_results=True,
                                      repivot_threshold=delta / 2)  # fmt: skip
    sim.plot_errors(results, out / "errors_boxplot.png")
    keep = ("scene", "policy", "method", "success_rate", "within_5deg", "repivot_rate",
            "median_error_deg", "d", "omega0")  # fmt: skip
    return [{k: r[k] for k in keep if k in r} for r in rows]


def _table(head, rows) -> str:
    def fmt(v):
        if isinstance(v, float):
            return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.3e}"
        return str(v)

    cells = [list(map(str, head))] + [[fmt(v) for v in r] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(cells[0], widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in cells[1:]]
    return "\n".join(lines)
