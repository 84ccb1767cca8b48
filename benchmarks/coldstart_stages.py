"""``coldstart.py --stages SCENE``: where a fresh ``jaxpivot plan SCENE`` process spends its time.

The parent runs this file as a child (``--child SCENE OUT``) in fresh processes; the child runs
the ``plan`` command in-process with perf_counter / process_time marks around its stages and
JAX's monitoring events (tracing, lowering, cache retrieval per function), and prints them as
JSON. Figures are timed from the start of their drawing to the end of their PNG's saving.
"""

from __future__ import annotations

import collections
import json
import os
import statistics
import sys
import tempfile
import time

T0, C0 = time.perf_counter(), time.process_time()
FIGURES = ("joints.png", "speed.png", "swing.png")


def _child(scene: str, out: str) -> None:
    marks: list[tuple[str, float, float]] = []

    def mark(name: str) -> None:
        marks.append((name, time.perf_counter() - T0, time.process_time() - C0))

    import jax  # noqa: F401  (the floor's import, timed as its own stage)

    mark("import jax")
    from jax import monitoring

    events: dict = collections.defaultdict(float)

    def listen(event: str, seconds: float, **kw) -> None:
        events[f"{event.rsplit('/', 1)[-1]} {kw.get('fun_name', '')}".strip()] += seconds

    monitoring.register_event_duration_secs_listener(listen)
    from jaxpivot.cli import app
    from jaxpivot.cli import plan as cli_plan
    from jaxpivot.task import algorithm1, output
    from jaxpivot.viewer import view

    mark("import jaxpivot (CLI)")

    def timed(mod, name: str, before: str | None = None, after: str | None = None):
        fn = getattr(mod, name)

        def wrapper(*a, **k):
            if before:
                mark(before)
            res = fn(*a, **k)
            if after:
                mark(after)
            return res

        setattr(mod, name, wrapper)

    timed(algorithm1, "plan_task", "check the output folder, load the scene", "plan_task")
    for name, png in zip(("plot_joints", "plot_speed", "plot_swing"), FIGURES, strict=True):
        _time_figure(output, name, png, mark)
    timed(view, "write_replay_html", "after the figures", "replay.html")
    args = app.build_parser().parse_args(["plan", scene, "--out", out, "--force"])
    from jaxpivot.cache import enable_compilation_cache

    enable_compilation_cache()
    mark("the CLI's parser, cache on")
    cli_plan.run(args)
    mark("end (printing)")
    thread = time.thread_time()
    print(json.dumps({"marks": marks, "events": events,
                      "background_cpu": time.process_time() - C0 - thread}))


def _time_figure(mod, name: str, png: str, mark) -> None:
    """Wrap figure builder ``mod.name``: a mark before it (the earlier stage ends) and one when
    its figure has been saved (``png``: drawing and saving)."""
    build = getattr(mod, name)

    def wrapper(*a, **k):
        mark("plan.json, trajectories" if png == FIGURES[0] else f"before {png}")
        fig = build(*a, **k)
        save = fig.savefig

        def savefig(*sa, **sk):
            save(*sa, **sk)
            mark(png)

        fig.savefig = savefig
        return fig

    setattr(mod, name, wrapper)


def _stage_table(runs: list[dict]) -> list[tuple[str, float, float]]:
    """(stage, median wall s, median CPU s) from the children's marks (consecutive differences);
    the figures' rows also hold their drawing (the mark before them is where drawing began)."""
    per: dict[str, list[tuple[float, float]]] = collections.defaultdict(list)
    for run in runs:
        prev = ("", 0.0, 0.0)
        for name, wall, cpu in run["marks"]:
            per[name].append((wall - prev[1], cpu - prev[2]))
            prev = (name, wall, cpu)
    return [(name, statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
            for name, v in per.items()]  # fmt: skip


def stages(scene: str, n_runs: int, filled: bool) -> None:
    """Print the stage table of ``n_runs`` fresh ``jaxpivot plan scene`` processes."""
    from _coldstart_common import FLOOR, env_for, run_python  # (not in the timed child)

    with tempfile.TemporaryDirectory() as tmp:
        env = env_for(os.path.join(tmp, "cache") if filled else None)
        out = os.path.join(tmp, "out")
        child = [__file__, "--child", scene, out]
        if filled:
            run_python(child, env)  # fills the cache
        runs, walls, floors = [], [], []
        for _ in range(n_runs):
            floors.append(run_python(["-c", FLOOR], env_for(None))[:2])
            wall, cpu, stdout = run_python(child, env)
            runs.append(json.loads(stdout.strip().splitlines()[-1]))
            walls.append((wall, cpu))
    floor = statistics.median(w for w, _ in floors)
    print(f"`jaxpivot plan {scene} --out DIR --force`, cache {'filled' if filled else 'off'}, "
          f"{n_runs} fresh processes, medians; floor {floor:.2f} s wall "
          f"({statistics.median(c for _, c in floors):.2f} CPU s)")
    print(f"{'stage':<40} {'wall s':>7} {'CPU s':>7}")
    for name, w, c in _stage_table(runs):
        if not (name.startswith("before ") and w < 0.005):  # nothing between two figures
            print(f"{name:<40} {w:>7.3f} {c:>7.3f}")
    inside = statistics.median(r["marks"][-1][1] for r in runs)
    whole = statistics.median(w for w, _ in walls)
    print(f"{'interpreter start + exit':<40} {whole - inside:>7.3f}")
    print(f"{'whole process':<40} {whole:>7.3f} {statistics.median(c for _, c in walls):>7.3f}"
          f"   ({whole / floor:.2f} x floor)")
    print(f"of the CPU, on threads other than the main one (compiling ahead, XLA's run-time): "
          f"{statistics.median(r['background_cpu'] for r in runs):.3f} s")
    print("JAX meanwhile (median s; tracing, lowering, compiling or loading from the cache):")
    names = collections.Counter(k for r in runs for k in r["events"])
    for key in sorted(names, key=lambda k: -statistics.median(r["events"].get(k, 0.0)
                                                              for r in runs)):  # fmt: skip
        med = statistics.median(r["events"].get(key, 0.0) for r in runs)
        if med >= 0.01 and "saved" not in key:
            print(f"  {key:<60} {med:>7.3f}")


if __name__ == "__main__" and sys.argv[1:2] == ["--child"]:
    _child(*sys.argv[2:4])
elif __name__ == "__main__":  # `make bench` runs every script: this one is coldstart.py's part
    print("coldstart_stages.py is run by `benchmarks/coldstart.py --stages SCENE`; nothing to do")
