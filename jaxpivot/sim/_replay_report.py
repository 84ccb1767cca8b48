"""What a MuJoCo replay reports: :class:`PivotReplay` per pivot and :class:`ReplayReport`.

The records of :func:`jaxpivot.sim.mujoco_replay.replay`'s outcome (rad, m, s from each
segment's start), their one-line summaries, and their files: ``replay.json`` (JSON-ready
figures, the degrees beside the radians, a thinned theta(t) trace that ``jaxpivot view`` draws)
and one figure per pivot.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.sim._replay_mc import MonteCarloReplay

__all__ = ["TRACE_EVERY", "PivotReplay", "ReplayReport"]

_deg = math.degrees
TRACE_EVERY = 5
"""replay.json keeps every 5th recorded sample of theta(t) (recorded every 1 ms)."""


@dataclasses.dataclass(frozen=True, eq=False)
class PivotReplay:
    """One pivot replayed in MuJoCo (rad, m, s from the segment start).

    Attributes:
        index, segment: the pivot's and its segment's number. stop_model: the plan's.
        theta0, theta_d: initial and desired angle. theta_f_predicted: jaxpivot's rest angle.
        theta_f: MuJoCo's rest angle. error: ``theta_f - theta_d``. prediction_error:
            ``theta_f - theta_f_predicted``. settled: the object came to rest in the replay.
        t_rest: when it did, s.
        torque_ratio: (n,) largest |motor torque demand| / effort limit per joint (the
            controller's, feedback included; above 1 the torque was clipped).
        reference_torque_ratio: (n,) the same for exact tracking of the reference.
        saturated: share of the steps with a clipped motor torque.
        tracking_error: largest |q_ref - q| until the reference is at rest, rad.
        slip: largest |theta - theta0| during the carry, before the release, rad.
        d, d_hold (None: carried locked), t_release, brake (the ramp length, s, or None).
        braking: the plan's braking interval (t_a, t_b), s, or None.
        t, theta: the replayed theta(t), (M,). predicted_t, predicted_theta: jaxpivot's.
        joint_names: the arm's joints. wall_time: s of computing. steps: MuJoCo steps.
        speed_t, speed_ref, speed: (K,) times (s), the pivot point's speed on the plan's
            reference and executed in MuJoCo (m/s), every 5 ms while the arm was simulated.
    """

    index: int
    segment: int
    stop_model: str
    theta0: float
    theta_d: float
    theta_f_predicted: float
    theta_f: float
    error: float
    prediction_error: float
    settled: bool
    t_rest: float
    torque_ratio: np.ndarray
    reference_torque_ratio: np.ndarray
    saturated: float
    tracking_error: float
    slip: float
    d: float
    d_hold: float | None
    t_release: float
    brake: float | None
    braking: tuple[float, float] | None
    t: np.ndarray
    theta: np.ndarray
    predicted_t: np.ndarray
    predicted_theta: np.ndarray
    joint_names: tuple[str, ...]
    wall_time: float
    steps: int
    speed_t: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    speed_ref: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    speed: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    @property
    def torque_ok(self) -> bool:
        """True when no motor torque demand exceeded its effort limit."""
        return bool(np.all(self.torque_ratio <= 1.0))

    def worst_joint(self) -> tuple[str, float]:
        """(joint name, ratio) of the largest torque demand over its limit."""
        j = int(np.argmax(self.torque_ratio))
        return self.joint_names[j], float(self.torque_ratio[j])

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures (radians and their ``_deg`` twins) and the replayed θ(t) as
        ``trace`` {t (s from the segment start), theta (rad)}, every ``TRACE_EVERY``-th
        sample and the last (what ``jaxpivot view`` draws)."""
        out = {k: _plain(getattr(self, k)) for k in (
            "index", "segment", "stop_model", "theta0", "theta_d", "theta_f_predicted",
            "theta_f", "error", "prediction_error", "settled", "t_rest", "torque_ratio",
            "reference_torque_ratio", "saturated", "tracking_error", "slip", "d", "d_hold",
            "t_release", "brake", "braking", "wall_time", "steps")}  # fmt: skip
        for k in ("theta0", "theta_d", "theta_f_predicted", "theta_f", "error",
                  "prediction_error", "slip"):  # fmt: skip
            out[k + "_deg"] = _deg(getattr(self, k))
        out["torque_ok"] = self.torque_ok
        out["joint_names"] = list(self.joint_names)
        keep = np.unique(np.r_[np.arange(0, len(self.t), TRACE_EVERY), len(self.t) - 1])
        out["trace"] = {"t": _plain(self.t[keep]), "theta": _plain(self.theta[keep])}
        return out

    def line(self, delta: float) -> str:
        """One line: the replayed rest angle beside the plan's prediction, torque, slip."""
        joint, ratio = self.worst_joint()
        stop = "planned stop" if self.brake is None else f"{self.brake * 1e3:g} ms braking ramp"
        ok = "within" if abs(self.error) <= delta else "OUTSIDE"
        return (f"pivot {self.index} in MuJoCo ({stop}): rest {_deg(self.theta_f):+.2f} deg, "
                f"{ok} +-{_deg(delta):.2f} of theta_d {_deg(self.theta_d):+.2f} (error "
                f"{_deg(self.error):+.2f}); jaxpivot predicted {_deg(self.theta_f_predicted):+.2f}"
                f" (off by {_deg(self.prediction_error):+.2f}); torque {ratio:.2f}x limit at "
                f"{joint} (reference {float(np.max(self.reference_torque_ratio)):.2f}x); "
                f"tracking {self.tracking_error:.1e} rad; carry slip {_deg(self.slip):.3f} deg"
                + ("" if self.settled else "; NOT settled"))  # fmt: skip


@dataclasses.dataclass(frozen=True, eq=False)
class ReplayReport:
    """What :func:`replay` returns: per pivot a :class:`PivotReplay`, the Monte Carlo (or None).

    Attributes: scene, source (the plan folder or None), delta (rad), dt (s), pivots,
    monte_carlo, notes (sentences on what the replay assumed), wall_time (s), brake_ms.
    """

    scene: str
    source: Path | None
    delta: float
    dt: float
    pivots: tuple[PivotReplay, ...]
    monte_carlo: MonteCarloReplay | None
    notes: tuple[str, ...]
    wall_time: float
    controller: str = "computed torque"

    @property
    def max_effort_ratio(self) -> float:
        """Largest |motor torque demand| / effort limit over the pivots and joints (the
        applied torque is clipped at 1)."""
        return max(float(np.max(p.torque_ratio)) for p in self.pivots)

    def lines(self) -> list[str]:
        """One line per pivot beside the plan's prediction (and one for the Monte Carlo)."""
        out = [f"{self.scene}: arm under {self.controller}; largest motor torque demand "
               f"{self.max_effort_ratio:.2f}x its effort limit (applied torques clipped at 1x)"]
        out += [f"{self.scene}: {p.line(self.delta)}" for p in self.pivots]
        if self.monte_carlo is not None:
            out.append(f"{self.scene}: {self.monte_carlo.line(self.delta)}")
        return out

    def summary(self) -> dict[str, Any]:
        """JSON-ready report (what ``replay.json`` holds)."""
        return {
            "scene": self.scene, "source": None if self.source is None else str(self.source),
            "engine": _engine(), "controller": self.controller,
            "max_effort_ratio": self.max_effort_ratio, "dt": self.dt, "delta": self.delta,
            "delta_deg": _deg(self.delta), "notes": list(self.notes),
            "pivots": [p.summary() for p in self.pivots],
            "monte_carlo": None if self.monte_carlo is None else self.monte_carlo.summary(),
            "wall_time": self.wall_time,
        }  # fmt: skip

    def write(self, out) -> list[Path]:
        """Write ``replay.json`` and ``replay_pivot<k>.png`` into folder ``out``; the paths."""
        import json

        from jaxpivot.sim._replay_plot import plot_pivot

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / "replay.json"]
        paths[0].write_text(json.dumps(_clean(self.summary()), indent=2, allow_nan=False))
        for p in self.pivots:
            path = out / f"replay_pivot{p.index}.png"
            plot_pivot(p, self.delta, self.scene, self.controller).savefig(path, dpi=110)
            paths.append(path)
        return paths


def _engine() -> str:
    from jaxpivot.sim.mujoco_model import mujoco_module

    return (f"mujoco {mujoco_module().__version__} (RK4, the arm's controller (see "
            f"'controller') with effort clipping; Monte Carlo: see monte_carlo.engine)")


def _plain(v):
    if v is None or isinstance(v, str):
        return v
    if isinstance(v, np.ndarray | tuple):
        return np.asarray(v, float).tolist()
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    return float(v)


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
