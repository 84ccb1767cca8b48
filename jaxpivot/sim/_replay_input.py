"""What the replay needs from a plan: one :class:`PivotInput` per pivot, read from a plan folder
(``plan.json`` + ``trajectory_<k>.json``) or from an in-memory :class:`jaxpivot.task.records.Plan`.

Two generations of plans are read:

* **Old plans** (the segment's trajectory ends at speed v*, the arm "stops" at once): the object
  is carried locked in the grip, the fingers go to d at the trajectory's end (the release), and
  the stop is replaced by a linear velocity ramp of ``brake_ms`` (default 20 ms).
* **Plans with the stop model** (pivot events with ``t_release``, ``d_hold``, ``braking``,
  ``predicted``; trajectories that end at rest and carry ``gripper_events``): the arm follows
  the trajectory to rest, the object is carried at ``d_hold`` and the fingers are at d from
  ``t_release`` on. ``brake_ms``, if given, replaces the planned braking (from its start) by a
  ramp of that length (e.g. to show what an impossibly short stop costs).

Times are seconds from the start of the pivot's segment.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.params import PAPER_TOLERANCE, ObjectParams
from jaxpivot.task.plan_json import field as _get
from jaxpivot.task.plan_json import pivot_number, read_plan_json

DEFAULT_BRAKE_MS = 20.0
"""The braking ramp given to a plan whose trajectory ends at speed (old plans), ms."""


@dataclasses.dataclass(frozen=True, eq=False)
class PivotInput:
    """One pivot as the replay runs it (rad, m, s from the segment start).

    Attributes:
        index, segment: the pivot's number and its segment's.
        trajectory: the segment's :class:`jaxpivot.timing.trajectory.Trajectory`.
        theta0, theta_d, theta_f: initial, desired and predicted rest angle, rad.
        d: release finger distance, m. d_hold: carrying finger distance, m (None: the plan has
            none, the object is carried locked).
        t_release: the fingers are at d from then on, s.
        brake: length of the braking ramp that replaces the plan's stop, s (None: the
            trajectory's own stop). t_brake: where the ramp starts, s.
        stop_model: the plan's stop model (``"instant"`` for an old plan).
        braking: the plan's braking interval (t_a, t_b), s, or None (an old plan).
        predicted_t, predicted_theta: jaxpivot's predicted theta(t), (K,) s and rad.
        omega0, g_p, alpha, phi: the plan's values (rad/s, m/s^2, rad, rad).
    """

    index: int
    segment: int
    trajectory: Any
    theta0: float
    theta_d: float
    theta_f: float
    d: float
    d_hold: float | None
    t_release: float
    brake: float | None
    t_brake: float | None
    stop_model: str
    braking: tuple[float, float] | None
    predicted_t: np.ndarray
    predicted_theta: np.ndarray
    omega0: float
    g_p: float
    alpha: float
    phi: float


@dataclasses.dataclass(frozen=True, eq=False)
class ReplayPlan:
    """A plan as the replay reads it: scene, object, tolerance, robot and pivots."""

    scene: str
    source: Path | None
    params: ObjectParams
    delta: float
    robot: str
    arm: str | None
    pivots: tuple[PivotInput, ...]
    notes: tuple[str, ...]


def _scene_record(doc: dict):
    """The Scene that plan.json carries (``scene_record``), or None for a plan written before
    plans carried their scene; InvalidInputError for a malformed record."""
    if doc.get("scene_record") is None:
        return None
    from jaxpivot.task.scene_json import scene_from_dict

    return scene_from_dict(doc["scene_record"])


def _scene_info(scene_data, scene_file, scene_name, notes):
    """(delta, robot, arm) from the scene record, its file, or its name; defaults noted."""
    if scene_data is None:
        from jaxpivot.task.scene import load_scene

        for src in (scene_file, scene_name):
            if src is None or (src == scene_file and not Path(src).is_file()):
                continue
            try:
                scene_data = load_scene(src)
                break
            except Exception as exc:  # noqa: BLE001 (any failure: fall back and say so)
                notes.append(f"scene {str(src)!r} could not be loaded ({exc})")
    if scene_data is None:
        notes.append(f"no scene data: delta = {math.degrees(PAPER_TOLERANCE):.2f} deg "
                     f"(the paper's), robot baxter (its default arm)")  # fmt: skip
        return PAPER_TOLERANCE, "baxter", None
    return float(scene_data.integration.delta), scene_data.robot, scene_data.arm


def _moving_end(traj) -> bool:
    return bool(np.any(np.asarray(traj.end_velocity) != 0.0)
                or np.abs(np.asarray(traj.qd)[-1]).max() > 1e-9)  # fmt: skip


def _release_from_events(events, d) -> float | None:
    """The time (s) the fingers reach ``d`` by the segment's gripper events (the last
    ``"release"`` event, or without ``what`` fields the last event to distance d), or None."""
    best = None
    for ev in events or ():
        what = _get(ev, "what")
        dist = float(_get(ev, "finger_distance", math.nan))
        if what == "release" or (what is None and math.isfinite(dist) and abs(dist - d) < 1e-9):
            best = float(_get(ev, "time")) + float(_get(ev, "delay", 0.0) or 0.0)
    return best


def _stop_fields(piv) -> dict:
    """``t_release``, ``d_hold``, ``braking``, ``predicted`` of a pivot (None where absent):
    flat in a plan.json pivot, in the ``stop`` record (``ReleaseStop``) of a PivotEvent."""
    stop = None if isinstance(piv, dict) else _get(piv, "stop")
    src = piv if stop is None else stop
    pred = _get(src, "predicted")
    if pred is None and _get(src, "predicted_t") is not None:
        pred = {"t": _get(src, "predicted_t"), "theta": _get(src, "predicted_theta")}
    return {"t_release": _get(src, "t_release"), "d_hold": _get(src, "d_hold"),
            "braking": _get(src, "braking"), "predicted": pred}  # fmt: skip


def _predicted(piv, pred, params, theta0, t_stop):
    if pred is not None and _get(pred, "t") is not None:
        return (np.asarray(_get(pred, "t"), float), np.asarray(_get(pred, "theta"), float))
    from jaxpivot.pivot.dynamics import swing

    res = swing(params, theta0, float(_get(piv, "omega0")), float(_get(piv, "d")),
                float(_get(piv, "g_p")), float(_get(piv, "alpha")), trace=True)  # fmt: skip
    m = int(res.n_steps) + 1
    return t_stop + np.asarray(res.trace_t)[:m], np.asarray(res.trace_theta)[:m]


def pivot_input(k, piv, traj, events, params, brake_ms, notes) -> PivotInput:
    """The :class:`PivotInput` of pivot ``k`` (``piv``: a PivotEvent or its plan.json dict)."""
    T = float(traj.duration)
    d = pivot_number(piv, "d", k)
    moving = _moving_end(traj)
    stop = _stop_fields(piv)
    t_rel = stop["t_release"]
    from_events = _release_from_events(events, d)
    if t_rel is None:
        t_rel = from_events if from_events is not None else T
    elif from_events is not None and abs(from_events - float(t_rel)) > 1e-6:
        notes.append(f"pivot {k}: t_release {float(t_rel):.4f} s differs from the gripper "
                     f"events' {from_events:.4f} s; using t_release")  # fmt: skip
    braking = stop["braking"]
    t_brake = float(braking[0]) if braking is not None else T
    if brake_ms is None and moving:
        brake_ms = DEFAULT_BRAKE_MS
    brake = None if brake_ms is None else float(brake_ms) / 1000.0
    if brake is not None and not (math.isfinite(brake) and brake > 0):
        raise InvalidInputError(f"brake_ms must be > 0 ms, got {brake_ms!r}")
    if moving:
        notes.append(f"pivot {k}: the trajectory ends at {float(traj.end_speed):.3f} m/s (a "
                     f"plan without the stop model); the arm stops by a {brake_ms:g} ms "
                     f"linear velocity ramp after its end")  # fmt: skip
    elif brake is not None:
        notes.append(f"pivot {k}: the planned braking from t = {t_brake:.3f} s is replaced by "
                     f"a {brake_ms:g} ms ramp")  # fmt: skip
    d_hold = stop["d_hold"]
    if d_hold is None:
        notes.append(f"pivot {k}: no d_hold in the plan: the object is carried locked")
    theta0 = pivot_number(piv, "theta0", k)
    pt, pth = _predicted(piv, stop["predicted"], params, theta0, T if moving else float(t_rel))
    return PivotInput(
        index=k, segment=int(_get(piv, "segment")), trajectory=traj, theta0=theta0,
        theta_d=pivot_number(piv, "theta_d", k), theta_f=pivot_number(piv, "theta_f", k), d=d,
        d_hold=None if d_hold is None else float(d_hold), t_release=float(t_rel), brake=brake,
        t_brake=t_brake if brake is not None else None,
        stop_model=str(_get(piv, "stop_model") or "instant"),
        braking=None if braking is None else (float(braking[0]), float(braking[1])), predicted_t=pt,
        predicted_theta=pth, omega0=pivot_number(piv, "omega0", k),
        g_p=pivot_number(piv, "g_p", k), alpha=pivot_number(piv, "alpha", k),
        phi=pivot_number(piv, "phi", k),
    )  # fmt: skip


def read_plan(plan_or_dir, *, brake_ms: float | None = None,
              params: ObjectParams | None = None) -> ReplayPlan:  # fmt: skip
    """The :class:`ReplayPlan` of a plan folder (``jaxpivot plan --out``) or a ``Plan``.

    ``params``: the true object (default: the plan's ``object_params``, else the paper's).

    Raises:
        InvalidInputError: no plan.json in the folder, a missing trajectory file, no pivot.
    """
    notes: list[str] = []
    if isinstance(plan_or_dir, str | Path):
        folder = Path(plan_or_dir)
        doc = read_plan_json(folder)
        pivots = doc.get("pivots", [])
        scene_data, name = _scene_record(doc), doc.get("scene", "?")
        scene_file = doc.get("scene_file")
        plan_params = doc.get("object_params")
        plan_params = None if plan_params is None else ObjectParams(**plan_params)
        trajs, events = _trajectories(folder, {int(p["segment"]) for p in pivots})
    else:
        plan, folder = plan_or_dir, None
        pivots, name = list(plan.pivots), plan.scene
        scene_data, scene_file, plan_params = plan.scene_data, None, plan.params
        trajs = {k: s.trajectory for k, s in enumerate(plan.segments)}
        events = {k: _get(s, "gripper_events") or _get(s.trajectory, "gripper_events")
                  for k, s in enumerate(plan.segments)}  # fmt: skip
    if not pivots:
        raise InvalidInputError(f"plan {name!r} has no pivot event to replay")
    params = params or plan_params or ObjectParams.paper()
    delta, robot, arm = _scene_info(scene_data, scene_file, name, notes)
    inputs = tuple(pivot_input(k, p, trajs[int(_get(p, "segment"))],
                               events.get(int(_get(p, "segment"))), params, brake_ms, notes)
                   for k, p in enumerate(pivots))  # fmt: skip
    return ReplayPlan(name, folder, params, delta, robot, arm, inputs, tuple(notes))


def _trajectories(folder: Path, segments) -> tuple[dict, dict]:
    from jaxpivot.timing.trajectory import Trajectory

    trajs, events = {}, {}
    for k in sorted(segments):
        path = folder / f"trajectory_{k}.json"
        if not path.is_file():
            raise InvalidInputError(f"plan folder {str(folder)!r} lacks {path.name} (segment "
                                    f"{k} ends with a pivot)")  # fmt: skip
        trajs[k] = Trajectory.from_json(path)
        events[k] = json.loads(path.read_text()).get("gripper_events")
    return trajs, events
