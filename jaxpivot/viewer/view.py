"""See a plan: the 3D replay as a page, a file, or inline in Jupyter.

>>> view = show(plan)                 # a Plan, or a plan folder written by `jaxpivot plan`
>>> view                              # in a notebook: the replay inline
>>> view.write("replay.html")         # the same page as one self-contained file

:func:`show` reads the plan (:mod:`jaxpivot.viewer.source`), samples its key frames
(:mod:`jaxpivot.viewer.timeline`), draws the robot's meshes, the scene and the markers
(:mod:`jaxpivot.viewer.scene`) and assembles the page (:mod:`jaxpivot.viewer.page`).
:func:`write_replay_html` is what ``jaxpivot plan`` and ``jaxpivot view`` call.
"""

from __future__ import annotations

import dataclasses
import html
import math
import os
from pathlib import Path

from jaxpivot.errors import InvalidInputError, OutputPathError

REPLAY_HTML = "replay.html"
"""The page's name in a plan folder."""


@dataclasses.dataclass(frozen=True, eq=False)
class ReplayView:
    """A rendered replay page.

    Attributes:
        html: the self-contained page (str).
        scene: the plan's scene name. duration: the animation's length, s.
        notes: sentences on what was assumed (also shown on the page).
    """

    html: str
    scene: str
    duration: float
    notes: tuple[str, ...] = ()

    def write(self, path) -> Path:
        """Write the page to ``path`` (a file; its folder must exist); returns the path."""
        path = check_page_path(path)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(self.html, encoding="utf-8")
        os.replace(tmp, path)
        return path

    def _repr_html_(self) -> str:
        """The page in an iframe (Jupyter's rich display)."""
        return (f'<iframe srcdoc="{html.escape(self.html, quote=True)}" style="width: 100%; '
                f'height: 560px; border: none" title="jaxpivot replay: '
                f'{html.escape(self.scene)}"></iframe>')  # fmt: skip


def check_page_path(path) -> Path:
    """``Path(path)`` if a page can be written there: not a folder, and its folder exists.

    Raises:
        OutputPathError: as above (checked before the page is built, and again at writing).
    """
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{str(path)!r} is a folder; give the page's file path "
                              f"(e.g. {str(path / REPLAY_HTML)!r})")  # fmt: skip
    if not path.parent.is_dir():
        raise OutputPathError(f"cannot write {str(path)!r}: {str(path.parent)!r} is not a "
                              f"folder")  # fmt: skip
    return path


def show(plan_or_dir, *, replay=None, robot=None, fps: float = 50.0) -> ReplayView:
    """The 3D replay of a plan (a :class:`jaxpivot.task.records.Plan` or a plan folder).

    Args:
        plan_or_dir: the plan, or the folder ``jaxpivot plan SCENE --out DIR`` wrote.
        replay: a MuJoCo replay result to draw beside the prediction: a
            :class:`jaxpivot.sim.mujoco_replay.ReplayReport` or a ``replay.json`` path
            (default: the folder's ``replay.json`` if there is one; False: none).
        robot: the :class:`jaxpivot.arm.robot.Robot` (default: the plan's scene's, shared).
        fps: key frames per second outside the swings (> 0).

    Returns:
        A :class:`ReplayView` (``_repr_html_`` for Jupyter, ``write(path)``).

    Raises:
        InvalidInputError: not a plan or plan folder, missing or unreadable files, fps <= 0.
    """
    from jaxpivot.viewer import page, scene
    from jaxpivot.viewer.meshes import robot_meshes
    from jaxpivot.viewer.source import read_source
    from jaxpivot.viewer.timeline import sample_timeline

    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0.0):
        raise InvalidInputError(f"fps must be a finite number > 0, got {fps!r}")
    src = read_source(plan_or_dir, replay=replay)
    if robot is None:
        from jaxpivot.arm.robot import shared_robot

        robot = shared_robot(src.robot, src.arm)
    tl = sample_timeline(src, robot, fps=fps)
    cmds = scene.scene_commands(src, tl, robot_meshes(robot), robot)
    cam, target = scene.camera(src, tl)
    text = page.render_page(cmds, title=f"jaxpivot replay: {src.scene} ({src.strategy} plan)",
                            lines=_summary(src), legend=_legend(src), notes=src.notes,
                            camera=cam, target=target, readout=page.readout_data(tl))  # fmt: skip
    return ReplayView(text, src.scene, tl.duration, src.notes)


def write_replay_html(plan_or_dir, path=None, **options) -> Path:
    """Write the replay page of a plan; returns its path.

    ``path``: the file (default: ``replay.html`` in the plan folder; required for an
    in-memory plan). ``options``: as :func:`show`.
    """
    if path is None:
        if not isinstance(plan_or_dir, str | Path):
            raise InvalidInputError("an in-memory plan has no folder: give the page's path")
        path = Path(plan_or_dir) / REPLAY_HTML
    return show(plan_or_dir, **options).write(path)


def _deg(x: float, digits: int) -> float:
    """x rad in degrees, rounded, with no negative zero ("-0.00" reads as a sign)."""
    return round(math.degrees(x), digits) + 0.0


def _summary(src) -> list[str]:
    out = []
    for k, p in enumerate(src.pivots):
        out.append(f"pivot {k}: theta {_deg(p.theta0, 1):.1f} -> "
                   f"{_deg(p.theta_f, 2):.2f} deg (wanted {_deg(p.theta_d, 1):.1f}), "
                   f"d = {p.d * 1e3:.1f} mm, release at t = {p.t_release:.3f} s with "
                   f"|v*| = {float((p.v_release ** 2).sum()) ** 0.5:.3f} m/s ({p.stop_model} "
                   f"stop)")  # fmt: skip
    for tr in src.replay:
        out.append(f"MuJoCo replay of segment {tr.segment}: rest at "
                   f"{_deg(tr.theta_f, 2):.2f} deg")  # fmt: skip
    out.append("panel (top right): Animations > default: play / pause / time slider / "
               "timeScale; mouse: turn, pan, zoom")  # fmt: skip
    return out


def _legend(src) -> list[tuple[str, int]]:
    from jaxpivot.viewer.scene import ARROW_SECONDS, COLOURS, REPLAY_SHIFT

    items = [("object (predicted theta(t))", COLOURS["object"])]
    if src.replay:
        items.append((f"object in the MuJoCo replay (drawn {REPLAY_SHIFT:g} thicknesses "
                      f"beside it)", COLOURS["mujoco"]))  # fmt: skip
    items += [("pivot point's path", COLOURS["pivot_path"]),
              (f"release point, v* arrow (|v*| x {ARROW_SECONDS:g} s)", COLOURS["release"])]
    statuses = {status for _, status, _ in src.waypoints}
    if "used" in statuses:
        items.append(("waypoint used", COLOURS["waypoint_used"]))
    if statuses - {"used"}:
        items.append(("waypoint tried, rejected", COLOURS["waypoint"]))
    if src.split_point is not None:
        items.append(("split point (pivot mid-path)", COLOURS["split_point"]))
    if src.obstacles:
        items.append(("obstacles", COLOURS["obstacle"]))
    return items
