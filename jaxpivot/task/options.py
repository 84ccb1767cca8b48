"""The planner's options as records: ``plan_task(scene, options=PlanOptions(...))``.

* :class:`StrategyOptions`: Algorithm 1's choices (order, waypoints, split, re-plans, the
  accepted directions, the goal's roll).
* :class:`ActionOptions`: how the pivoting action (the release, under the braking stop model)
  is chosen: the solver, the finger distances, the timing family, the robust choice's
  :class:`~jaxpivot.action.noise.NoiseModel`, the solver's budgets.
* :class:`TimingOptions`: the timing law's grid and limits (:func:`jaxpivot.timing.law.time_path`).
* :class:`PlanOptions`: the three, the stop model and compiling ahead.

Every record is frozen and checked when built: a bad value raises InvalidInputError naming the
field, the value and what is allowed. Choices are held as enums (their string values are
accepted). The defaults live here and nowhere else: ``plan_task``'s keywords left out take
them. ``None`` in a field means "the scene's" (or the solver's) value. ``to_dict`` gives the
JSON-ready form ``Plan.settings["options"]`` holds (SI and rad; a unit in a key's name where
it is not obvious), ``from_dict`` reads it back (:mod:`jaxpivot.task._option_record`, what the
records share). Angles in rad, lengths in m.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxpivot._checks import MAX_DRAWS
from jaxpivot.action.budgets import MAX_CANDIDATES, MAX_D, MAX_TIMES
from jaxpivot.action.noise import NoiseModel
from jaxpivot.errors import InvalidInputError
from jaxpivot.task._context import StopModel
from jaxpivot.task._option_record import OptionRecord, _set, _unit
from jaxpivot.task._values import (
    extra_keywords,
    fail,
    flag,
    integer,
    pair,
    positives,
    real,
)
from jaxpivot.task.choices import (
    MAX_REPLANS,
    FingerDistances,
    SplitRule,
    StrategyOrder,
    WaypointRetry,
    parse_choice,
)
from jaxpivot.task.flick import FLICK_ANGLES
from jaxpivot.task.runup import MAX_RUN_UP, check_run_ups
from jaxpivot.timing.law import MAX_GRID
from jaxpivot.timing.release_family import (
    DEFAULT_BRAKES,
    DEFAULT_SHARES,
    check_brakes,
    check_shares,
)

__all__ = ["ActionOptions", "PlanOptions", "StrategyOptions", "TimingOptions"]

TORQUE_RESERVE = 0.95  # share of the effort limits the timing law may use by default
# the weight of a miss that stops short of theta_d in the release's robust choice when the
# release may undershoot (the full strategy's view; ``ActionOptions.short_weight`` None): about
# the share of such misses the corrective re-pivot lands (0.96-0.98 measured on exp1 and exp2).
SHORT_WEIGHT = 0.9
# time_path keywords TimingOptions passes through ``extra`` (the solver's own settings)
TIME_PATH_EXTRA = ("vel_limits", "acc_limits", "tol", "safety", "solver", "dt", "dense_factor",
                   "refine", "accuracy", "brake_share")  # fmt: skip


# ---------------------------------------------------------------------------------------------
# the records


@dataclasses.dataclass(frozen=True)
class StrategyOptions(OptionRecord):
    """Algorithm 1's choices (:mod:`jaxpivot.task.choices`, :mod:`jaxpivot.task.strategies`).

    Attributes:
        strategy_order: :class:`~jaxpivot.task.choices.StrategyOrder` (ours: direct,
            waypoints, split; paper: each path split before the next waypoint).
        waypoint_retry: :class:`~jaxpivot.task.choices.WaypointRetry` (the second waypoint
            alone, or with the first).
        split_rule: :class:`~jaxpivot.task.choices.SplitRule` (likeliest success, or eq. 12).
        replans: re-plans (new seed) of a path whose trajectory breaks the arm's limits before
            the next strategy (sec. V-C), 0 to MAX_REPLANS.
        allow_waypoints, allow_split: the fallbacks (off for experiments).
        h: waypoint distance from P_f, m > 0 (None: the scene's, paper 0.3).
        cos_phi_range: accepted |cos phi| range (lo, hi), 0 <= lo < hi <= 1 (None: the
            scene's, paper (0.5, 1)).
        roll_tolerance: how far the gripper may roll about its approach axis at the goal, rad
            in [0, pi/2] (None: the scene's ``roll_tolerance_deg``; 0: no roll strategy).
    """

    strategy_order: StrategyOrder = StrategyOrder.OURS
    waypoint_retry: WaypointRetry = WaypointRetry.ALONE
    split_rule: SplitRule = SplitRule.SUCCESS
    replans: int = 2
    allow_waypoints: bool = True
    allow_split: bool = True
    h: float | None = dataclasses.field(default=None, metadata=_unit("m"))
    cos_phi_range: tuple[float, float] | None = None
    roll_tolerance: float | None = dataclasses.field(default=None, metadata=_unit("rad"))

    def __post_init__(self) -> None:
        p = "StrategyOptions."
        for name, kind in (("strategy_order", StrategyOrder), ("waypoint_retry", WaypointRetry),
                           ("split_rule", SplitRule)):  # fmt: skip
            _set(self, name, parse_choice(kind, getattr(self, name), p + name))
        _set(self, "replans", integer(p + "replans", self.replans, 0, MAX_REPLANS))
        for name in ("allow_waypoints", "allow_split"):
            _set(self, name, flag(p + name, getattr(self, name)))
        _set(self, "h", real(p + "h", self.h, 0.0, math.inf, open_lo=True, none=True, unit="m"))
        _set(self, "cos_phi_range", pair(p + "cos_phi_range", self.cos_phi_range,
                                          lambda lo, hi: 0.0 <= lo < hi <= 1.0,
                                          "(lo, hi) with 0 <= lo < hi <= 1"))  # fmt: skip
        _set(self, "roll_tolerance", real(p + "roll_tolerance", self.roll_tolerance, 0.0,
                                          math.pi / 2, none=True, unit="rad",
                                          span="[0, pi/2]"))  # fmt: skip


# the release solver's budgets and their ranges (:func:`jaxpivot.action.release.solve_release`)
_RELEASE_BUDGETS = {"n_samples": (1, MAX_DRAWS), "n_times": (2, MAX_TIMES),
                    "n_candidates": (1, MAX_CANDIDATES), "n_d": (2, MAX_D)}


@dataclasses.dataclass(frozen=True)
class ActionOptions(OptionRecord):
    """How the pivoting action is chosen (under the braking stop model the release,
    :func:`jaxpivot.action.release.solve_release`; otherwise
    :func:`jaxpivot.action.solve.solve_action`).

    Attributes:
        method: the action solver's name, ``"robust"``, ``"refine"``, ``"grid"`` or
            ``"qlearning"`` (None: the scene's ``action_method``, normally robust).
        finger_distances: :class:`~jaxpivot.task.choices.FingerDistances` (None: the scene's;
            if it names none, continuous where the robot file gives ``gripper.d_range``).
        undershoot: rad in [0, pi/2], braking stop model only: the release may aim up to this
            far short of theta_d (a first shot for the full strategy); 0 = off.
        short_weight: in [0, 1], the weight of a miss short of theta_d in the robust choice
            (None: 0, or SHORT_WEIGHT when ``undershoot`` > 0).
        speed_shares: the release's timing family, cruise caps as shares of the time optimum's
            peak speed, each in (0, 1] (1 first; ``(1.0,)``: the optimum alone).
        brake_shares: each cruise's braking as shares of the limits' room, each in (0, 1]
            (default ``(1.0,)``: time-optimal braking only; gentler ones measured lower).
        run_up: back-off lengths, m, each in (0, 0.5], of the longer run-ups tried where the
            likeliest release wants the time optimum's full speed (default none,
            :mod:`jaxpivot.task.runup`).
        noise: the robust choice's :class:`~jaxpivot.action.noise.NoiseModel` (None: the
            paper's; the instantaneous stop models fold the direction error into it per stop).
        n_samples, n_times, n_candidates, n_d: the solver's budgets (None: the solver's):
            Monte Carlo draws, integer in [1, 1e6]; release times, [2, 4096]; candidates
            estimated, [1, 256]; finger distances, [2, 1000].
        max_loose: in [0, 1], the release's chance constraint on loosened grips (None: 0).
        d_range: (tightest, widest) finger distances, m, 0 < lo < hi (None: the robot's,
            with continuous finger distances).
        d_set: the finger distances of the paper's choice, m, each > 0 and below the object's
            d0 (None: the scene's ``d_set``); it replaces the scene's (``Plan.scene_data``).
        omega_max: the largest initial angular velocity of the instantaneous stop models'
            action, rad/s > 0 (None: the scene's ``omega_max``); it replaces the scene's.
        extra: other keywords for the solver, passed through as given (a method's own options,
            or a release option this record does not name).
        flick_angles: back-off angles, rad, each in (0, pi], of the flicks tried
            (:mod:`jaxpivot.task.flick`: one joint swung back and forth at the stop pose, the
            release in its braking) in place of the path's own release where likelier, and
            beside every re-pivot's lines (default ``FLICK_ANGLES`` = (0.5,); empty: none;
            exp1's single shot 48.9 % -> 90.0 %, benchmarks/RESULTS.md).
    """

    method: str | None = None
    finger_distances: FingerDistances | None = None
    undershoot: float = dataclasses.field(default=0.0, metadata=_unit("rad"))
    short_weight: float | None = None
    speed_shares: tuple[float, ...] = DEFAULT_SHARES
    brake_shares: tuple[float, ...] = DEFAULT_BRAKES
    run_up: tuple[float, ...] = dataclasses.field(default=(), metadata=_unit("m"))
    noise: NoiseModel | None = None
    n_samples: int | None = None
    n_times: int | None = None
    n_candidates: int | None = None
    n_d: int | None = None
    max_loose: float | None = None
    d_range: tuple[float, float] | None = dataclasses.field(default=None, metadata=_unit("m"))
    d_set: tuple[float, ...] | None = dataclasses.field(default=None, metadata=_unit("m"))
    omega_max: float | None = dataclasses.field(default=None, metadata=_unit("rad_per_s"))
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    flick_angles: tuple[float, ...] = dataclasses.field(default=FLICK_ANGLES,
                                                        metadata=_unit("rad"))

    def __post_init__(self) -> None:
        from jaxpivot.action.methods import METHODS

        p = "ActionOptions."
        if self.method is not None and self.method not in METHODS:
            fail(p + "method", self.method, f"one of {list(METHODS)} or None (the scene's)")
        if self.finger_distances is not None:
            _set(self, "finger_distances", parse_choice(FingerDistances, self.finger_distances,
                                                        p + "finger_distances"))  # fmt: skip
        _set(self, "undershoot", real(p + "undershoot", self.undershoot, 0.0, math.pi / 2,
                                      unit="rad", span="[0, pi/2]"))  # fmt: skip
        for name in ("short_weight", "max_loose"):
            _set(self, name, real(p + name, getattr(self, name), 0.0, 1.0, none=True))
        try:
            _set(self, "speed_shares", check_shares(self.speed_shares))
        except InvalidInputError:
            fail(p + "speed_shares", self.speed_shares, "numbers in (0, 1] (shares of the "
                  "time optimum's peak speed)")  # fmt: skip
        try:
            _set(self, "brake_shares", check_brakes(self.brake_shares))
        except InvalidInputError:
            fail(p + "brake_shares", self.brake_shares, "numbers in (0, 1] (shares of the "
                 "limits' room the braking uses)")  # fmt: skip
        try:
            _set(self, "run_up", check_run_ups(self.run_up))
        except InvalidInputError:
            fail(p + "run_up", self.run_up, f"back-off lengths in (0, {MAX_RUN_UP:g}] m")
        angles = self.flick_angles
        try:
            angles = tuple(float(a) for a in angles)
        except (TypeError, ValueError):
            angles = None
        if angles is None or not all(0.0 < a <= math.pi for a in angles):
            fail(p + "flick_angles", self.flick_angles, "back-off angles in (0, pi] rad")
        _set(self, "flick_angles", angles)
        if self.noise is not None and not isinstance(self.noise, NoiseModel):
            fail(p + "noise", self.noise, "a NoiseModel or None (the paper's)")
        for name, (lo, hi) in _RELEASE_BUDGETS.items():
            _set(self, name, integer(p + name, getattr(self, name), lo, hi, none=True))
        _set(self, "d_range", pair(p + "d_range", self.d_range,
                                    lambda lo, hi: 0.0 < lo < hi < math.inf,
                                    "(lo, hi) m with 0 < lo < hi"))  # fmt: skip
        _set(self, "d_set", positives(p + "d_set", self.d_set, "m"))
        _set(self, "omega_max", real(p + "omega_max", self.omega_max, 0.0, math.inf,
                                     open_lo=True, none=True, unit="rad/s"))  # fmt: skip
        typed = tuple(f.name for f in dataclasses.fields(self) if f.name != "extra")
        _set(self, "extra", extra_keywords(p + "extra", self.extra, None, typed))

    def solver_keywords(self) -> dict[str, Any]:
        """The solver's keywords these options set (the ``action_options`` of before):
        the fields given (not None), ``speed_shares``, ``brake_shares`` and ``run_up`` (taken
        off by the planner), and with an
        undershoot the aim and its score's ``short_weight``."""
        kw: dict[str, Any] = {
            "speed_shares": self.speed_shares,
            "brake_shares": self.brake_shares,
            "run_up": self.run_up,
            "flick_angles": self.flick_angles,
        }
        for name in ("noise", *_RELEASE_BUDGETS, "max_loose", "d_range", "short_weight"):
            if getattr(self, name) is not None:
                kw[name] = getattr(self, name)
        if self.undershoot > 0:
            kw["undershoot"] = self.undershoot
            kw.setdefault("short_weight", SHORT_WEIGHT)
        return {**kw, **self.extra}

    @classmethod
    def _read(cls, name: str, value):
        if name == "noise" and isinstance(value, Mapping):
            return NoiseModel(**value)
        return super()._read(name, value)


@dataclasses.dataclass(frozen=True)
class TimingOptions(OptionRecord):
    """The timing law's grid and limits (:func:`jaxpivot.timing.law.time_path`).

    Attributes:
        n_grid: the timing-law grid size, an integer in [3, 20000].
        torque_reserve: the share of the robot file's effort limits the motor torques may use,
            in (0, 1] (None: no torque limit; the default leaves the tracking controller and
            the object's own load a reserve).
        torque_limits: N m, one per joint (or one for all), each > 0: the torque limits
            themselves, instead of ``torque_reserve``.
        gripper_speed_limit: the gripper's speed bound, m/s > 0 (None: off).
        extra: other ``time_path`` keywords (TIME_PATH_EXTRA: per-joint velocity and
            acceleration overrides, the solver's tolerances), passed through as given.
    """

    n_grid: int = 300
    torque_reserve: float | None = TORQUE_RESERVE
    torque_limits: tuple[float, ...] | None = dataclasses.field(default=None, metadata=_unit("nm"))
    gripper_speed_limit: float | None = dataclasses.field(default=None, metadata=_unit("mps"))
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        p = "TimingOptions."
        _set(self, "n_grid", integer(p + "n_grid", self.n_grid, 3, MAX_GRID))
        _set(self, "torque_reserve", real(p + "torque_reserve", self.torque_reserve, 0.0, 1.0,
                                           open_lo=True, none=True))  # fmt: skip
        _set(
            self,
            "torque_limits",
            positives(
                p + "torque_limits", self.torque_limits, "N m (one per joint, or one for all)"
            ),
        )
        _set(self, "gripper_speed_limit", real(p + "gripper_speed_limit",
                                                self.gripper_speed_limit, 0.0, math.inf,
                                                open_lo=True, none=True, unit="m/s"))  # fmt: skip
        typed = ("n_grid", "torque_reserve", "torque_limits", "gripper_speed_limit")
        _set(self, "extra", extra_keywords(p + "extra", self.extra, TIME_PATH_EXTRA, typed))

    def law_keywords(self, effort_limits) -> dict[str, Any]:
        """``time_path``'s keywords (``n_grid`` apart) for a robot with ``effort_limits``
        (N m, (n,))."""
        if self.torque_limits is not None:
            tau = self.torque_limits
            torque = tau[0] if len(tau) == 1 else np.asarray(tau, float)
        elif self.torque_reserve is None:
            torque = None
        else:
            torque = self.torque_reserve * np.asarray(effort_limits, float)
        kw = {"torque_limits": torque, **self.extra}
        if self.gripper_speed_limit is not None:
            kw["gripper_speed_limit"] = self.gripper_speed_limit
        return kw


@dataclasses.dataclass(frozen=True)
class PlanOptions(OptionRecord):
    """Every option of :func:`jaxpivot.task.algorithm1.plan_task`, in one record.

    Attributes:
        strategy: :class:`StrategyOptions`; action: :class:`ActionOptions`;
        timing: :class:`TimingOptions`.
        stop_model: :class:`~jaxpivot.task._context.StopModel` (braking: the arm brakes to
            rest and the fingers open on the way; impulse, paper: an instantaneous stop).
        compile_ahead: under the braking stop model, compile its kernels on background
            threads while the paths are planned (the results do not change).

    Example:
        >>> PlanOptions(action=ActionOptions(speed_shares=(1.0,))).action.speed_shares
        (1.0,)
    """

    strategy: StrategyOptions = dataclasses.field(default_factory=StrategyOptions)
    action: ActionOptions = dataclasses.field(default_factory=ActionOptions)
    timing: TimingOptions = dataclasses.field(default_factory=TimingOptions)
    stop_model: StopModel = StopModel.BRAKING
    compile_ahead: bool = True

    def __post_init__(self) -> None:
        for name, kind in (("strategy", StrategyOptions), ("action", ActionOptions),
                           ("timing", TimingOptions)):  # fmt: skip
            if not isinstance(getattr(self, name), kind):
                fail(f"PlanOptions.{name}", getattr(self, name), f"a {kind.__name__}")
        _set(self, "stop_model", parse_choice(StopModel, self.stop_model, "PlanOptions.stop_model"))
        _set(self, "compile_ahead", flag("PlanOptions.compile_ahead", self.compile_ahead))
        if self.action.undershoot > 0 and self.stop_model is not StopModel.BRAKING:
            raise InvalidInputError(
                "ActionOptions.undershoot > 0 needs stop_model='braking' (the release solver "
                f"aims short), got stop_model={str(self.stop_model)!r}")  # fmt: skip

    @classmethod
    def _read(cls, name: str, value):
        kinds = {"strategy": StrategyOptions, "action": ActionOptions, "timing": TimingOptions}
        if name in kinds and isinstance(value, Mapping):
            return kinds[name].from_dict(value)
        return super()._read(name, value)

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any]) -> PlanOptions:
        """The options a plan was made with, from its ``Plan.settings`` (or plan.json's
        ``"settings"``): the record under ``"options"``; a plan written before it holds only
        the choices, which are read (the rest at the defaults)."""
        if not isinstance(settings, Mapping):
            fail("Plan.settings", settings, "a mapping")
        if "options" in settings:
            return cls.from_dict(settings["options"])
        strategy = {k: settings[k] for k in ("strategy_order", "waypoint_retry", "split_rule",
                                             "replans") if k in settings}  # fmt: skip
        if "roll_tolerance_deg" in settings:
            strategy["roll_tolerance"] = math.radians(settings["roll_tolerance_deg"])
        action = {
            "undershoot": math.radians(settings.get("undershoot_deg", 0.0)),
            "finger_distances": settings.get("finger_distances"),
        }
        return cls(
            StrategyOptions(**strategy),
            ActionOptions(**action),
            stop_model=settings.get("stop_model", StopModel.BRAKING),
        )
