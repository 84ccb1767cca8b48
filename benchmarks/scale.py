"""Sweeps and studies beyond one process (issue 19): out-of-core, jax.distributed, Dask.

    .venv/bin/python benchmarks/scale.py            # the full run (a few minutes)
    .venv/bin/python benchmarks/scale.py --quick    # smaller sizes

Four tables, each with its baseline from the same run (medians of ``--repeats``, the two
sides alternating so a change of load hits both):

1. points/s of ``sweep(..., store=DIR)`` (Zarr chunks of 65536 swings, fresh store each time)
   against the in-memory ``sweep`` of the same grid (exp1's object; omega0 x d x theta0).
2. points/s of a stored sweep filled by 1 and by 2 local ``jax.distributed`` processes
   (``processes=N``: process start, JAX import and compile included, so a fixed cost; it is
   measured on a one-chunk sweep and quoted beside), and the in-process fill for reference.
3. scene plans/s of a study of perturbed exp1 scenes (the default planner: braking stop,
   robust action), serial in this process (warm) against 2 Dask worker processes (pool
   start included; the caller's persistent compilation cache is shared with the workers).
4. resident memory of a stored sweep 10x larger than the in-memory limit, in a fresh process
   (sampled every 5 ms during the call, after a warm-up that compiles), beside the in-memory
   sweep at that limit (measured on its second call). The in-memory limit is the CLI's
   ``MAX_LANES`` = 4e6 swings (``jaxpivot sweep`` refuses more without ``--store``): the
   in-memory sweep holds ~100 bytes of inputs, outputs and device buffers per swing there.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from jaxpivot.cache import enable_compilation_cache  # noqa: E402
from jaxpivot.cli.sweep import MAX_LANES  # noqa: E402
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams  # noqa: E402
from jaxpivot.sweeps.grid import sweep  # noqa: E402

P = ObjectParams.paper()
FIXED = {"g_p": 9.8, "alpha": float(np.radians(-90))}


def axes(n: int) -> dict[str, np.ndarray]:
    """A grid of about n swings: omega0 x d (the paper's 5) x theta0."""
    n_theta = max(1, n // (5 * 1000))
    return {"omega0": np.linspace(-21, 0, 1000), "d": np.array(PAPER_FINGER_DISTANCES),
            "theta0": np.linspace(0.0, 0.2, n_theta)}  # fmt: skip


def size(ax) -> int:
    return int(np.prod([len(v) for v in ax.values()]))


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def table_store(n: int, repeats: int, work: Path) -> list[str]:
    ax = axes(n)
    sweep(P, ax, FIXED, theta_d=0.0)  # compile both (same chunk program below)
    sweep(P, ax, FIXED, theta_d=0.0, store=work / "warm", chunk_lanes=1 << 16, overwrite=True)
    mem, sto = [], []
    for _ in range(repeats):
        mem.append(timed(lambda: sweep(P, ax, FIXED, theta_d=0.0)))
        shutil.rmtree(work / "s", ignore_errors=True)
        sto.append(timed(lambda: sweep(P, ax, FIXED, theta_d=0.0, store=work / "s")))
    m, s = statistics.median(mem), statistics.median(sto)
    k = size(ax)
    return ["| sweep | swings | median s | points/s | rate × in-memory |",
            "|---|---:|---:|---:|---:|",
            f"| in memory | {k:,} | {m:.2f} | {k / m:.3g} | 1.00 |",
            f"| store (Zarr, 65536 per chunk) | {k:,} | {s:.2f} | {k / s:.3g} | {m / s:.2f} |"]


def table_processes(n: int, repeats: int, work: Path) -> list[str]:
    ax = axes(n)
    small = {"omega0": np.linspace(-21, 0, 1000), "d": [0.0171], "theta0": [0.1]}
    runs = {"in-process fill": [], "1 process": [], "2 processes": [], "start, 1 chunk": []}
    for _ in range(repeats):
        for name, procs in (("in-process fill", 1), ("1 process", -1), ("2 processes", 2)):
            shutil.rmtree(work / "p", ignore_errors=True)
            if procs == -1:  # one launched jax.distributed process: the same fixed costs
                from jaxpivot.sweeps._lanes import prepare
                from jaxpivot.sweeps.distributed import launch
                from jaxpivot.sweeps.store import create_store

                create_store(work / "p", prepare(P, ax, FIXED, theta_d=0.0))
                runs[name].append(timed(lambda: launch(work / "p", 1)))
                continue
            fill = lambda procs=procs: sweep(P, ax, FIXED, theta_d=0.0,  # noqa: E731
                                             store=work / "p", processes=procs)  # fmt: skip
            runs[name].append(timed(fill))
        shutil.rmtree(work / "q", ignore_errors=True)
        runs["start, 1 chunk"].append(timed(lambda: sweep(P, small, FIXED, store=work / "q",
                                                          processes=2)))  # fmt: skip
    k = size(ax)
    med = {name: statistics.median(v) for name, v in runs.items()}
    base = med["1 process"]
    lines = ["| fill of the store | swings | median s | points/s | × 1 process |",
             "|---|---:|---:|---:|---:|"]  # fmt: skip
    for name in ("in-process fill", "1 process", "2 processes"):
        lines.append(f"| {name} | {k:,} | {med[name]:.2f} | {k / med[name]:.3g} | "
                     f"{base / med[name]:.2f} |")  # fmt: skip
    lines.append(f"| 2 processes, a 1-chunk sweep (the fixed cost) | 1,000 | "
                 f"{med['start, 1 chunk']:.2f} | | |")  # fmt: skip
    return lines


def table_study(n_scenes: int, repeats: int) -> list[str]:
    from jaxpivot.study import load_perturbations, run_study
    from jaxpivot.task import load_scene

    scene = load_scene("exp1")
    spec = {"seed": 5, "n": n_scenes,
            "random": {"goal_offset": [0.03, 0.03, 0.02], "theta0_offset_deg": 3.0,
                       "object_scale": {"mu": 0.2}}}  # fmt: skip
    perts = load_perturbations(spec, scene)
    run_study(scene, perts[:2], workers=1)  # warm this process
    serial, two = [], []
    for _ in range(repeats):
        serial.append(run_study(scene, perts, workers=1).wall_s)
        two.append(run_study(scene, perts, workers=2).wall_s)
    start = run_study(scene, perts[:2], workers=2).wall_s
    s, t = statistics.median(serial), statistics.median(two)
    return ["| study (braking stop, robust action) | scenes | median s | plans/s | × serial |",
            "|---|---:|---:|---:|---:|",
            f"| serial, warm, this process | {n_scenes} | {s:.1f} | {n_scenes / s:.2f} | 1.00 |",
            f"| 2 Dask worker processes (pool start included) | {n_scenes} | {t:.1f} | "
            f"{n_scenes / t:.2f} | {s / t:.2f} |",
            f"| 2 workers, 2 scenes (pool start, first plans) | 2 | {start:.1f} | | |"]


_PEAK = """
import json, os, resource, shutil, sys, threading, time
sys.path.insert(0, sys.argv[1])
from benchmarks.scale import P, FIXED, axes, size
from jaxpivot.sweeps.grid import sweep
n, store = int(sys.argv[2]), sys.argv[3]
ax = axes(n)
page = os.sysconf("SC_PAGE_SIZE")
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * page
def run():
    if store == "-":
        sweep(P, ax, FIXED, theta_d=0.0)
    else:
        shutil.rmtree(store, ignore_errors=True)
        sweep(P, ax, FIXED, theta_d=0.0, store=store)
# warm-up: the in-memory sweep compiles for its own size; a store's chunks share one program
run() if store == "-" else sweep(P, axes(0), FIXED, theta_d=0.0, store=store + ".warm")
peak, stop = [rss()], []
before = peak[0]
def sample():
    while not stop:
        peak[0] = max(peak[0], rss())
        time.sleep(0.005)
t = threading.Thread(target=sample)
t.start()
t0 = time.perf_counter()
run()
s = time.perf_counter() - t0
stop.append(1)
t.join()
print(json.dumps(dict(n=size(ax), s=s, before_mb=before / 2**20, peak_mb=peak[0] / 2**20,
                      max_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)))
"""


def _peak(n: int, store: str) -> dict:
    env = dict(os.environ, JAXPIVOT_PROGRESS="0")
    out = subprocess.run([sys.executable, "-c", _PEAK, str(ROOT), str(n), store], env=env,
                         check=True, capture_output=True, text=True).stdout  # fmt: skip
    return json.loads(out.strip().splitlines()[-1])


def table_memory(limit: int, work: Path) -> list[str]:
    mem = _peak(limit, "-")
    big = _peak(10 * limit, str(work / "big"))
    lines = ["| sweep (fresh process, warm) | swings | s | points/s | RSS before MB | peak RSS "
             "during MB | growth MB | process max RSS MB |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    for name, r in (("in memory, at the limit", mem), ("store, 10x the limit", big)):
        lines.append(f"| {name} | {r['n']:,} | {r['s']:.1f} | {r['n'] / r['s']:.3g} | "
                     f"{r['before_mb']:.0f} | {r['peak_mb']:.0f} | "
                     f"{r['peak_mb'] - r['before_mb']:.0f} | {r['max_rss_mb']:.0f} |")  # fmt: skip
    return lines


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    enable_compilation_cache()
    os.environ["JAXPIVOT_PROGRESS"] = "0"
    n = 200_000 if args.quick else 1_000_000
    n_proc = 1_000_000 if args.quick else 4_000_000
    limit = MAX_LANES // 10 if args.quick else MAX_LANES
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        print(f"load average {os.getloadavg()[0]:.1f}, {os.cpu_count()} cores\n")
        tables = (lambda: table_store(n, args.repeats, work),
                  lambda: table_processes(n_proc, args.repeats, work),
                  lambda: table_study(20 if args.quick else 60, max(1, args.repeats - 1)),
                  lambda: table_memory(limit, work))  # fmt: skip
        for table in tables:
            print("\n".join(table()) + "\n", flush=True)
        print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
