"""Rollouts per second of the stop model beside the constant-coefficient swing, same run.

    .venv/bin/python benchmarks/stop.py            # batches 1k, 10k, 100k
    .venv/bin/python benchmarks/stop.py --quick    # batches 1k, 10k

* stop: ``stop_swing`` on one shared 64-sample ``Forcing.line_brake`` table (the paper's
  object braking from 1.2 m/s in 0.25 s while turning at -1.96 rad/s, the field of exp2's
  alpha = -169 deg), random theta0 in [-1, 1] rad, d in the paper's range and t_release
  uniform in the table: each lane integrates the rest of the braking, then swings to rest.
* baseline: ``rest_angle`` on comparable random swings (theta0 in [-1, 1] rad, omega0 in
  [-12, 12] rad/s, d in the paper's range, the same field).
* Compile time (first call) apart; warm figures are medians of ``--repeats`` calls, each ended
  by ``block_until_ready``, the stop's and the baseline's calls alternating (a change in load
  hits both); ratio = stop rate / baseline rate at the same batch. Goal (issue
  13): ratio >= 0.3 at 100k.

Tables: each is a list of ``Row`` (name, the callable, the baseline callable), in ``TABLES``.
The second table times ``plan_task`` per scene, warm, with the braking stop model against the
paper's instantaneous stop (the pipeline before the stop model); goal (issue 13): at most 1.5x
the time (a rate ratio >= 0.67).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Callable
from typing import NamedTuple

import jax
import numpy as np

from jaxpivot.pivot.dynamics import rest_angle
from jaxpivot.pivot.forcing import Forcing
from jaxpivot.pivot.params import ObjectParams

P = ObjectParams.paper()
ALPHA = math.radians(-169.0)
G_P = 9.81


class Row(NamedTuple):
    """One line of a table: ``run()`` and ``base()`` each do one timed call; ``size`` is the
    work per call (rollouts, or 1 for a plan)."""

    name: str
    size: int
    run: Callable[[], object]
    base: Callable[[], object]


def time_pair(fn, base, repeats: int) -> tuple[float, float, float, float]:
    """(first call of fn s, warm median of fn s, the same for base): the warm calls of the two
    alternate, so that a change in the machine's load hits both alike; each call is ended by
    block_until_ready."""

    def once(f):
        t = time.perf_counter()
        jax.block_until_ready(f())
        return time.perf_counter() - t

    first, bfirst = once(fn), once(base)
    warm, bwarm = [], []
    for _ in range(repeats):
        warm.append(once(fn))
        bwarm.append(once(base))
    return first, statistics.median(warm), bfirst, statistics.median(bwarm)


def rollout_rows(batches, seed=0) -> list[Row]:
    """stop_swing vs rest_angle rows, one per batch size."""
    from jaxpivot.pivot.stop import stop_swing

    table = Forcing.line_brake(G_P, ALPHA, (0.3, 1.2), -1.96, 0.25, K=64)
    rows = []
    for n in batches:
        rng = np.random.default_rng(seed)
        th0, d = rng.uniform(-1.0, 1.0, n), rng.uniform(0.0171, 0.0187, n)
        t_rel = rng.uniform(table.t0, float(table.t_end), n)
        w0 = rng.uniform(-12.0, 12.0, n)
        rows.append(Row(
            f"{n:>7}", n,
            lambda th0=th0, d=d, t_rel=t_rel: stop_swing(P, th0, d, table, t_rel).theta_f,
            lambda th0=th0, d=d, w0=w0: rest_angle(P, th0, w0, d, G_P, ALPHA),
        ))  # fmt: skip
    return rows


def planning_rows(_batches=None) -> list[Row]:
    """``plan_task`` per scene with the braking stop model (new) and with the paper's
    instantaneous stop (base: the pipeline before the stop model), warm: each is called once
    before timing, so compilation and the robot load are out."""
    from jaxpivot.task.algorithm1 import plan_task

    return [Row(name, 1, lambda name=name: plan_task(name),
                lambda name=name: plan_task(name, stop_model="paper"))
            for name in ("exp1", "exp2", "exp3")]  # fmt: skip


TABLES: list[tuple[str, str, Callable[..., list[Row]]]] = [
    ("stop_swing (64-sample table) vs rest_angle", "rollouts/s", rollout_rows),
    ("plan_task warm, braking stop model vs the paper's instantaneous stop (goal: time "
     "ratio <= 1.5, i.e. rate ratio >= 0.67)", "plans/s", planning_rows),
]


def print_table(title: str, unit: str, rows: list[Row], repeats: int) -> None:
    print(f"\n{title}")
    head = ("batch", "compile s", "warm ms", f"new {unit}", "base ms", f"base {unit}", "ratio")
    print("{:>8} {:>10} {:>10} {:>14} {:>10} {:>14} {:>7}".format(*head))
    for row in rows:
        first, warm, _, bwarm = time_pair(row.run, row.base, repeats)
        rate, brate = row.size / warm, row.size / bwarm
        print(f"{row.name:>8} {first:>10.2f} {warm * 1e3:>10.2f} {rate:>14.3g} "
              f"{bwarm * 1e3:>10.2f} {brate:>14.3g} {rate / brate:>7.2f}")  # fmt: skip


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="batches 1k and 10k only")
    ap.add_argument("--no-planning", action="store_true", help="skip the plan_task table")
    ap.add_argument("--repeats", type=int, default=7, help="warm calls per row")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"jax {jax.__version__}, {os.cpu_count()} CPU cores, load average {load:.1f}")
    batches = (1000, 10_000) if args.quick else (1000, 10_000, 100_000)
    for title, unit, make in TABLES:
        if args.no_planning and make is planning_rows:
            continue
        print_table(title, unit, make(batches), args.repeats if make is not planning_rows
                    else max(3, args.repeats // 2))


if __name__ == "__main__":
    main()
