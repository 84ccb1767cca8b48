"""How robust a plan is: success against the finger error, and the release alternatives' map.

Two studies of one :class:`~jaxpivot.task.records.Plan` (issue 28, part 7):

* :func:`finger_error_curve`: the simulated success rate (:func:`jaxpivot.sim.simulate`) of the
  plan's single shot and of its full strategy (with the corrective re-pivots) against the
  half-width ``a`` of the uniform finger-distance error (``NoiseModel.finger_distance``, the
  paper's gripper accuracy ``a = 0.5 mm``), every other error as in ``noise``. The plan and
  its re-pivots are fixed, made for the planning model (``planning_noise``): the curve shows
  what happens when the gripper is better or worse than the plan assumed. Every width runs on
  the same draws (the same seed: :meth:`NoiseModel.sample` draws the unit finger error
  whatever its spread), so the curve moves by the finger error alone.
* :func:`release_map`: the Monte Carlo success estimate of every release (d, t_release) on the
  plan's braking table (the forcing table of the timing family's member the planner kept),
  scored by the release solver's own Monte Carlo
  (:func:`jaxpivot.action.release.success_rates`: Latin-hypercube draws shared by all
  releases), each release placed at the pivot point's speed then; the planner's choice and the
  map's best marked. The plan keeps only the chosen release's estimate (and the screened
  estimate of each family member, ``action.info["family"]``), so the map is recomputed; with
  the solver's sample count, seed and noise it reproduces the plan's estimate at its choice.

Plots: :mod:`jaxpivot.study.robustness_plots`. Units: SI (m, s, m/s), angles in rad; rates in
[0, 1].
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from jaxpivot.action.noise import NoiseModel
from jaxpivot.errors import InvalidInputError

__all__ = ["DEFAULT_HALF_WIDTHS", "FingerErrorCurve", "ReleaseMap", "ReleasePoint",
           "finger_error_curve", "release_map"]

DEFAULT_HALF_WIDTHS = tuple(float(x) for x in np.round(np.linspace(0.0, 1e-3, 11), 6))
"""Finger-error half-widths of :func:`finger_error_curve`, m: 0 to 1 mm every 0.1 mm."""
MAP_SAMPLES = 256  # the release solver's default n_samples (solve_release)


def _binomial_se(rate: np.ndarray, n: int) -> np.ndarray:
    return np.sqrt(np.clip(rate * (1.0 - rate), 0.0, None) / n)


@dataclasses.dataclass(frozen=True, eq=False)
class FingerErrorCurve:
    """Success against the finger error's half-width, for one plan.

    Attributes:
        scene: the plan's scene name.
        half_widths: finger-error half-widths ``a``, m, (W,) ascending (the error is uniform
            in [-a, a]).
        single: single-shot success rate at each width, (W,), in [0, 1].
        full_half_widths: the widths of the full strategy, m, (F,) ascending (a subset of
            ``half_widths``, or all), or None where not computed.
        full: the full strategy's success rate there (at most ``max_repivots`` corrective
            re-pivots), (F,), or None.
        n, seed: executions per width and the seed (the same draws at every width).
        delta: success tolerance on the true angle, rad.
        noise: the other errors (its ``finger_distance`` replaced by each width).
        planning_noise: the model the plan and its re-pivots were made for.
        max_repivots: corrections per execution of the full strategy.
        seconds: wall time of the study, s.
    """

    scene: str
    half_widths: np.ndarray
    single: np.ndarray
    full_half_widths: np.ndarray | None
    full: np.ndarray | None
    n: int
    seed: int
    delta: float
    noise: NoiseModel
    planning_noise: NoiseModel
    max_repivots: int
    seconds: float

    @property
    def single_se(self) -> np.ndarray:
        """Binomial standard error of ``single``, (W,)."""
        return _binomial_se(self.single, self.n)

    @property
    def full_se(self) -> np.ndarray | None:
        """Binomial standard error of ``full``, (F,), or None."""
        return None if self.full is None else _binomial_se(self.full, self.n)

    def at(self, half_width: float) -> tuple[float, float | None]:
        """(single, full) success at ``half_width`` (m, one of the curve's widths; full None
        where not computed there); InvalidInputError for another width."""
        k = np.flatnonzero(np.isclose(self.half_widths, half_width, rtol=0, atol=1e-9))
        if k.size == 0:
            raise InvalidInputError(f"half-width {half_width!r} m is not one of the curve's "
                                    f"{(self.half_widths * 1e3).round(4).tolist()} mm")
        full = None
        if self.full is not None:
            j = np.flatnonzero(np.isclose(self.full_half_widths, half_width, rtol=0, atol=1e-9))
            full = float(self.full[j[0]]) if j.size else None
        return float(self.single[k[0]]), full

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: widths in mm, rates in [0, 1]."""
        mm = lambda a: None if a is None else (a * 1e3).tolist()  # noqa: E731
        return {"scene": self.scene, "half_width_mm": mm(self.half_widths),
                "single": self.single.tolist(), "full_half_width_mm": mm(self.full_half_widths),
                "full": None if self.full is None else self.full.tolist(),
                "n": self.n, "seed": self.seed, "max_repivots": self.max_repivots,
                "delta_deg": math.degrees(self.delta), "noise": self.noise.to_dict(),
                "planning_noise": self.planning_noise.to_dict(),
                "seconds": self.seconds}  # fmt: skip


