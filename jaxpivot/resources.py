"""Where robot and scene files are found: one resolver for both.

The folder of robot descriptions is ``$JAXPIVOT_ROBOTS`` when set, else the ``robots/`` folder
shipped with jaxpivot (installed as the data package ``jaxpivot.robots``; in a source checkout it
is the repository's top-level ``robots/``). A robot ``NAME`` is ``<robots>/NAME/robot.toml``; its
scenes are ``<robots>/NAME/scenes/*.toml``.
"""

from __future__ import annotations

import difflib
import os
from importlib.resources import files
from pathlib import Path

from jaxpivot.errors import RobotFileError, SceneFileError

ENV_ROBOTS = "JAXPIVOT_ROBOTS"

__all__ = ["ENV_ROBOTS", "robots_dir", "robot_file", "scenes_dir", "scene_file", "known_robots",
           "known_scenes", "known_trial_logs", "trial_log_file"]


def robots_dir() -> Path:
    """The folder of robot descriptions: ``$JAXPIVOT_ROBOTS`` or the shipped ``robots/``.

    Raises :class:`RobotFileError` when ``$JAXPIVOT_ROBOTS`` names no folder (missing, or a
    file): every robot and scene name would be "unknown" otherwise, which hides the cause.
    """
    env = os.environ.get(ENV_ROBOTS)
    if env:
        folder = Path(env).expanduser().resolve()
        if not folder.is_dir():
            what = "is a file, not a folder" if folder.exists() else "does not exist"
            raise RobotFileError(f"{ENV_ROBOTS}={env!r}: the folder {str(folder)!r} {what}; "
                                 f"point it at a folder of robots (<robot>/robot.toml, "
                                 f"<robot>/scenes/*.toml) or unset it for the shipped ones")
        return folder
    return Path(str(files("jaxpivot.robots")))


def known_robots() -> list[str]:
    """Names of the robots under :func:`robots_dir` (folders holding a ``robot.toml``)."""
    return sorted(p.parent.name for p in robots_dir().glob("*/robot.toml"))


def robot_file(name: str) -> Path:
    """``<robots>/<name>/robot.toml``; raises :class:`RobotFileError` listing the known robots."""
    candidate = robots_dir() / name / "robot.toml"
    if not candidate.is_file():
        raise RobotFileError(f"unknown robot {name!r}: no {candidate}; known robots in "
                             f"{robots_dir()}: {known_robots()}{_hint(name, known_robots())}")
    return candidate


def scenes_dir(robot: str = "baxter") -> Path:
    """The folder holding a robot's scene files, ``<robots>/<robot>/scenes``."""
    return robots_dir() / robot / "scenes"


def known_scenes(robot: str = "baxter") -> list[str]:
    """Names of the scene files of ``robot``."""
    return sorted(f.stem for f in scenes_dir(robot).glob("*.toml"))


def scene_file(name: str, robot: str = "baxter") -> Path:
    """``<robots>/<robot>/scenes/<name>.toml``; raises :class:`SceneFileError` if absent."""
    candidate = scenes_dir(robot) / f"{name}.toml"
    if not candidate.is_file():
        known = known_scenes(robot)
        raise SceneFileError(f"no scene named {name!r} in {scenes_dir(robot)} "
                             f"(known: {', '.join(known)}).{_hint(name, known)}")
    return candidate


def _hint(name: str, known: list[str]) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    return f" Did you mean '{close[0]}'?" if close else ""


# ---------------------------------------------------------------------------------------------
# the shipped trial logs (package data ``jaxpivot/data/*.csv``)


def known_trial_logs() -> list[str]:
    """Names of the trial logs shipped with jaxpivot (``jaxpivot/data/<name>.csv``)."""
    return sorted(Path(p.name).stem for p in files("jaxpivot").joinpath("data").iterdir()
                  if p.name.endswith(".csv"))


def trial_log_file(name: str) -> Path:
    """The shipped trial log ``name`` (e.g. ``"trials"``: 40 simulated swings of exp2's object,
    see ``examples/fit_and_plan.py``), a ``.csv`` path for :func:`jaxpivot.fit.trials.load_trials`
    and ``jaxpivot fit NAME``. Raises :class:`jaxpivot.errors.TrialLogError` naming the known
    logs when there is none of that name."""
    from jaxpivot.errors import TrialLogError

    candidate = Path(str(files("jaxpivot").joinpath("data", f"{name}.csv")))
    if not candidate.is_file():
        known = known_trial_logs()
        raise TrialLogError(f"no shipped trial log named {name!r} (known: "
                            f"{', '.join(known)}).{_hint(name, known)}")
    return candidate
