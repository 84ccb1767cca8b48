"""What the 3D replay draws, read from a plan folder or an in-memory plan: :func:`read_source`.

A plan folder (``jaxpivot plan --out DIR``) holds ``plan.json`` and ``trajectory_<k>.json``;
``plan.json`` carries the scene it was planned for (``"scene_record"``,
:mod:`jaxpivot.task.scene_json`): its obstacles and the object's shape are drawn from there,
wherever the folder is opened. Only a plan written before the record existed falls back to
its ``scene_file`` (the path as typed), else to the installed scene of its name (a note says
so). A :class:`jaxpivot.task.records.Plan` carries its scene (``scene_data``).

The object's swing after each release is the plan's own prediction: under the braking stop
model the stored ``predicted`` θ(t) (from ``pivot.stop.stop_trace``), under the instantaneous
ones (``impulse``, ``paper``) the swing of eqs. 1-4 from the plan's ω0, d, g_p and α,
recomputed with the plan's object parameters. A MuJoCo replay result (``replay.json`` of
``jaxpivot replay``, or a :class:`jaxpivot.sim.mujoco_replay.ReplayReport`)
adds the replayed object's θ(t) per pivot.

Times are on the plan clock (s from the plan's start), angles in rad, lengths in m, positions
in the robot base frame.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.errors import InvalidInputError
from jaxpivot.task.plan_json import field as _get
from jaxpivot.task.plan_json import read_json, read_plan_json


@dataclasses.dataclass(frozen=True, eq=False)
class SegmentView:
    """One timed segment: its trajectory (``jaxpivot.timing.trajectory.Trajectory``), start
    time on the plan clock (s), the object's angle while carried (rad) and whether it ends
    with a pivot."""

    trajectory: Any
    t_start: float
    object_angle: float
    ends_with_pivot: bool

    @property
    def t_end(self) -> float:
        return self.t_start + float(self.trajectory.duration)


@dataclasses.dataclass(frozen=True, eq=False)
class PivotView:
    """One pivot as drawn.

    Attributes:
        segment: the segment it ends.
        t_release: when the object starts to swing (the fingers at d), plan clock, s.
        swing_t, swing_theta: the predicted θ(t) from the release to rest, (K,) s and rad.
        theta0, theta_d, theta_f: before, wanted, predicted rest angle, rad.
        d: release finger distance, m. stop_model: the plan's.
        v_release: pivot-point velocity at the release (v*), (3,) m/s, base frame.
    """

    segment: int
    t_release: float
    swing_t: np.ndarray
    swing_theta: np.ndarray
    theta0: float
    theta_d: float
    theta_f: float
    d: float
    stop_model: str
    v_release: np.ndarray


@dataclasses.dataclass(frozen=True, eq=False)
class ReplayTrace:
    """The object's θ(t) in a MuJoCo replay of one pivot: segment, times on the plan clock
    (s), angles (rad), the replay's rest angle (rad)."""

    segment: int
    t: np.ndarray
    theta: np.ndarray
    theta_f: float


@dataclasses.dataclass(frozen=True, eq=False)
class PlanSource:
    """Everything the replay draws (see the module docstring).

    Attributes:
        scene, strategy: names. robot, arm: the robot file's name and arm (None: its default).
        segments, pivots: :class:`SegmentView` s and :class:`PivotView` s in order.
        waypoints: the waypoints tried, ``(position (3,) m, status, kind)`` each.
        split_point: the pivot point where a split plan pivots mid-path, (3,) m, or None.
        obstacles: the scene's :class:`jaxpivot.task.scene_records.ObstacleSpec` s.
        shape: the object's :class:`jaxpivot.arm.collision.ObjectShape` (None: no scene).
        replay: :class:`ReplayTrace` s (empty without a replay result).
        notes: sentences on what was assumed. folder: the plan folder, or None.
    """

    scene: str
    strategy: str
    robot: str
    arm: str | None
    segments: tuple[SegmentView, ...]
    pivots: tuple[PivotView, ...]
    waypoints: tuple[tuple[np.ndarray, str, str], ...]
    split_point: np.ndarray | None
    obstacles: tuple
    shape: Any
    replay: tuple[ReplayTrace, ...]
    notes: tuple[str, ...]
    folder: Path | None

    @property
    def t_end(self) -> float:
        """When everything is at rest: the last segment's end or the last swing's, s."""
        ends = [s.t_end for s in self.segments] + [float(p.swing_t[-1]) for p in self.pivots]
        return max(ends)