def check_half_widths(half_widths) -> np.ndarray:
    """``half_widths`` (m) as a 1-D float array, each finite and >= 0; InvalidInputError
    naming what is allowed otherwise."""
    try:
        a = np.atleast_1d(np.asarray(half_widths, dtype=float))
    except (TypeError, ValueError):
        a = np.array([math.nan])
    if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise InvalidInputError(f"half_widths must be a non-empty list of finite finger-error "
                                f"half-widths >= 0 m, got {half_widths!r}")  # fmt: skip
    return a


def _noise(value, name: str) -> NoiseModel:
    value = NoiseModel.paper() if value is None else value
    if not isinstance(value, NoiseModel):
        raise InvalidInputError(f"{name} must be a NoiseModel, got {type(value).__name__}")
    return value


def _scene_of(plan, scene):
    """The plan's Scene (``scene`` a Scene or name overrides ``plan.scene_data``)."""
    from jaxpivot.task.scene import load_scene

    sc = plan.scene_data if scene is None else scene
    sc = load_scene(sc) if isinstance(sc, str) else sc
    if sc is None:
        raise InvalidInputError(f"plan for {plan.scene!r} carries no scene (Plan.scene_data); "
                                "pass scene=")  # fmt: skip
    return sc


def finger_error_curve(plan, half_widths=DEFAULT_HALF_WIDTHS, *, noise: NoiseModel | None = None,
                       n: int = 1000, seed: int = 0, full: bool = True, full_half_widths=None,
                       planning_noise: NoiseModel | None = None, max_repivots: int | None = None,
                       delta: float | None = None, scene=None) -> FingerErrorCurve:  # fmt: skip
    """Simulated success of ``plan`` against the finger error's half-width (see the module).

    Args:
        plan: a Plan with at least one pivot event.
        half_widths: finger-error half-widths, m, each finite and >= 0 (default 0 to 1 mm
            every 0.1 mm, ``DEFAULT_HALF_WIDTHS``).
        noise: the other error sources (default ``NoiseModel.paper()``); its
            ``finger_distance`` is replaced by each width.
        n, seed: executions per width and the seed (:func:`jaxpivot.sim.simulate`'s).
        full: also the full strategy (a corrective simulation gives both rates; the single
            shot alone is a hundred times cheaper: ~0.1 s a width against ~10 s).
        full_half_widths: where to simulate the full strategy, m (default: every width);
            added to ``half_widths``.
        planning_noise: the model the re-pivots are planned for (default
            ``NoiseModel.paper()``, as ``simulate``'s default); planned once, shared by every
            width.
        max_repivots: corrections per execution (default ``simulate``'s, 2).
        delta: success tolerance on the true angle, rad (default ``simulate``'s: the scene's
            ``integration.delta``, 2.86 deg = 0.0499 rad in the shipped scenes).
        scene: a Scene or scene name (default ``plan.scene_data``).

    Returns:
        :class:`FingerErrorCurve`. At the paper's 0.5 mm with the default noise it holds the
        rates ``simulate(plan, n=n, seed=seed, scene=scene, corrective=True)`` gives.

    Raises:
        InvalidInputError: a negative, NaN or empty width, a bad ``n`` or noise.
    """
    from jaxpivot.sim.correction import plan_corrections
    from jaxpivot.sim.execution import MAX_REPIVOTS, simulate

    t0 = time.perf_counter()
    n = _count(n, "n", 1)  # before the re-pivots are planned
    widths = check_half_widths(half_widths)
    at_full = widths if full_half_widths is None else check_half_widths(full_half_widths)
    at_full = np.unique(at_full) if full else np.zeros(0)
    widths = np.unique(np.concatenate([widths, at_full]))
    noise, planning = _noise(noise, "noise"), _noise(planning_noise, "planning_noise")
    max_repivots = MAX_REPIVOTS if max_repivots is None else max_repivots
    sc = _scene_of(plan, scene)
    delta = float(sc.integration.delta) if delta is None else float(delta)  # as simulate's
    common = {"n": n, "seed": seed, "scene": sc, "delta": delta, "max_repivots": max_repivots}
    corrections = None
    if at_full.size:
        corrections = plan_corrections(plan, sc, params=sc.object.params, delta=delta,
                                       noise=planning)  # fmt: skip
    single, whole = [], []
    for a in widths:
        corrective = bool(np.any(at_full == a))
        res = simulate(plan, noise.replace(finger_distance=float(a)), corrective=corrective,
                       corrections=corrections if corrective else None, **common)  # fmt: skip
        single.append(res.first_success_rate)
        if corrective:
            whole.append(res.success_rate)
    return FingerErrorCurve(
        scene=plan.scene, half_widths=widths, single=np.array(single),
        full_half_widths=at_full if at_full.size else None,
        full=np.array(whole) if at_full.size else None, n=int(n), seed=int(seed), delta=delta,
        noise=noise, planning_noise=planning, max_repivots=int(max_repivots),
        seconds=time.perf_counter() - t0)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class ReleasePoint:
    """One release of a :class:`ReleaseMap`: finger distance ``d`` (m), ``t_release`` (s,
    segment clock), the pivot point's ``speed`` then (m/s) and the map's ``success``
    estimate (in [0, 1])."""

    d: float
    t_release: float
    speed: float
    success: float


