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

STRATEGIES = ("direct", "waypoint", "split", "carry")


@dataclasses.dataclass(frozen=True)
class GripperEvent:
    """A finger command: at ``time`` (s from the segment start; negative: before the segment's
    motion starts, during the wait at its start pose, or for a flick's return during the
    back-off before it) the fingers are commanded to
    ``finger_distance`` (m) and reach it ``delay`` s later (the robot file's finger delay).
    ``what``: ``"release"`` (open to the pivot's d) or ``"grip"`` (close to d_hold)."""

    time: float
    finger_distance: float
    delay: float
    what: str

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, eq=False)
class ReleaseStop:
    """How a pivot happens under the stop model: the arm brakes to rest and the fingers open on
    the way (from just before the last speed peak to rest; :attr:`phase` says where).

    Attributes:
        t_release: when the fingers are at ``d``, s from the segment start.
        d_hold: carrying finger distance until then, m.
        braking: (t_a, t_b), s from the segment start: from the last peak of the pivot-point
            speed to rest (t_b = the segment's end).
        predicted_t, predicted_theta: the predicted swing θ(t) from the release to rest, s from
            the segment start and rad, (M,) each.
        hold_margin: static friction at d_hold minus the largest torque on the held object
            before the release, N·m (> 0: the grip holds).
        v_release: pivot-point velocity at the release, m/s, (3,), world frame.
        omega_gripper: the gripper's angular velocity about the plane normal then, rad/s.
        t_settled: when the object comes to rest, s from the segment start.
        forcing: the :class:`jaxpivot.pivot.forcing.Forcing` table the action was solved on
            (segment clock; not written to files).
    """

    t_release: float
    d_hold: float
    braking: tuple[float, float]
    predicted_t: np.ndarray
    predicted_theta: np.ndarray
    hold_margin: float
    v_release: np.ndarray
    omega_gripper: float
    t_settled: float
    forcing: Any = None

    @property
    def phase(self) -> str:
        """Where the release falls in the stop: ``"before the braking"`` (``t_release`` before
        t_a: the fingers open while the arm is still speeding up), ``"during the braking"``
        (t_a <= t_release < t_b) or ``"at rest"`` (at t_b or later)."""
        t_a, t_b = self.braking
        if self.t_release < t_a:
            return "before the braking"
        return "during the braking" if self.t_release < t_b else "at rest"

    def summary(self) -> dict[str, Any]:
        return {
            "t_release": self.t_release, "d_hold": self.d_hold, "braking": list(self.braking),
            "hold_margin": self.hold_margin, "v_release": _plain(self.v_release),
            "omega_gripper": self.omega_gripper, "t_settled": self.t_settled,
            "predicted": {"t": _plain(self.predicted_t), "theta": _plain(self.predicted_theta)},
        }  # fmt: skip