def read_source(plan_or_dir, *, replay=None) -> PlanSource:
    """The :class:`PlanSource` of a plan folder or a ``Plan``.

    ``replay``: a ``ReplayReport``, a ``replay.json`` path, None (a folder's own
    ``replay.json`` if it has one) or False (none).

    Raises:
        InvalidInputError: not a plan folder (no such folder, no ``plan.json``), a missing or
            unreadable trajectory or replay file, a plan without segments.
    """
    notes: list[str] = []
    if isinstance(plan_or_dir, str | Path):
        folder = Path(plan_or_dir)
        doc = read_plan_json(folder)
        segments = _folder_segments(folder, doc)
        scene = _scene_of(_record(doc.get("scene_record")), doc.get("scene_file"),
                          doc.get("scene"), notes)  # fmt: skip
        params = doc.get("object_params")
        if params is not None:
            from jaxpivot.pivot.params import ObjectParams

            params = ObjectParams(**params)
        name, strategy = str(doc.get("scene", "?")), str(doc.get("strategy", "?"))
        pivots_raw, waypoints_raw = doc.get("pivots", []), doc.get("waypoints", [])
        if replay is None and (folder / "replay.json").is_file():
            replay = folder / "replay.json"
    elif hasattr(plan_or_dir, "segments") and hasattr(plan_or_dir, "pivots"):
        plan, folder = plan_or_dir, None
        segments = tuple(SegmentView(s.trajectory, float(s.t_start), float(s.object_angle),
                                     bool(s.ends_with_pivot)) for s in plan.segments)  # fmt: skip
        scene = _scene_of(plan.scene_data, None, plan.scene, notes)
        params, name, strategy = plan.params, plan.scene, plan.strategy
        pivots_raw, waypoints_raw = list(plan.pivots), list(plan.waypoints)
    else:
        raise InvalidInputError(f"expected a plan folder or a Plan, got "
                                f"{type(plan_or_dir).__name__}")
    if not segments:
        raise InvalidInputError(f"plan {name!r} has no segment to show")
    if params is None and scene is not None:
        params = scene.object.params
    pivots = tuple(_pivot(p, segments, params) for p in pivots_raw)
    waypoints = tuple((np.asarray(_get(w, "position"), float), str(_get(w, "status")),
                       str(_get(w, "kind"))) for w in waypoints_raw)  # fmt: skip
    split = None
    if strategy == "split" and pivots_raw:
        split = np.asarray(_get(pivots_raw[0], "position"), float)
    traces = () if replay is None or replay is False else _replay_traces(replay, segments, notes)
    return PlanSource(
        scene=name, strategy=strategy, robot=scene.robot if scene else "baxter",
        arm=scene.arm if scene else None, segments=segments, pivots=pivots, waypoints=waypoints,
        split_point=split, obstacles=tuple(scene.obstacles) if scene else (),
        shape=scene.grasped_shape() if scene else None, replay=traces, notes=tuple(notes),
        folder=folder)  # fmt: skip


def _folder_segments(folder: Path, doc: dict) -> tuple[SegmentView, ...]:
    from jaxpivot.timing.trajectory import Trajectory

    out = []
    for k, seg in enumerate(doc.get("segments", [])):
        path = folder / f"trajectory_{k}.json"
        if not path.is_file():
            raise InvalidInputError(f"plan folder {str(folder)!r} lacks {path.name} (the plan "
                                    f"has {len(doc['segments'])} segments)")  # fmt: skip
        try:
            traj = Trajectory.from_json(path)
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidInputError(f"{str(path)!r} is not a trajectory file ({exc})") from None
        out.append(SegmentView(traj, float(seg["t_start"]), float(seg["object_angle"]),
                               bool(seg["ends_with_pivot"])))  # fmt: skip
    return tuple(out)


