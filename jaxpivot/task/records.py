"""What the integrated planner returns: segments, pivot events, the fallbacks it took.

Plain frozen dataclasses of numpy arrays and floats (SI units, radians, world = robot base
frame). ``Plan.summary()`` gives a JSON-ready dict; ``jaxpivot.task.output.write_plan`` writes the
files ``jaxpivot plan`` produces.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from jaxpivot.pivot.params import ObjectParams
    from jaxpivot.task.scene_records import Scene

STRATEGIES = ("direct", "waypoint", "split")


@dataclasses.dataclass(frozen=True, eq=False)
class PivotEvent:
    """One pivot: the arm stops, the fingers open to ``d``, the object swings to ``theta_f``.

    Attributes:
        theta0: object angle in the gripper before the pivot, rad.
        theta_d: desired angle, rad.
        d: finger distance, m.
        omega0: initial angular velocity of the object (signed), rad/s.
        g_p, alpha: in-plane gravity (m/s^2) and the angle of eq. 1 (rad) at the stop pose.
        theta_f: predicted rest angle, rad.
        v_star: pivot-point velocity when the arm stops (eq. 10), m/s, (3,), world frame.
        cos_phi: cosine of the angle between the planar velocity and r_perp (eq. 7).
        phi: that angle, signed, rad in (-pi, pi]: from r_perp to the planar velocity,
            counter-clockwise about the plane's z axis.
        q_stop: joint vector where the arm stops, rad, (n,).
        position: pivot-point position there, m, (3,), world frame.
        t_stop: time from the start of the plan at which the arm stops, s.
        segment: index of the segment that ends with this pivot.
        r_perp: the object's r_perp at the stop, world frame, (3,).
        gripper_end_speed: the gripper-frame speed the timing law imposes at the stop, m/s.
        action: the action solver's result (method-specific details), or None.
    """

    theta0: float
    theta_d: float
    d: float
    omega0: float
    g_p: float
    alpha: float
    theta_f: float
    v_star: np.ndarray
    cos_phi: float
    phi: float
    q_stop: np.ndarray
    position: np.ndarray
    t_stop: float
    segment: int
    r_perp: np.ndarray
    gripper_end_speed: float
    action: Any = None

    @property
    def speed(self) -> float:
        """|v*|, m/s."""
        return float(np.linalg.norm(self.v_star))

    def summary(self) -> dict[str, Any]:
        out = {
            k: _plain(getattr(self, k))
            for k in (
                "theta0", "theta_d", "d", "omega0", "g_p", "alpha", "theta_f", "v_star",
                "cos_phi", "phi", "q_stop", "position", "t_stop", "segment", "r_perp",
                "gripper_end_speed",
            )
        }  # fmt: skip
        out["speed"] = self.speed
        for k in ("theta0", "theta_d", "alpha", "theta_f", "phi"):
            out[k + "_deg"] = float(np.rad2deg(getattr(self, k)))
        if self.action is not None:
            out["action_method"] = getattr(self.action, "method", None)
            out["action_margin"] = _plain(getattr(self.action, "margin", None))
            prob = getattr(self.action, "success_probability", None)
            out["action_success_probability"] = _plain(prob)
        return out


@dataclasses.dataclass(frozen=True, eq=False)
class Segment:
    """One timed piece of the motion, carrying the object at a fixed angle.

    Attributes:
        trajectory: :class:`jaxpivot.timing.law.Trajectory` (starts at rest).
        object_angle: the object's angle in the gripper during this segment, rad.
        path: the geometric joint path it was timed on, rad, (N, n).
        ends_with_pivot: True when the arm stops here with velocity v* and the object swings.
        t_start: time from the start of the plan, s.
    """

    trajectory: Any
    object_angle: float
    path: np.ndarray
    ends_with_pivot: bool
    t_start: float

    @property
    def duration(self) -> float:
        return float(self.trajectory.duration)


@dataclasses.dataclass(frozen=True)
class WaypointAttempt:
    """A waypoint P_w that Algorithm 1 tried (eq. 11)."""

    position: tuple[float, float, float]  # m, world frame
    direction: tuple[float, float, float]  # unit u from P_f to P_w
    cos_phi: float  # of the motion P_w -> P_f against r_perp at P_f
    kind: str  # "eq11", "up", ...
    status: str  # "used", "unreachable", "no_path", "infeasible", ...
    reason: str = ""


@dataclasses.dataclass(frozen=True, eq=False)
class Plan:
    """An integrated plan (paper Algorithms 1 and 2).

    Attributes:
        scene: the scene name.
        strategy: ``"direct"``, ``"waypoint"`` or ``"split"``.
        segments: ordered :class:`Segment` s.
        pivots: :class:`PivotEvent` s (one per pivot, in order).
        waypoints: the waypoints tried (:class:`WaypointAttempt`).
        fallbacks: one sentence per fallback taken, in order.
        timings: seconds spent per stage (``"action"``, ``"planning"``, ``"timing"``, ``"total"``).
        joint_names: names of the arm joints.
        params: the object parameters the plan was made with (the scene's, or the override
            given to ``plan_task``); what the outputs draw the swing with. ``None`` for a
            plan put together by hand.
        scene_data: the loaded :class:`jaxpivot.task.scene_records.Scene` the plan was made for (its
            file path, object and tolerance delta); ``None`` for a plan put together by hand.
            The outputs use it and never reload a scene by name.
    """

    scene: str
    strategy: str
    segments: tuple[Segment, ...]
    pivots: tuple[PivotEvent, ...]
    waypoints: tuple[WaypointAttempt, ...]
    fallbacks: tuple[str, ...]
    timings: dict[str, float]
    joint_names: tuple[str, ...]
    params: ObjectParams | None = None
    scene_data: Scene | None = None

    @property
    def scene_file(self):
        """The scene file the plan was made from (``pathlib.Path``), or None."""
        return None if self.scene_data is None else self.scene_data.path

    @property
    def delta(self) -> float | None:
        """The scene's success tolerance, rad, or None without ``scene_data``."""
        return None if self.scene_data is None else float(self.scene_data.integration.delta)

    @property
    def duration(self) -> float:
        """Total motion time, s (the swing after the last stop not included)."""
        return float(sum(s.duration for s in self.segments))

    @property
    def pivot(self) -> PivotEvent:
        """The first pivot event."""
        return self.pivots[0]

    def trajectory(self):
        """All segments joined: (t (M,), q (M, n), qd, qdd), times from the plan start."""
        ts, qs, qds, qdds = [], [], [], []
        for seg in self.segments:
            tr = seg.trajectory
            ts.append(tr.t + seg.t_start)
            qs.append(tr.q)
            qds.append(tr.qd)
            qdds.append(tr.qdd)
        return tuple(np.concatenate(x) for x in (ts, qs, qds, qdds))

    def summary(self) -> dict[str, Any]:
        """A JSON-ready description of the plan."""
        return {
            "scene": self.scene,
            "scene_file": None if self.scene_file is None else str(self.scene_file),
            "object_params": None if self.params is None else self.params.to_dict(),
            "strategy": self.strategy,
            "duration": self.duration,
            "joint_names": list(self.joint_names),
            "segments": [
                {
                    "t_start": s.t_start,
                    "duration": s.duration,
                    "object_angle": s.object_angle,
                    "object_angle_deg": float(np.rad2deg(s.object_angle)),
                    "ends_with_pivot": s.ends_with_pivot,
                    "end_speed": float(s.trajectory.end_speed),
                    "n_samples": int(len(s.trajectory.t)),
                    "max_end_speed": float(s.trajectory.max_end_speed),
                }
                for s in self.segments
            ],
            "pivots": [p.summary() for p in self.pivots],
            "waypoints": [dataclasses.asdict(w) for w in self.waypoints],
            "fallbacks": list(self.fallbacks),
            "timings": dict(self.timings),
        }


def _plain(v):
    if v is None:
        return None
    if isinstance(v, np.ndarray) or np.ndim(v) > 0:
        return np.asarray(v, dtype=float).tolist()
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    return float(v)
