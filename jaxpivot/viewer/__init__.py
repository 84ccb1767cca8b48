"""See a plan: a 3D replay of the arm, the obstacles and the swinging object in a browser.

``show(plan)`` renders a plan (or a plan folder) as one self-contained HTML page (MeshCat's
viewer embedded; nothing is fetched), inline in Jupyter; ``write_replay_html`` writes it as a
file (``jaxpivot plan`` writes ``DIR/replay.html``; ``jaxpivot view DIR`` rebuilds it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxpivot._lazy import attach

_EXPORTS: dict[str, str] = {
    "enable_mesh_cache": "jaxpivot.viewer._mesh_cache",
    "MeshPart": "jaxpivot.viewer.meshes",
    "RobotMeshes": "jaxpivot.viewer.meshes",
    "robot_meshes": "jaxpivot.viewer.meshes",
    "PlanSource": "jaxpivot.viewer.source",
    "read_source": "jaxpivot.viewer.source",
    "Phase": "jaxpivot.viewer.timeline",
    "Timeline": "jaxpivot.viewer.timeline",
    "sample_timeline": "jaxpivot.viewer.timeline",
    "REPLAY_HTML": "jaxpivot.viewer.view",
    "ReplayView": "jaxpivot.viewer.view",
    "show": "jaxpivot.viewer.view",
    "write_replay_html": "jaxpivot.viewer.view",
}

__getattr__, __dir__, __all__ = attach(__name__, _EXPORTS)

if TYPE_CHECKING:
    from jaxpivot.viewer._mesh_cache import enable_mesh_cache
    from jaxpivot.viewer.meshes import MeshPart, RobotMeshes, robot_meshes
    from jaxpivot.viewer.source import PlanSource, read_source
    from jaxpivot.viewer.timeline import Phase, Timeline, sample_timeline
    from jaxpivot.viewer.view import REPLAY_HTML, ReplayView, show, write_replay_html