@dataclasses.dataclass(frozen=True, eq=False)
class ReleaseMap:
    """The success estimate of the releases (d, t_release) on a plan's braking table.

    Attributes:
        scene: the plan's scene name. pivot: index of the pivot event in ``plan.pivots``.
        d: finger distances, m, (D,), ascending (the plan's own d among them).
        t_release: release instants, s on the segment's clock, (T,), over the planner's
            release window (the plan's own instant among them).
        speed: the pivot point's speed at each instant on the planned trajectory, m/s, (T,).
        success: Monte Carlo success estimate of each release, (D, T), in [0, 1].
        theta_f: the nominal (error-free) rest angle of each release, rad, (D, T).
        chosen: the plan's release, with the map's estimate there.
        best: the map's most likely release (argmax of ``success``; first in row-major order).
        solver_estimate: the plan's own estimate at its release
            (``action.success_probability``), or None.
        speed_share: the cruise cap of the timing family's member the plan uses (1: the time
            optimum). family: the (share, screened success estimate) of each member tried.
        theta_d, delta: the target and the tolerance, rad. n, seed, noise: the Monte Carlo's.
    """

    scene: str
    pivot: int
    d: np.ndarray
    t_release: np.ndarray
    speed: np.ndarray
    success: np.ndarray
    theta_f: np.ndarray
    chosen: ReleasePoint
    best: ReleasePoint
    solver_estimate: float | None
    speed_share: float
    family: tuple
    theta_d: float
    delta: float
    n: int
    seed: int
    noise: NoiseModel

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the grids' extent, the chosen and the best release; mm, s,
        m/s, rates in [0, 1])."""
        point = lambda p: {"d_mm": p.d * 1e3, "t_release_s": p.t_release,  # noqa: E731
                           "speed_m_s": p.speed, "success": p.success}
        return {"scene": self.scene, "pivot": self.pivot,
                "d_mm": [float(self.d[0] * 1e3), float(self.d[-1] * 1e3), int(self.d.size)],
                "t_release_s": [float(self.t_release[0]), float(self.t_release[-1]),
                                int(self.t_release.size)],
                "chosen": point(self.chosen), "best": point(self.best),
                "solver_estimate": self.solver_estimate, "speed_share": self.speed_share,
                "family": [list(f) for f in self.family], "n": self.n,
                "seed": self.seed}  # fmt: skip


def _grid(lo: float, hi: float, count: int, keep: float) -> np.ndarray:
    """``count`` values evenly over [lo, hi] and ``keep``, sorted."""
    return np.unique(np.append(np.linspace(lo, hi, count), keep))


def _count(value, name: str, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
        raise InvalidInputError(f"{name} must be an integer >= {least}, got {value!r}")
    return int(value)


def release_map(plan, *, pivot: int = 0, n_d: int = 24, n_times: int = 48,
                noise: NoiseModel | None = None, n: int = MAP_SAMPLES, seed: int | None = None,
                scene=None) -> ReleaseMap:  # fmt: skip
    """The success map of the release alternatives on the braking table of ``plan``'s pivot.

    Args:
        plan: a Plan made under the braking stop model, in this process (its pivot's
            ``stop.forcing`` table; a plan read back from files has none).
        pivot: which pivot event (index into ``plan.pivots``).
        n_d, n_times: grid sizes: finger distances over the range the solver searched
            (``action.info["d_range"]``, else the scene's ``d_set``; crowded near the loosest
            grip, as the solver's search) and release instants evenly over
            the planner's release window; the plan's own (d, t_release) is added to both.
        noise: the execution errors (default ``NoiseModel.paper()``, the planner's default).
        n: Monte Carlo draws per release (default 256, the release solver's).
        seed: of the draws (default the scene's planner seed, the planner's default).
        scene: a Scene or scene name (default ``plan.scene_data``): gives the robot.

    Returns:
        :class:`ReleaseMap`; with the planner's noise, ``n`` and seed its estimate at the
        plan's release equals the plan's own (``solver_estimate``).

    Raises:
        InvalidInputError: no such pivot, not a braking pivot, no forcing table, bad sizes.
    """
    from jaxpivot.action.release import release_rest_angles

    piv, seg = _braking_pivot(plan, pivot)
    noise = _noise(noise, "noise")
    n_d, n_times = _count(n_d, "n_d", 2), _count(n_times, "n_times", 2)
    n = _count(n, "n", 1)
    sc = _scene_of(plan, scene)
    seed = int(sc.planner.seed if seed is None else seed)
    act, forcing = piv.action, piv.stop.forcing
    d, t, speed = _alternatives(piv, seg.trajectory, sc, n_d, n_times)
    params, delta = plan.params, float(sc.integration.delta)
    rate = _success(params, piv, d, t, delta, noise, n, seed)
    theta_f = release_rest_angles(params, float(piv.theta0), d[:, None], forcing, t[None, :])
    i, j = int(np.searchsorted(d, act.d)), int(np.searchsorted(t, act.t_release))
    bi, bj = np.unravel_index(int(np.argmax(rate)), rate.shape)
    return ReleaseMap(
        scene=plan.scene, pivot=int(pivot), d=d, t_release=t, speed=speed, success=rate,
        theta_f=np.asarray(theta_f, float),
        chosen=ReleasePoint(float(d[i]), float(t[j]), float(speed[j]), float(rate[i, j])),
        best=ReleasePoint(float(d[bi]), float(t[bj]), float(speed[bj]), float(rate[bi, bj])),
        solver_estimate=act.success_probability,
        speed_share=float(act.info.get("speed_share", 1.0)),
        family=tuple((float(s), None if p is None else float(p))
                     for s, p in act.info.get("family", ())),
        theta_d=float(piv.theta_d), delta=delta, n=n, seed=seed, noise=noise)  # fmt: skip


def _alternatives(piv, traj, sc, n_d: int, n_times: int):
    """The map's grids: finger distances (D,) m and release instants (T,) s, each with the
    plan's own value, and the pivot point's speed at each instant (T,) m/s on ``traj``."""
    from jaxpivot.arm.robot import shared_robot
    from jaxpivot.task.braking import LEAD
    from jaxpivot.timing.release_family import peak_speed, release_window

    robot = shared_robot(sc.robot, sc.arm)
    act, forcing = piv.action, piv.stop.forcing
    lo, hi, _ = release_window(robot, traj, robot.finger_delay, LEAD)  # the planner's window
    t = _grid(max(lo, float(forcing.t0)), hi, n_times, float(act.t_release))
    d_lo, d_hi = act.info.get("d_range") or (min(sc.integration.d_set), max(sc.integration.d_set))
    # spaced as the solver's search (jaxpivot.action.holding.range_grid): crowded near the
    # loosest grip, where the landing depends most on d
    d_hi = float(d_hi)
    d = np.unique(np.append(d_hi - (d_hi - float(d_lo)) * np.linspace(0, 1, n_d) ** 2, act.d))
    ts, vs = peak_speed(robot, traj, point=robot.pivot_point)
    return d, t, np.interp(t, ts, vs)


def _success(params, piv, d, t, delta, noise, n: int, seed: int) -> np.ndarray:
    """The release solver's Monte Carlo success rate of every (d, t) on the pivot's table,
    (D, T): its shared draws, a call per few releases so that the lanes fill the largest
    small bucket (compiled by the planner already)."""
    from jaxpivot.action.release import success_rates
    from jaxpivot.pivot.batching import BUCKETS

    dd, tt = (x.ravel() for x in np.meshgrid(d, t, indexing="ij"))
    step = max(1, BUCKETS[-1] // n)
    theta0, theta_d, forcing = float(piv.theta0), float(piv.theta_d), piv.stop.forcing
    parts = [success_rates(params, theta0, theta_d, forcing, dd[k:k + step], tt[k:k + step],
                           delta, noise, n, seed) for k in range(0, dd.size, step)]  # fmt: skip
    return np.concatenate([np.asarray(p, float) for p in parts]).reshape(d.size, t.size)


def _braking_pivot(plan, index):
    """(PivotEvent, Segment) of ``plan.pivots[index]``, a braking pivot with its table."""
    if isinstance(index, bool) or not isinstance(index, int | np.integer) or not (
            0 <= index < len(plan.pivots)):  # fmt: skip
        raise InvalidInputError(f"pivot must be an index into the plan's {len(plan.pivots)} "
                                f"pivot event(s), got {index!r}")  # fmt: skip
    piv = plan.pivots[index]
    if piv.stop is None or piv.stop.forcing is None:
        why = ("is not under the braking stop model" if piv.stop is None else
               "has no forcing table (a plan read back from files does not keep it)")
        raise InvalidInputError(f"pivot {index} of the plan for {plan.scene!r} {why}: the "
                                "release map needs the plan made in this process with "
                                "stop_model='braking'")  # fmt: skip
    return piv, plan.segments[piv.segment]
