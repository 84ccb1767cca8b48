"""The robustness figures of the docs (issue 28, part 7): success against the finger error's
half-width, and each plan's release on the success map of its alternatives.

Per scene, on the default plan (``plan_task(scene)``), at the library's defaults
(:func:`jaxpivot.study.robustness.finger_error_curve`: 0 to 1 mm every 0.1 mm, n = 1000,
seed 0, the other errors ``NoiseModel.paper()``, the single shot and the full strategy with at
most two braking re-pivots planned for the paper's 0.5 mm;
:func:`jaxpivot.study.robustness.release_map`: 24 x 48 releases on the plan's braking table,
256 draws each, the scene's planner seed):

* the curve's rates at 0, 0.5 and 1 mm, and its wall time;
* the baseline in the same run: ``simulate(plan, n, seed, corrective=True)`` at its defaults,
  which the curve's 0.5 mm point must reproduce (the same draws, the same re-pivots);
* the map: the plan's release (d, pivot-point speed, the map's estimate, the plan's own
  estimate), the map's best release, and its wall time.

Writes ``robustness_curves.png`` and ``release_map_<scene>.png`` to ``--figures`` (default
``docs/figures``). Run: ``.venv/bin/python benchmarks/robustness.py [--n 1000]
[--scenes exp1,exp2,exp3] [--full-widths 0,0.25,0.5,0.75,1]`` (mm). Slow (the full strategy
costs ~10 s per width and scene on 2 idle cores, more when loaded): run it alone.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from jaxpivot.sim.execution import simulate
from jaxpivot.study.robustness import DEFAULT_HALF_WIDTHS, finger_error_curve, release_map
from jaxpivot.study.robustness_plots import plot_finger_error_curves, plot_release_map
from jaxpivot.task.algorithm1 import plan_task

ROOT = Path(__file__).resolve().parents[1]


def one_scene(name: str, n: int, seed: int, full_widths, figures: Path):
    """(curve, map, table row) of one scene (see the module docstring)."""
    t0 = time.perf_counter()
    plan = plan_task(name)
    t_plan = time.perf_counter() - t0
    curve = finger_error_curve(plan, n=n, seed=seed, full_half_widths=full_widths)
    t0 = time.perf_counter()
    base = simulate(plan, n=n, seed=seed, scene=plan.scene_data, corrective=True)
    t_base = time.perf_counter() - t0
    t0 = time.perf_counter()
    m = release_map(plan)
    t_map = time.perf_counter() - t0
    plot_release_map(m, figures / f"release_map_{name}.png")
    (s0, f0), (s5, f5), (s10, f10) = (curve.at(a) for a in (0.0, 5e-4, 1e-3))
    pct = lambda x: "-" if x is None else f"{100 * x:.1f}"  # noqa: E731
    row = (name, f"{t_plan:.0f}", f"{pct(s0)} / {pct(s5)} / {pct(s10)}",
           f"{pct(f0)} / {pct(f5)} / {pct(f10)}",
           f"{pct(base.first_success_rate)} / {pct(base.success_rate)}",
           f"{curve.seconds:.0f}", f"{t_base:.1f}",
           f"{m.chosen.d * 1e3:.2f} mm, {m.chosen.speed:.2f} m/s, {pct(m.chosen.success)} "
           f"({pct(m.solver_estimate)})",
           f"{m.best.d * 1e3:.2f} mm, {m.best.speed:.2f} m/s, {pct(m.best.success)}",
           f"{t_map:.1f}")  # fmt: skip
    return curve, m, row


HEAD = ("scene", "plan [s]", "single 0 / 0.5 / 1 mm [%]", "full 0 / 0.5 / 1 mm [%]",
        "simulate at 0.5 mm: single / full [%]", "curve [s]", "simulate [s]",
        "map: plan's release (its own est.)", "map's best", "map [s]")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000, help="executions per width (default 1000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenes", default="exp1,exp2,exp3")
    ap.add_argument("--full-widths", default=None,
                    help="the full strategy's half-widths, mm, comma-separated (default: every "
                    "width of the curve)")  # fmt: skip
    ap.add_argument("--figures", default=str(ROOT / "docs" / "figures"))
    args = ap.parse_args()
    print(f"cpus {os.cpu_count()}, load {os.getloadavg()[0]:.1f}")
    figures = Path(args.figures)
    figures.mkdir(parents=True, exist_ok=True)
    widths = (DEFAULT_HALF_WIDTHS if args.full_widths is None else
              tuple(float(x) * 1e-3 for x in args.full_widths.split(",")))  # fmt: skip
    curves, rows = [], []
    for name in args.scenes.split(","):
        curve, _, row = one_scene(name.strip(), args.n, args.seed, widths, figures)
        curves.append(curve)
        rows.append(row)
        print(" | ".join(row), flush=True)
        c = curve
        print(f"  {c.scene}: widths mm {(c.half_widths * 1e3).round(2).tolist()}")
        print(f"  single % {(100 * c.single).round(1).tolist()}")
        if c.full is not None:
            print(f"  full   % at {(c.full_half_widths * 1e3).round(2).tolist()} mm: "
                  f"{(100 * c.full).round(1).tolist()}")  # fmt: skip
    plot_finger_error_curves(curves, figures / "robustness_curves.png")
    print()
    print("| " + " | ".join(HEAD) + " |")
    print("|" + "---|" * len(HEAD))
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print(f"\nfigures in {figures}; load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
