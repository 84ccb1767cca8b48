"""Warm ``plan_task`` of two source trees, side by side in one run (issue 28's speed goal).

Run:  .venv/bin/python benchmarks/warm_vs_tree.py [--old REV] [--new REV]
      [--scenes exp1,exp2,exp3] [--warmup 2] [--rounds 3] [--threads N]

Issue 28 asks for a warm ``plan_task(scene)`` within 1.5x "today's", the code at the issue's
filing: ``--old`` (default c723e68, the first commit of the stop that took the issue up; no
planner change before it). Each tree (``git archive``; ``--new`` defaults to the working
tree) runs in a worker process of its own, with ``PYTHONPATH`` and ``JAXPIVOT_ROBOTS`` at that
tree, the working directory outside the checkout and the compilation cache off. The workers
plan every scene ``--warmup`` times, then in each of ``--rounds`` rounds the driver asks old,
then new, for one ``plan_task(scene)`` per scene, one worker at a time (the other waits): a
change of the machine's load falls on both alike. Printed per scene: the medians of the wall
time and of the worker's CPU time (all its threads), new / old of the medians, and the
median (and range) of each round's new / old (the two calls of a round ran back to back: the
steadier figure on a shared machine).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from tree_identity import ROOT, _extract

WORKER = r"""
import json, sys, time
import jaxpivot as jp
for line in sys.stdin:
    scene = line.strip()
    t, c = time.perf_counter(), time.process_time()
    plan = jp.plan_task(scene)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    p = plan.pivot
    print(json.dumps({"wall": wall, "cpu": cpu, "d": None if p is None else p.d,
                      "theta_f": None if p is None else p.theta_f}), flush=True)
"""


class Worker:
    """A process of one tree planning the scenes it is sent (one JSON line back per plan)."""

    def __init__(self, tree: Path, cwd: Path, threads: str | None):
        env = dict(os.environ, PYTHONPATH=str(tree), JAXPIVOT_ROBOTS=str(tree / "robots"),
                   JAXPIVOT_XLA_CACHE="off", JAXPIVOT_PROGRESS="0")  # fmt: skip
        if threads:
            env["JAXPIVOT_THREADS"] = threads
        pipe = subprocess.PIPE
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER], stdin=pipe, stdout=pipe,
                                     text=True, env=env, cwd=cwd)  # fmt: skip

    def plan(self, scene: str) -> dict:
        self.proc.stdin.write(scene + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"a worker died planning {scene} (exit {self.proc.wait()})")
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def _trees(a, tmp: Path) -> dict[str, Path]:
    old = _extract(a.old, tmp / "old")
    new = ROOT if a.new is None else _extract(a.new, tmp / "new")
    return {"old": old, "new": new}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", default="c723e68", help="today's tree (git revision)")
    ap.add_argument("--new", default=None, help="git revision (default: the working tree)")
    ap.add_argument("--scenes", default="exp1,exp2,exp3")
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", default=None, help="JAXPIVOT_THREADS for the new tree")
    a = ap.parse_args()
    for rev in (a.old, a.new):
        known = rev is None or subprocess.run(
            ["git", "-C", str(ROOT), "cat-file", "-e", f"{rev}^{{commit}}"],
            capture_output=True).returncode == 0  # fmt: skip
        if not known:
            raise SystemExit(f"warm_vs_tree: revision {rev!r} is not in this checkout's history "
                             "(a shallow clone?); fetch it, or pass --old/--new")  # fmt: skip
    scenes = a.scenes.split(",")
    print(f"cores {os.cpu_count()}, load {os.getloadavg()[0]:.2f}; old {a.old}, "
          f"new {a.new or 'working tree'}, threads {a.threads or 'default'}")
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        trees = _trees(a, tmp)
        workers = {k: Worker(v, tmp, a.threads if k == "new" else None)
                   for k, v in trees.items()}  # fmt: skip
        runs = {(k, s): [] for k in workers for s in scenes}
        for _ in range(a.warmup):
            for s in scenes:
                for w in workers.values():
                    w.plan(s)
        for _ in range(a.rounds):
            for s in scenes:
                for k, w in workers.items():
                    runs[k, s].append(w.plan(s))
        for w in workers.values():
            w.close()
    print(f"load after {os.getloadavg()[0]:.2f}")
    print("| scene | old wall s | new wall s | new ÷ old (wall) | per-round ratio, median "
          "(range) | old CPU s | new CPU s | new ÷ old (CPU) | d mm old / new |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for s in scenes:
        med = {(k, f): statistics.median(r[f] for r in runs[k, s])
               for k in workers for f in ("wall", "cpu")}  # fmt: skip
        d = [runs[k, s][-1]["d"] for k in workers]
        ds = " / ".join("-" if x is None else f"{1e3 * x:.2f}" for x in d)
        pairs = [b["wall"] / a["wall"] for a, b in zip(runs["old", s], runs["new", s],
                                                         strict=True)]  # fmt: skip
        print(f"| {s} | {med['old', 'wall']:.2f} | {med['new', 'wall']:.2f} | "
              f"{med['new', 'wall'] / med['old', 'wall']:.2f} | {statistics.median(pairs):.2f} "
              f"({min(pairs):.2f}-{max(pairs):.2f}) | {med['old', 'cpu']:.2f} | "
              f"{med['new', 'cpu']:.2f} | {med['new', 'cpu'] / med['old', 'cpu']:.2f} | {ds} |")
        print(f"  (wall s, old {[round(r['wall'], 2) for r in runs['old', s]]}, new "
              f"{[round(r['wall'], 2) for r in runs['new', s]]})")


if __name__ == "__main__":
    main()
