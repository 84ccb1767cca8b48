"""The records and input checks shared by every action method: :class:`Action`, :class:`Actions`,
:class:`ActionStatus`, the search records :class:`PerDistance` and :class:`Choice`, the candidate
finger distances and the omega0 grid (SI units, angles in rad)."""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, NamedTuple

import numpy as np

import jaxpivot._checks as _checks
from jaxpivot.action.budgets import MAX_D
from jaxpivot.errors import InfeasibleActionError, InvalidInputError, NotHeldError
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams

SWING_OPTS = (("rtol", 1e-6), ("atol", 1e-8), ("max_steps", 4000))


class ActionStatus(enum.IntEnum):
    """Outcome of one task's action search; the integer is what :attr:`Actions.status` holds.

    ``FEASIBLE`` (0): the action lands within delta of theta_d. ``INFEASIBLE`` (1): no allowed
    action does; the action is the nearest one found. ``INVALID_INPUT`` (2): the task's inputs
    were not valid (NaN or infinite, or ``g_p < 0``); the action means nothing.
    """

    FEASIBLE = 0
    INFEASIBLE = 1
    INVALID_INPUT = 2

    @property
    def reason(self) -> str:
        """The short reason an :class:`Action` taken from a batch carries ("" when feasible)."""
        return {0: "", 1: "infeasible", 2: "invalid input"}[int(self)]


class PerDistance(NamedTuple):
    """A search's best action for every task and finger distance: arrays (T, D) unless noted.

    Velocities are magnitudes (rad/s, the signed omega0 is ``s * omega`` with ``s = sign(theta_d
    - theta0)``); ``e = s (theta_f - theta_d)`` is the oriented error (rad). ``lo``/``hi``: the
    success interval of omega around ``omega``; ``margin = min(omega - lo, hi - omega)``;
    ``ok``: a success exists at this d; ``hit``: refine's Newton hit is used (else the coarse
    grid's widest run); ``iters``: Newton iterations of the hit (int); ``grid_e``: the oriented
    errors on the grid, (T, D, W).
    """

    omega: Any
    e: Any
    lo: Any
    hi: Any
    margin: Any
    ok: Any
    hit: Any
    iters: Any
    grid_e: Any


class Choice(NamedTuple):
    """The chosen action of every task, arrays (T,) in the units of :class:`PerDistance`.

    ``index`` into the finger distances; ``ok``: feasible. Infeasible tasks hold the nearest
    action seen and margin 0. ``hit`` and ``iters`` are None for Q-learning.
    """

    index: Any
    omega: Any
    e: Any
    margin: Any
    lo: Any
    hi: Any
    ok: Any
    hit: Any = None
    iters: Any = None


@dataclasses.dataclass(frozen=True)
class Action:
    """One pivoting action and what the model predicts for it (SI units, angles in rad).

    ``omega0`` is signed (towards theta_d); ``interval`` = (lo, hi) is the success interval of
    omega0 around it (rad/s, lo <= hi); ``margin`` = distance from omega0 to its nearer end.
    Infeasible: ``feasible`` False, the action giving the nearest ``theta_f`` and a ``reason``.
    ``method`` is the name of the method that chose it ("refine", "grid", "robust",
    "qlearning"; see :mod:`jaxpivot.action.methods`).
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

    ``status``: the :class:`ActionStatus` codes (0 feasible, 1 infeasible, 2 invalid input:
    NaN or infinite values, or ``g_p < 0``). ``success_probability``
    is present for ``robust`` only. ``action(i)`` gives task ``i`` (flat index) as an Action.
    """

    d: np.ndarray  # S, m
    omega0: np.ndarray  # S, rad/s (signed)
    theta_f: np.ndarray  # S, rad (predicted)
    feasible: np.ndarray  # S, bool
    margin: np.ndarray  # S, rad/s
    interval_lo: np.ndarray  # S, rad/s
    interval_hi: np.ndarray  # S, rad/s
    status: np.ndarray  # S, int: ActionStatus codes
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
        reason = ActionStatus(f(self.status)).reason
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
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
            raise InvalidInputError(f"d_range must be finite with 0 <= lo <= hi, got {d_range!r}")
        d = np.linspace(lo, hi, _checks.integer("n_d (finger distances searched in d_range)",
                                                n_d, 1, MAX_D))  # fmt: skip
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
    """Single task: every value must be a finite scalar (rad, g_p in m/s^2 and >= 0)."""
    for name, v in dict(theta0=theta0, theta_d=theta_d, g_p=g_p, alpha=alpha).items():
        a = _real(name, v)
        if a.ndim != 0:
            raise InvalidInputError(
                f"{name} must be a scalar here (use solve_actions), got {a.shape}"
            )
        if not np.isfinite(a):
            raise InvalidInputError(f"{name} must be finite, got {float(a)!r}")
    if float(g_p) < 0:
        raise InvalidInputError(
            f"g_p (in-plane gravity magnitude) must be >= 0 m/s^2, got {float(g_p)!r}"
        )


def valid_tasks(theta0, theta_d, g_p, alpha, shape) -> np.ndarray:
    """Batch: which tasks (bool, ``shape``) are valid: all values finite and ``g_p >= 0``."""
    arrays = [np.broadcast_to(np.asarray(a, float), shape) for a in (theta0, theta_d, g_p, alpha)]
    with np.errstate(invalid="ignore"):
        return np.all([np.isfinite(a) for a in arrays], axis=0) & (arrays[2] >= 0)


def omega_grid(omega_max: float, step: float, *, multiple: int = 1) -> np.ndarray:
    """Magnitudes 0..omega_max (rad/s) with spacing at most ``step``: evenly spaced, their
    count the least that keeps the spacing, rounded up to a multiple of ``multiple``.

    ``multiple`` > 1 trades a few more grid points for fewer compiled kernels: a kernel is
    compiled per grid length, and ``omega_max`` (the arm's reach) differs from task to task
    (:data:`COARSE_MULTIPLE`, refine's coarse grid)."""
    if not (math.isfinite(step) and step > 0):
        raise InvalidInputError(f"grid step must be finite and > 0 rad/s, got {step!r}")
    n = max(int(math.ceil(omega_max / step - 1e-9)) + 1, 2)
    return np.linspace(0.0, float(omega_max), -(-n // multiple) * multiple)


COARSE_MULTIPLE = 8
"""Refine's coarse grid has a multiple of this many points: the planner's tasks, each with
its own reach ``omega_max``, then share one or two compiled searches (3-15 points at the
default 1.5 rad/s gave 7 kernels of ~6 s compilation each on the paper's three scenes)."""