def _record(data):
    """The Scene of plan.json's ``scene_record`` (None: a plan without one)."""
    if data is None:
        return None
    from jaxpivot.task.scene_json import scene_from_dict

    return scene_from_dict(data)


def _scene_of(scene_data, scene_file, name, notes):
    """The plan's scene: its record, else (an older plan) loaded from its file, else by its
    name (noted)."""
    if scene_data is not None:
        return scene_data
    from jaxpivot.task.scene import load_scene

    if scene_file is not None and Path(scene_file).is_file():
        return load_scene(scene_file)
    if name is None:
        notes.append("the plan names no scene: no obstacles, no object")
        return None
    try:
        scene = load_scene(name)
    except Exception as exc:  # noqa: BLE001 (draw without the scene and say so)
        notes.append(f"scene {name!r} could not be loaded ({exc}): no obstacles, no object")
        return None
    where = "no scene file" if scene_file is None else f"scene file {scene_file!r} not found"
    notes.append(f"the plan has {where}: the scene {name!r} of this installation is drawn")
    return scene


def _pivot(p, segments, params) -> PivotView:
    """A pivot event (a PivotEvent or its plan.json dict) as a :class:`PivotView`."""
    k = int(_get(p, "segment"))
    seg = segments[k]
    stop = None if isinstance(p, dict) else _get(p, "stop")
    src = p if stop is None else stop
    pred = _get(src, "predicted")
    if pred is None and _get(src, "predicted_t") is not None:
        pred = {"t": _get(src, "predicted_t"), "theta": _get(src, "predicted_theta")}
    v = _get(src, "v_release")
    v = np.asarray(_get(p, "v_star") if v is None else v, float)
    if pred is not None:  # braking: from the release, segment clock
        t_rel = seg.t_start + float(_get(src, "t_release"))
        t = seg.t_start + np.asarray(_get(pred, "t"), float)
        theta = np.asarray(_get(pred, "theta"), float)
    else:  # an instantaneous stop at the segment's end
        t_rel = seg.t_end
        t, theta = _instant_swing(p, params)
        t = t_rel + t
    return PivotView(k, t_rel, t, theta, float(_get(p, "theta0")), float(_get(p, "theta_d")),
                     float(_get(p, "theta_f")), float(_get(p, "d")),
                     str(_get(p, "stop_model") or "paper"), v)  # fmt: skip


def _instant_swing(p, params) -> tuple[np.ndarray, np.ndarray]:
    """θ(t) after an instantaneous stop (eqs. 1-4), s from the stop and rad."""
    if params is None:
        raise InvalidInputError("the plan carries no object parameters (object_params) and its "
                                "scene could not be loaded: the swing cannot be drawn")
    from jaxpivot.pivot.dynamics import swing

    res = swing(params, float(_get(p, "theta0")), float(_get(p, "omega0")), float(_get(p, "d")),
                float(_get(p, "g_p")), float(_get(p, "alpha")), trace=True)  # fmt: skip
    m = int(res.n_steps) + 1
    return np.asarray(res.trace_t, float)[:m], np.asarray(res.trace_theta, float)[:m]


def _replay_traces(replay, segments, notes) -> tuple[ReplayTrace, ...]:
    """The replayed θ(t) per pivot from a ReplayReport or a replay.json path."""
    if isinstance(replay, str | Path):
        doc = read_json(Path(replay), "is missing")
        pivots = doc.get("pivots", [])
        rows = [(p, _get(p, "trace") or {}) for p in pivots]
        rows = [(p, _get(tr, "t"), _get(tr, "theta")) for p, tr in rows]
    else:
        rows = [(p, _get(p, "t"), _get(p, "theta")) for p in _get(replay, "pivots", ())]
    out = []
    for p, t, theta in rows:
        k = int(_get(p, "segment", -1))
        if t is None or theta is None or not 0 <= k < len(segments):
            notes.append("the replay result has no theta(t) of the object (run `jaxpivot "
                         "replay` again): the replayed object is not drawn")  # fmt: skip
            return ()
        theta_f = _get(p, "theta_f")
        out.append(ReplayTrace(k, segments[k].t_start + np.asarray(t, float),
                               np.asarray(theta, float),
                               math.nan if theta_f is None else float(theta_f)))  # fmt: skip
    return tuple(out)
