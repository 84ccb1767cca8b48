"""``jaxpivot view PLAN_DIR``: (re)build the plan folder's 3D replay page, ``replay.html``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxpivot.cli._common import path_arg


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "view",
        help="write the 3D replay page (replay.html) of a plan folder; open it in a browser",
        description="Rebuild PLAN_DIR/replay.html from a plan folder (plan.json, "
        "trajectory_<k>.json): the arm with its meshes, the obstacles, the object at its "
        "predicted angle, the pivot point's path, the waypoints tried, the split point and v* "
        "at the release; with the folder's replay.json (jaxpivot replay) the MuJoCo replay's "
        "object beside it. One self-contained file, opened offline in any browser.",
    )
    p.add_argument("plan_dir", help="the plan folder (written by `jaxpivot plan SCENE --out DIR`)")
    p.add_argument("--out", default=None,
                   type=path_arg, help="the page's file (default PLAN_DIR/replay.html, "
                   "rebuilt; another file must be new unless --force)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument("--no-replay", action="store_true",
                   help="leave out the MuJoCo replay even if the folder has a replay.json")
    return p


def run(args) -> int:
    from jaxpivot.cli._common import refuse_existing
    from jaxpivot.task.plan_json import read_plan_json
    from jaxpivot.viewer.view import REPLAY_HTML, check_page_path

    folder = Path(args.plan_dir)
    out = Path(args.out) if args.out is not None else folder / REPLAY_HTML
    if out.absolute() != (folder / REPLAY_HTML).absolute():  # the folder's own page is rebuilt
        refuse_existing("--out", [out], args.force)
        check_page_path(out)
    read_plan_json(folder)  # a folder that is not a plan's: one line, before JAX is imported
    from jaxpivot.viewer._mesh_cache import enable_mesh_cache
    from jaxpivot.viewer.view import show

    enable_mesh_cache()
    view = show(folder, replay=False if args.no_replay else None)
    view.write(out)
    for note in view.notes:
        print(f"note: {note}", file=sys.stderr)
    print(f"wrote {out} ({len(view.html) / 1e6:.1f} MB, {view.duration:.2f} s of motion); "
          f"open it in a browser")
    return 0
