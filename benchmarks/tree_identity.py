"""Check: the same sweep, plan and fit give bitwise the same results in two source trees.

Run:  .venv/bin/python benchmarks/tree_identity.py [--old REV] [--new REV] [--scene exp1]

For a change that only moves code (a module to another room, a rename), the results must not
move at all. This script extracts each tree with ``git archive`` (``--new`` defaults to the
working tree) and runs one workload in a fresh subprocess per tree, each with ``PYTHONPATH``
and ``JAXPIVOT_ROBOTS`` set to that tree and the compilation cache off, in the same run on the
same machine:

* a sweep (``jaxpivot.sweep``, the function): rest angles over omega0 x d, 2,000 swings;
* a plan (``plan_task`` of ``--scene``, seed 1): the pivot's d, release time, theta_f and every
  segment's time, q, qd, qdd samples;
* a fit (``fit_friction`` of mu, sigma_k from the shipped log ``jaxpivot/data/trials.csv``, or
  ``examples/data/trials.csv`` in a tree from before issue 29): the estimates and their
  standard errors.

Each array is compared byte for byte (``tobytes``); the script prints one line per array and
exits 1 if any differs. Figures go in benchmarks/RESULTS.md ("Rooms").
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

WORKLOAD = r'''
import sys
import numpy as np
import jaxpivot as jp
out, scene_name = sys.argv[1], sys.argv[2]
res = {}
params = jp.ObjectParams.paper()
sw = jp.sweep(params, axes={"omega0": np.linspace(-21.0, 0.0, 400),
                            "d": np.array([0.0171, 0.0175, 0.0179, 0.0183, 0.0187])},
              fixed={"theta0": np.deg2rad(24.0), "g_p": 9.7, "alpha": np.deg2rad(-169.0)},
              theta_d=0.0)
res["sweep.theta_f"] = np.asarray(sw.theta_f)
plan = jp.plan_task(jp.load_scene(scene_name), seed=1)
p = plan.pivot
res["plan.pivot"] = np.array([p.d, p.theta_f, p.t_stop, p.stop.t_release], float)
for k, seg in enumerate(plan.segments):
    tr = seg.trajectory
    for name in ("t", "q", "qd", "qdd"):
        res[f"plan.segment{k}.{name}"] = np.asarray(getattr(tr, name))
scene = jp.load_scene("exp2")
trials = jp.load_trials(sys.argv[3], scene.object.params)
fit = jp.fit_friction(trials, scene.object.params, fit=("mu", "sigma_k"))
res["fit.params"] = np.array([fit.params.mu, fit.params.sigma_k], float)
res["fit.stderr"] = np.array([fit.stderr["mu"], fit.stderr["sigma_k"]], float)
np.savez(out, **res)
'''


def _extract(rev: str, into: Path) -> Path:
    """The tree of git revision ``rev`` as files under ``into``."""
    into.mkdir(parents=True)
    archive = into.with_suffix(".tar")
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive),
                    rev], check=True)  # fmt: skip
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")
    return into


def _run(tree: Path, out: Path, scene: str) -> float:
    """Run the workload on ``tree``; seconds taken."""
    env = dict(os.environ, PYTHONPATH=str(tree), JAXPIVOT_ROBOTS=str(tree / "robots"),
               JAXPIVOT_XLA_CACHE="off")  # fmt: skip
    t0 = time.perf_counter()
    log = tree / "jaxpivot" / "data" / "trials.csv"  # shipped with the package since issue 29
    log = log if log.exists() else tree / "examples" / "data" / "trials.csv"
    subprocess.run([sys.executable, "-c", WORKLOAD, str(out), scene, str(log)],
                   env=env, check=True, cwd=tree)  # fmt: skip
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", default="HEAD", help="git revision before the change (HEAD)")
    ap.add_argument("--new", default=None, help="git revision after it (default: working tree)")
    ap.add_argument("--scene", default="exp1")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = _extract(args.old, tmp / "old")
        new = ROOT if args.new is None else _extract(args.new, tmp / "new")
        secs = {name: _run(tree, tmp / f"{name}.npz", args.scene)
                for name, tree in (("old", old), ("new", new))}  # fmt: skip
        a, b = np.load(tmp / "old.npz"), np.load(tmp / "new.npz")
        same = sorted(a.files) == sorted(b.files)
        print(f"old {args.old} ({secs['old']:.1f} s) vs new {args.new or 'working tree'} "
              f"({secs['new']:.1f} s), scene {args.scene}")  # fmt: skip
        for name in sorted(set(a.files) | set(b.files)):
            ok = name in a.files and name in b.files and a[name].dtype == b[name].dtype \
                and a[name].shape == b[name].shape and a[name].tobytes() == b[name].tobytes()
            same &= ok
            size = a[name].size if name in a.files else b[name].size
            print(f"  {name:24s} {size:7d} values  {'bitwise equal' if ok else 'DIFFERENT'}")
    print("bitwise equal" if same else "results differ")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
