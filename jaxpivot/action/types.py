"""The records and input checks shared by every action method: :class:`Action`, :class:`Actions`,
the candidate finger distances and the omega0 grid (SI units, angles in rad)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from jaxpivot.errors import InfeasibleActionError, InvalidInputError, NotHeldError
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams

SWING_OPTS = (("rtol", 1e-6), ("atol", 1e-8), ("max_steps", 4000))


@dataclasses.dataclass(frozen=True)
class Action:
    """One pivoting action and what the model predicts for it (SI units, angles in rad).

    ``omega0`` is signed (towards theta_d); ``interval`` = (lo, hi) is the success interval of
    omega0 around it (rad/s, lo <= hi); ``margin`` = distance from omega0 to its nearer end.
    Infeasible: ``feasible`` False, the action giving the nearest ``theta_f`` and a ``reason``.
    """

    d: float
    omega0: float
    theta_f: float
    feasible: bool
    margin: float
    method: str
    theta0: float
    theta_d: float
    delta: float
    interval: tuple[float, float] = (math.nan, math.nan)
    reason: str = ""
    success_probability: float | None = None
    episodes: int | None = None
    rollouts: int | None = None
    info: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def error(self) -> float:
        """theta_f - theta_d, rad."""
        return self.theta_f - self.theta_d

    def raise_if_infeasible(self) -> Action:
        """Return self, or raise :class:`InfeasibleActionError` with the reason."""
        if not self.feasible:
            raise InfeasibleActionError(self.reason or "no action reaches theta_d within delta")
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (floats, lists), for JSON."""
        out = dataclasses.asdict(self)
        out["interval"] = list(self.interval)
        out["error"] = self.error
        return out


@dataclasses.dataclass(frozen=True)
class Actions:
    """Actions for many tasks: every field is an array of the tasks' broadcast shape ``S``.

    ``status``: 0 feasible, 1 infeasible, 2 invalid task (NaN input). ``success_probability``
    is present for ``robust`` only. ``action(i)`` gives task ``i`` (flat index) as an Action.
    """

    d: np.ndarray  # S, m
    omega0: np.ndarray  # S, rad/s (signed)
    theta_f: np.ndarray  # S, rad (predicted)
    feasible: np.ndarray  # S, bool
    margin: np.ndarray  # S, rad/s
    interval_lo: np.ndarray  # S, rad/s
    interval_hi: np.ndarray  # S, rad/s
    status: np.ndarray  # S, int
    theta0: np.ndarray  # S, rad
    theta_d: np.ndarray  # S, rad
    method: str
    delta: float
    success_probability: np.ndarray | None = None  # S

    @property
    def shape(self) -> tuple[int, ...]:
        return self.d.shape

    def action(self, i: int) -> Action:
        """Task ``i`` (index into the flattened arrays) as an :class:`Action`."""
        f = lambda x: x.reshape(-1)[i].item()  # noqa: E731
        p = None if self.success_probability is None else f(self.success_probability)
        reason = (
            "" if f(self.feasible) else ("invalid input" if f(self.status) == 2 else "infeasible")
        )
        return Action(
            d=f(self.d),
            omega0=f(self.omega0),
            theta_f=f(self.theta_f),
            feasible=f(self.feasible),
            margin=f(self.margin),
            method=self.method,
            theta0=f(self.theta0),
            theta_d=f(self.theta_d),
            delta=self.delta,
            interval=(f(self.interval_lo), f(self.interval_hi)),
            reason=reason,
            success_probability=p,
        )


# ---------------------------------------------------------------------------------------------
# validation


def _real(name, value):
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a real number or array, got {value!r}") from exc


def finger_distances(params: ObjectParams, d_set=None, d_range=None, n_d: int = 9) -> np.ndarray:
    """The candidate finger distances (m), checked: finite, >= 0 and < d0.

    ``d_set``: any sequence (default the paper's five); ``d_range=(lo, hi)``: a continuous range,
    searched at ``n_d`` evenly spaced values.
    """
    if d_range is not None:
        lo, hi = (float(v) for v in _real("d_range", d_range).reshape(-1)[:2])
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi) or n_d < 1:
            raise InvalidInputError(f"d_range must be finite with 0 <= lo <= hi, got {d_range!r}")
        d = np.linspace(lo, hi, int(n_d))
    else:
        d = _real("d_set", PAPER_FINGER_DISTANCES if d_set is None else d_set).reshape(-1)
    if d.size == 0 or not np.all(np.isfinite(d)):
        raise InvalidInputError(f"d_set must be non-empty and finite (m), got {d!r}")
    if np.any(d < 0):
        raise InvalidInputError(f"finger distances must be >= 0 m, got {d!r}")
    d0 = np.min(np.asarray(params.d0, float))
    if np.any(d >= d0):
        raise NotHeldError(
            f"finger distances {d[d >= d0]!r} m are not below d0={d0:g} m: the object would not "
            f"be held; allowed 0 <= d < {d0:g} m"
        )
    return d


def check_options(omega_max, delta):
    """Validate omega_max (rad/s) and delta (rad): finite and > 0."""
    for name, v, unit in (("omega_max", omega_max, "rad/s"), ("delta", delta, "rad")):
        v = float(_real(name, v))
        if not (math.isfinite(v) and v > 0):
            raise InvalidInputError(f"{name} must be finite and > 0 {unit}, got {v!r}")


def check_task(theta0, theta_d, g_p, alpha):
    """Single task: every value must be a finite scalar."""
    for name, v in dict(theta0=theta0, theta_d=theta_d, g_p=g_p, alpha=alpha).items():
        a = _real(name, v)
        if a.ndim != 0:
            raise InvalidInputError(
                f"{name} must be a scalar here (use solve_actions), got {a.shape}"
            )
        if not np.isfinite(a):
            raise InvalidInputError(f"{name} must be finite, got {float(a)!r}")


def omega_grid(omega_max: float, step: float) -> np.ndarray:
    """Magnitudes 0..omega_max (rad/s) with spacing at most ``step``."""
    if not (math.isfinite(step) and step > 0):
        raise InvalidInputError(f"grid step must be finite and > 0 rad/s, got {step!r}")
    n = int(math.ceil(omega_max / step - 1e-9)) + 1
    return np.linspace(0.0, float(omega_max), max(n, 2))
