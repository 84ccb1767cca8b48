"""Write a robot's thinned visual meshes beside its robot file (robots/ROBOT/visual_meshes.npz).

    .venv/bin/python tools/build_visual_meshes.py            # Baxter (robots/baxter)
    .venv/bin/python tools/build_visual_meshes.py --robot baxter --arm right

Reads the URDF's ``<visual>`` meshes as the viewer does without the file (Pinocchio + coal +
assimp, 3-5 s), thins them by vertex clustering on the viewer's grid
(:data:`jaxpivot.viewer.meshes.DEFAULT_CELL`) and writes them per URDF link
(:mod:`jaxpivot.viewer._shipped_meshes`), with their provenance and licence in the file's
``meta``. The file holds the same parts for either arm. Rerun it when example-robot-data's URDF
or meshes change: the viewer then ignores the old file (its signature no longer matches) and
reads the meshes again, which tests/test_shipped_meshes.py reports.

Baxter's meshes come from example-robot-data (``robots/baxter_description``, upstream
RethinkRobotics/baxter_common), under Rethink Robotics' BSD 3-clause licence, which allows
redistribution in binary form with the copyright notice, the conditions and the disclaimer
reproduced: the licence file of the robot's description folder is copied verbatim into the
file's provenance and into ``visual_meshes_LICENSE.txt`` beside it.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path


def _licence(urdf: Path) -> tuple[Path, str]:
    """The LICENSE file of the robot's description folder (the URDF's parent's parent)."""
    path = urdf.parent.parent / "LICENSE"
    if not path.is_file():
        sys.exit(f"build_visual_meshes: no licence file {path}: refusing to ship meshes whose "
                 f"licence is unknown")
    return path, path.read_text()


def main(argv=None) -> int:
    from jaxpivot.arm.robot import load_robot
    from jaxpivot.viewer import _shipped_meshes
    from jaxpivot.viewer.meshes import DEFAULT_CELL, read_linked_parts

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="baxter")
    ap.add_argument("--arm", default=None, help="any of the robot's arms (the parts are the same)")
    args = ap.parse_args(argv)
    robot = load_robot(args.robot, arm=args.arm)
    spec = robot.spec
    package = tomllib.loads(Path(spec.source).read_text()).get("package")
    try:
        source = f"{package} {version(package)}"
    except (PackageNotFoundError, ValueError, TypeError):
        source = str(package or "the robot files")
    lic_path, lic = _licence(Path(spec.urdf))
    provenance = (f"Visual meshes of {spec.urdf.name} from {source} "
                  f"({Path(spec.urdf).parent.parent.name}), thinned by vertex clustering on a "
                  f"{DEFAULT_CELL * 1000:g} mm grid by jaxpivot's tools/build_visual_meshes.py. "
                  f"Licence of the meshes ({lic_path.name} of that folder, reproduced as the "
                  f"licence requires):\n\n{lic}")  # fmt: skip
    folder = _shipped_meshes.shipped_file(robot).parent
    parts = read_linked_parts(robot, DEFAULT_CELL)
    out = _shipped_meshes.write(robot, folder / _shipped_meshes.FILE_NAME, DEFAULT_CELL, parts,
                                provenance)  # fmt: skip
    lic_out = folder / "visual_meshes_LICENSE.txt"
    lic_out.write_text(f"{folder.name}/{out.name}: {provenance}")
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB) and {lic_out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
