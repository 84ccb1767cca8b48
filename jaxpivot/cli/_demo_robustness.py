"""The demo's robustness part (issue 28, part 7): success against the finger error's half-width
per scene, and each plan's release on the success map of its alternatives
(:mod:`jaxpivot.study.robustness`).

By default it is cheap (a few seconds): the single shot's curve (0 to 1 mm every 0.1 mm, the
demo's ``--n`` executions per width) and a coarse map (``QUICK_MAP``: 16 x 24 releases, 64
draws each). ``--full`` adds the full strategy's curve (``FULL_STRATEGY_WIDTHS``: a corrective
simulation costs ~10 s per width and scene) and the map at the library's defaults (24 x 48
releases, 256 draws: the release solver's own count, so the map's value at the plan's release
is the plan's estimate). Files: ``robustness.png`` in the demo's folder, ``release_map.png``
in each scene's.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

QUICK_MAP = {"n_d": 16, "n_times": 24, "n": 64}
"""The default demo's release map: grid sizes and Monte Carlo draws per release."""
FULL_STRATEGY_WIDTHS = (0.0, 0.25e-3, 0.5e-3, 0.75e-3, 1e-3)
"""``--full``: the finger-error half-widths (m) of the full strategy's curve."""
TABLE_WIDTHS = (0.0, 0.25e-3, 0.5e-3, 0.75e-3, 1e-3)
"""The half-widths (m) the printed table shows (added to the single shot's curve)."""
HEAD = ("scene", "single 0 / .25 / .5 / .75 / 1 mm [%]", "full 0 / .25 / .5 / .75 / 1 mm [%]",
        "plan: d [mm], |v| [m/s], est. [%]", "map's best: d [mm], |v| [m/s], est. [%]")


def caption(n: int, full: bool, map_n: int) -> str:
    """The robustness table's caption: what was simulated and with how many samples."""
    strategy = ("the full strategy (at most two re-pivots) at 0, 0.25, 0.5, 0.75 and 1 mm"
                if full else "the full strategy's curve: --full")
    return (f"Robustness: simulated success against the finger error's half-width a (uniform "
            f"in [-a, a]; the plans were made for 0.5 mm; other errors NoiseModel.paper(); "
            f"n = {n} per width, the same draws at every width): the single shot, and "
            f"{strategy}. The plan's release on the map of its alternatives (d x release "
            f"instant on its braking table, {map_n} draws each) beside the map's best.")


def robustness(plans, args, out: Path, table) -> dict:
    """The curves and maps of every plan (``plans``: name -> (scene, plan)); prints the table
    (``table``: the demo's table formatter) and where the files are; returns demo.json's
    ``robustness`` entry."""
    from jaxpivot.study.robustness import DEFAULT_HALF_WIDTHS, finger_error_curve, release_map
    from jaxpivot.study.robustness_plots import plot_finger_error_curves, plot_release_map

    t0 = time.perf_counter()
    curves, maps, cells = [], {}, []
    map_options = {} if args.full else QUICK_MAP
    widths = DEFAULT_HALF_WIDTHS + TABLE_WIDTHS
    for name, (scene, plan) in plans.items():
        c = finger_error_curve(plan, widths, n=args.n, seed=args.seed, full=bool(args.full),
                               full_half_widths=FULL_STRATEGY_WIDTHS, scene=scene)
        curves.append(c)
        m = None
        if plan.pivots and plan.pivots[0].stop is not None:
            m = release_map(plan, scene=scene, **map_options)
            plot_release_map(m, out / name / "release_map.png")
            maps[name] = m
        cells.append(_cells(c, m))
    plot_finger_error_curves(curves, out / "robustness.png")
    print()
    print(table(HEAD, cells, ("",) * len(HEAD), caption=caption(
        args.n, args.full, map_options.get("n", 256))))  # fmt: skip
    drawn = ", ".join(f"{args.out}/{name}/release_map.png" for name in maps)
    print(f"wrote {args.out}/robustness.png (success against the finger error, per scene)"
          + (f" and {drawn} (each plan's release on the success map of its alternatives)"
             if drawn else "") + f"; {time.perf_counter() - t0:.1f} s",
          file=sys.stderr)  # fmt: skip
    return {"curves": [c.to_dict() for c in curves],
            "maps": [m.to_dict() for m in maps.values()]}  # fmt: skip


def _rates(values) -> str:
    return " / ".join("-" if v is None else f"{100 * v:.1f}" for v in values)


def _cells(c, m) -> tuple:
    """One table row: the curve's rates at TABLE_WIDTHS, the plan's and the map's best."""
    at = [c.at(a) for a in TABLE_WIDTHS]
    point = lambda p: (f"{p.d * 1e3:.2f}, {p.speed:.2f}, {100 * p.success:.1f}"  # noqa: E731
                       if p is not None else "-")
    full = _rates(f for _, f in at) if c.full is not None else "-"
    return (c.scene, _rates(s for s, _ in at), full, point(m and m.chosen),
            point(m and m.best))
