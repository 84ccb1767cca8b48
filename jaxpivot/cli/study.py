"""``jaxpivot study SCENE --perturb FILE --workers N``: plan many perturbed scenes into one table.

The perturbation file (TOML; its format: docs/guide/sweeps.md#batch-planning, the docs page
"Batched sweeps and studies", and the module jaxpivot.study.perturb) gives explicit cases
and/or random draws of goal offsets, theta0, theta_d, obstacle offsets and object parameters.
Each perturbed scene is planned (``plan_task``) on a local pool of ``--workers`` processes
(Dask; 1: serially here) or on a Dask cluster (``--scheduler``); every scene gives one row of
``--out`` (CSV), a failed one with its reason.
Exit codes: 0 the table was written, 1 no scene could be planned, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxpivot.cli._common import UsageError, fmt, integer, path_arg, refuse_existing, to_json

EXAMPLE = "jaxpivot study exp1 --perturb perturb.toml --workers 2 --out study.csv"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "study",
        help="plan a scene under many perturbations; one table (CSV), failures included",
        description=__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=f"example: {EXAMPLE}",
    )
    p.add_argument("scene", help="scene name (exp1, exp2, exp3) or a .toml path")
    p.add_argument("--perturb", required=True, metavar="FILE", type=path_arg,
                   help="perturbation file (TOML): [[case]] tables and/or n, seed, [random]")
    p.add_argument("--workers", type=integer(1, 256), default=1,
                   help="local worker processes (default 1: serial, in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on a dask.distributed cluster at ADDRESS (tcp://host:8786)")
    p.add_argument("--out", default="study.csv",
                   type=path_arg, help="the table, CSV (default ./study.csv)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--method", choices=("robust", "refine", "grid", "qlearning"), default=None,
                   help="action solver (default: the scene's)")
    p.add_argument("--stop-model", choices=("braking", "impulse", "paper"), default="braking",
                   help="how the stop starts the swing (see jaxpivot plan --help)")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    return p


def _check_out(out: str, force: bool) -> Path:
    path = Path(out).expanduser()
    if path.is_dir():
        raise UsageError("--out", f"{str(path)!r} is a folder; give a .csv file name")
    refuse_existing("--out", [path], force)
    probe = path.absolute().parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise UsageError("--out", f"{str(probe)!r} is a file, not a folder")
    return path


def run(args) -> int:
    from jaxpivot.study.perturb import load_perturbations, read_perturbation_file
    from jaxpivot.task.scene import load_scene

    out = _check_out(args.out, args.force)
    read_perturbation_file(args.perturb)  # a missing file or bad TOML: before JAX
    scene = load_scene(args.scene)
    perturbations = load_perturbations(args.perturb, scene)  # all checked before JAX
    from jaxpivot.study.batch import Status, run_study

    options = dict(stop_model=args.stop_model, method=args.method)
    res = run_study(scene, perturbations, workers=args.workers, scheduler=args.scheduler,
                    plan_options=options)  # fmt: skip
    res.to_csv(out)
    ok = res.count(Status.OK)
    summary = dict(table=str(out), scenes=len(res.rows), ok=ok,
                   failed=res.count(Status.FAILED), error=res.count(Status.ERROR),
                   success=sum(1 for r in res.rows if r.success), workers=args.workers,
                   wall_s=res.wall_s, plans_per_s=len(res.rows) / res.wall_s)  # fmt: skip
    if args.json:
        print(to_json(summary))
    else:
        print(f"planned {len(res.rows)} scenes of {scene.name} on {args.workers} worker(s) in "
              f"{fmt(res.wall_s, '.1f')} s: {ok} planned ({summary['success']} within delta), "
              f"{summary['failed']} failed, {summary['error']} errors; wrote {out}")
        for r in res.rows:
            if r.status != Status.OK:
                print(f"  {r.index} {r.name}: {r.status}: {r.reason[:160]}", file=sys.stderr)
    return 0 if ok else 1
