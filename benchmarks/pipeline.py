"""plan_task time per scene: cold (fresh process, compile included) and warm, split by stage.

Baseline in the same run: the same plan with the paper's action solver (tabular Q-learning)
instead of jaxpivot's default robust choice; the ratio is ours / baseline.
Goals (issue 7): warm <= 0.5 s, cold <= 5 s per scene. "cold+disk": a fresh process whose
persistent XLA cache (as the CLI keeps it) already holds the kernels.
Usage: python benchmarks/pipeline.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

SCENES = ("exp1", "exp2", "exp3")


def cold(scene: str, method: str, disk_cache: str | None = None) -> dict:
    """plan_task in a fresh process; with ``disk_cache`` (a folder) JAX's persistent
    compilation cache is on there, as in the CLI (run once to fill it before measuring)."""
    setup = ""
    if disk_cache:
        setup = (
            "import os\n"
            f"os.environ['JAXPIVOT_XLA_CACHE'] = {disk_cache!r}\n"
            "from jaxpivot.cache import enable_compilation_cache\n"
            "enable_compilation_cache()\n"
        )
    code = (
        "import json, time\n"
        "t0 = time.perf_counter()\n"
        + setup
        + "from jaxpivot.task.algorithm1 import plan_task\n"
        f"plan = plan_task({scene!r}, method={method!r})\n"
        "print(json.dumps({'total': time.perf_counter() - t0, **plan.timings}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def warm(scene: str, method: str, repeat: int) -> dict:
    from jaxpivot.task.algorithm1 import plan_task

    plan_task(scene, method=method)  # compile / load
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        plan = plan_task(scene, method=method)
        runs.append({"wall": time.perf_counter() - t0, **plan.timings})
    return {k: statistics.median(r[k] for r in runs) for k in runs[0]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenes", default=",".join(SCENES))
    args = ap.parse_args()
    import tempfile

    cache = tempfile.mkdtemp(prefix="jaxpivot-bench-xla-")
    print(f"{'scene':6} {'method':9} {'cold s':>7} {'cold+disk':>9} {'warm s':>7} {'action':>7} "
          f"{'plan':>7} {'timing':>7} {'warm/qlearning':>15}")
    for scene in args.scenes.split(","):
        base = warm(scene, "qlearning", args.repeat)
        for method in ("robust", "refine", "qlearning"):
            c = cold(scene, method)
            cold(scene, method, cache)  # fills the disk cache
            cd = cold(scene, method, cache)
            w = base if method == "qlearning" else warm(scene, method, args.repeat)
            print(f"{scene:6} {method:9} {c['total']:7.2f} {cd['total']:9.2f} {w['wall']:7.3f} "
                  f"{w['action']:7.3f} {w['planning']:7.3f} {w['timing']:7.3f} "
                  f"{w['wall'] / base['wall']:15.2f}")


if __name__ == "__main__":
    main()