@dataclasses.dataclass(frozen=True, eq=False)
class PivotEvent:
    """One pivot: the fingers open to ``d`` as the arm stops; the object swings to ``theta_f``.

    ``stop_model`` (a :class:`jaxpivot.task._context.StopModel` value) says how the stop starts
    the swing. With ``"braking"`` the arm comes to rest at ``q_stop`` and ``stop`` (a
    :class:`ReleaseStop`) holds the release; ``omega0`` and ``v_star`` then describe the
    release (the impulse-equivalent omega0 and the pivot velocity when the fingers open) and
    ``gripper_end_speed`` is 0.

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
        stop_model: ``"braking"``, ``"impulse"`` or ``"paper"``.
        stop: the :class:`ReleaseStop` (braking only), else None.
        t_rest: when the object comes to rest after the swing, s on the plan clock (>= the
            release; under the instantaneous models t_stop plus the swing's duration), or None
            for a hand-built event.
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
    stop_model: str = "paper"
    stop: ReleaseStop | None = None
    t_rest: float | None = None

    @property
    def speed(self) -> float:
        """|v*|, m/s."""
        return float(np.linalg.norm(self.v_star))

    @property
    def success_probability(self) -> float | None:
        """The action solver's estimate of P(|theta_f - theta_d| <= delta) under its noise
        model (Monte Carlo), or None where the solver made none (or a hand-built event)."""
        prob = getattr(self.action, "success_probability", None)
        return None if prob is None else float(prob)

    def summary(self) -> dict[str, Any]:
        out = {
            k: _plain(getattr(self, k))
            for k in (
                "theta0", "theta_d", "d", "omega0", "g_p", "alpha", "theta_f", "v_star",
                "cos_phi", "phi", "q_stop", "position", "t_stop", "segment", "r_perp",
                "gripper_end_speed", "t_rest",
            )
        }  # fmt: skip
        out["speed"] = self.speed
        out["stop_model"] = str(self.stop_model)
        if self.stop is not None:
            out.update(self.stop.summary())
        for k in ("theta0", "theta_d", "alpha", "theta_f", "phi"):
            out[k + "_deg"] = float(np.rad2deg(getattr(self, k)))
        if self.action is not None:
            out["action_method"] = getattr(self.action, "method", None)
            out["action_margin"] = _plain(getattr(self.action, "margin", None))
            out["action_success_probability"] = self.success_probability
        return out


@dataclasses.dataclass(frozen=True, eq=False)
class Segment:
    """One timed piece of the motion, carrying the object at a fixed angle.

    Attributes:
        trajectory: :class:`jaxpivot.timing.law.Trajectory` (starts at rest).
        object_angle: the object's angle in the gripper during this segment, rad.
        path: the geometric joint path it was timed on, rad, (N, n).
        ends_with_pivot: True when the segment ends with a pivot (under the stop model the arm
            brakes to rest and the fingers open on the way; else it stops at speed v*).
        t_start: time from the start of the plan, s.
        gripper_events: finger commands during the segment (:class:`GripperEvent`), in order.
    """

    trajectory: Any
    object_angle: float
    path: np.ndarray
    ends_with_pivot: bool
    t_start: float
    gripper_events: tuple[GripperEvent, ...] = ()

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
    status: str  # "used", "failed"
    reason: str = ""
    # kinds of the waypoints the path passes before this one, in order: Algorithm 1's retry
    # w ∪ P'_w (``waypoint_retry="union"``); empty when the waypoint was tried alone
    with_waypoints: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class StrategyAttempt:
    """One path the planner timed (or tried to), in order: what a user reads to see which
    branch of Algorithms 1 and 2 ran.

    Attributes:
        strategy: ``"direct"``, ``"waypoint"``, ``"split"``, ``"roll"`` (a rolled goal,
            :mod:`jaxpivot.task.roll`; the attempts inside it have a ``"roll +x deg: "`` base)
            or ``"pivot_pose"`` (a turned split pose, :mod:`jaxpivot.task.pivot_pose`).
        base: the path it ran on: ``"direct"``, ``"waypoint eq11"``, ``"waypoints eq11+up"``
            (the union of Algorithm 1's retry), ...
        seed: the planner seed of this try (a re-plan of sec. V-C has a new one).
        status: ``"used"``, ``"failed"`` or ``"timing_infeasible"`` (the path was fine, its
            trajectory broke the arm's limits: re-planned with a new seed while any are left);
            a roll also ``"not_better"`` (planned, but less likely to succeed).
        reason: why it failed ("" when used).
    """

    strategy: str
    base: str
    seed: int
    status: str
    reason: str = ""


@dataclasses.dataclass(frozen=True, eq=False)
class Plan:
    """An integrated plan (paper Algorithms 1 and 2).

    Attributes:
        scene: the scene name.
        strategy: ``"direct"``, ``"waypoint"``, ``"split"``, ``"roll"`` (a rolled goal,
            :mod:`jaxpivot.task.roll`; the attempts inside it have a ``"roll +x deg: "`` base)
            or ``"carry"`` (theta0 = theta_d: no pivot, the object is carried to the goal).
        segments: ordered :class:`Segment` s.
        pivots: :class:`PivotEvent` s (one per pivot, in order).
        waypoints: the waypoints tried (:class:`WaypointAttempt`).
        fallbacks: one sentence per fallback taken, in order.
        timings: seconds spent per stage of ``plan_task`` (``"action"``, ``"planning"``,
            ``"timing"``, ``"total"``: the whole call); :meth:`stage_times` adds ``"other"``.
        joint_names: names of the arm joints.
        params: the object parameters the plan was made with (the scene's, or the override
            given to ``plan_task``); what the outputs draw the swing with. ``None`` for a
            plan put together by hand.
        scene_data: the loaded :class:`jaxpivot.task.scene_records.Scene` the plan was made for (its
            file path, object and tolerance delta); ``None`` for a plan put together by hand.
            The outputs use it and never reload a scene by name.
        attempts: every path timed, in order (:class:`StrategyAttempt`).
        settings: the choices the plan was made with (``"strategy_order"``, ..., ``"stop_model"``)
            and ``"options"``: every option (``PlanOptions.to_dict``; ``.from_settings`` reads it).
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
    attempts: tuple[StrategyAttempt, ...] = ()
    settings: dict[str, Any] = dataclasses.field(default_factory=dict)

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
        """The plan's length on its clock, s: until the last segment ends or the object comes
        to rest after the last swing (``PivotEvent.t_rest``), whichever is later. Waits
        between segments (a swing settling, the fingers closing) are included."""
        ends = [s.t_start + s.duration for s in self.segments]
        ends += [p.t_rest for p in self.pivots if p.t_rest is not None]
        return float(max(ends, default=0.0))

    @property
    def pivot(self) -> PivotEvent:
        """The first pivot event."""
        return self.pivots[0]

    def stage_times(self) -> dict[str, float]:
        """``timings`` with ``"other"``: the part of ``"total"`` no stage counted (inverse
        kinematics of the ends, set-up, imports, the direction check), s; the stages and
        ``"other"`` add up to ``"total"``. Without a ``"total"`` (a hand-built plan) the
        timings as given."""
        out = {k: float(v) for k, v in self.timings.items()}
        if "total" in out:
            counted = sum(v for k, v in out.items() if k not in ("total", "other"))
            out["other"] = out["total"] - counted
        return out

    def stop_caption(self) -> str:
        """What the stops do, in words, from the plan's own times (plan clock, s): under the
        braking model per pivot where its release falls (:attr:`ReleaseStop.phase`), e.g.
        ``"fingers at d before the braking (release 0.272 s, braking 0.372-0.480 s)"``; under
        the instantaneous ones ``"the arm stops at v* at 0.480 s, the object swings"``;
        without a pivot (a ``"carry"`` plan) that nothing turns."""
        parts = []
        for p in self.pivots:
            if p.stop is None:
                parts.append(f"the arm stops at v* at {p.t_stop:.3f} s, the object swings")
                continue
            t0 = p.t_stop - p.stop.braking[1]  # the segment's start on the plan clock
            t_a, t_b = (t0 + t for t in p.stop.braking)
            parts.append(f"fingers at d {p.stop.phase} (release {t0 + p.stop.t_release:.3f} s, "
                         f"braking {t_a:.3f}-{t_b:.3f} s)")  # fmt: skip
        if parts:
            return "; ".join(parts)
        if self.scene_data is None:
            return "no pivot: the object is carried"
        return (f"no pivot: theta0 = theta_d = {np.rad2deg(self.scene_data.theta0):.2f} deg, "
                f"nothing turns; the object is carried")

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
        """A JSON-ready description of the plan. ``"scene_record"`` is the scene itself
        (:func:`jaxpivot.task.scene_json.scene_to_dict`: obstacles, object, ends, settings, as
        planned), what a plan folder is drawn with; ``"scene_file"`` only says where it was
        read from (the path as given)."""
        from jaxpivot.task.scene_json import scene_to_dict

        return {
            "scene": self.scene,
            "scene_file": None if self.scene_file is None else str(self.scene_file),
            "scene_record": None if self.scene_data is None else scene_to_dict(self.scene_data),
            "object_params": None if self.params is None else self.params.to_dict(),
            "strategy": self.strategy,
            "duration": self.duration,
            "joint_names": list(self.joint_names),
            "segments": [
                {
                    "t_start": s.t_start,
                    "t_end": s.t_start + s.duration,
                    "duration": s.duration,
                    "object_angle": s.object_angle,
                    "object_angle_deg": float(np.rad2deg(s.object_angle)),
                    "ends_with_pivot": s.ends_with_pivot,
                    "end_speed": float(s.trajectory.end_speed),
                    "n_samples": int(len(s.trajectory.t)),
                    "max_end_speed": float(s.trajectory.max_end_speed),
                    "gripper_events": [e.to_dict() for e in s.gripper_events],
                }
                for s in self.segments
            ],
            "pivots": [p.summary() for p in self.pivots],
            "waypoints": [dataclasses.asdict(w) for w in self.waypoints],
            "fallbacks": list(self.fallbacks),
            "attempts": [dataclasses.asdict(a) for a in self.attempts],
            "settings": dict(self.settings),
            "timings": self.stage_times(),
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
