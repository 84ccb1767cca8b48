"""On-line friction estimation while moving (paper secs. III-B and V-B.3): split the path at
several points, pivot at each, observe the outcome, update the friction estimate, go on.

The paper: "the path is split multiple times to measure the final outcome of the pivoting
action and the friction coefficients are updated until the model is accurate enough, while
moving towards the goal pose ... about 8 steps". :func:`execute_online` simulates that loop
for ``n`` runs at once on a **true** object that differs from the nominal one the planner
starts from (e.g. ``mismatched(params, 1.3, 0.8)``: mu x 1.3, sigma_k x 0.8):

1. the camera reads the object's angle (the run's calibration bias plus an image's noise,
   :class:`jaxpivot.action.noise.NoiseModel`); a run whose reading already lies within
   ``accept`` of theta_d is done (it moves on to the goal without pivoting again);
2. otherwise each run's pivot at the next :class:`Station` along the path is chosen with the
   run's current estimate, and
3. the true object swings with the executed errors (finger distance, speed, direction,
   release time, friction spread), under one of two stop models (``stop_model``):

   * ``"braking"`` (the default for a braking plan, ``plan=``;
     :mod:`jaxpivot.sim.online_braking`): the arm brakes into the station along the plan's
     path, timed rest to rest within the joint limits (a station whose motion needs more
     torque than allowed is refused), and the release (d, t_release) during that braking is
     chosen by the plan's release solver with the run's estimate; where the path's braking
     cannot land the run, a re-pivot motion at the station (grip, back-off, return:
     :mod:`jaxpivot.task.repivot`); the grip, the path with the object at the reading and the
     swing are checked for slips and collisions; the object swings under the stop model
     (:func:`jaxpivot.pivot.stop.stop_swing`);
   * ``"instantaneous"`` (the paper's model, kept for comparison): the action (d, omega0) of
     :func:`jaxpivot.action.solve.solve_actions` for all runs in one call, eq. 6's
     instantaneous stop with the motion assumed along +-r_perp at the station, up to
     ``omega_max`` (:mod:`jaxpivot.sim._online_instant`);
4. the camera reads the rest angle; the run's :class:`jaxpivot.fit.online.OnlineEstimator`
   adds the trial (a stop-model trial under the braking model: the pivot point's velocity and
   the gripper's rate at the release, the time to the arm's rest; an impulsive one under the
   instantaneous model) and re-estimates mu and sigma_k; the rest of the path is the
   remaining stations, carrying the object at its new angle.

At most one pivot per station, at most ``max_pivots`` stations. With ``learn=False`` the same
loop keeps the nominal coefficients (re-pivots without learning): the baseline.

Stations (:func:`stations_along`) are points of the plan's joint path up to its (first) pivot,
spread evenly, the last being the plan's own pivot pose; g_p and alpha come from the robot at
each point. The runs that do not pivot at a station pass through it with the path as planned.

After the plan's last pivot, :func:`replan` is the executor's step on a miss under the braking
stop model: from the camera's reading, wherever the object lies (past gravity's balance point
included), a new plan, the old one with a re-pivot motion appended (grip, back-off, return with
a release during its braking: :mod:`jaxpivot.task.repivot`), up to ``max_pivots`` pivots in
all; ``simulate(plan, corrective=True)`` runs the same re-pivots for many draws
(:mod:`jaxpivot.sim.braking_correction`).
Angles in rad, lengths in m, g_p in m/s^2.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import jaxpivot._checks as _checks
from jaxpivot.action.noise import NoiseModel, _count
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.params import (
    PAPER_FINGER_DISTANCES,
    PAPER_OMEGA_MAX,
    PAPER_TOLERANCE,
    ObjectParams,
)
from jaxpivot.progress import progress
from jaxpivot.sim._online_instant import Instantaneous
from jaxpivot.sim.correction import _perturbed

__all__ = ["OnlineExecution", "Station", "execute_online", "mismatched", "replan",
           "stations_along"]


@dataclasses.dataclass(frozen=True)
class Station:
    """A point of the path where the arm may stop and pivot.

    Attributes:
        g_p: gravity's component in the rotation plane there, m/s^2 (>= 0).
        alpha: the angle of gravity against the gripper there, rad.
        index: the point's index on the plan's joint path (-1: not from a path).
    """

    g_p: float
    alpha: float
    index: int = -1

    def __post_init__(self) -> None:
        g, a = float(self.g_p), float(self.alpha)
        if not (math.isfinite(g) and g >= 0 and math.isfinite(a)):
            raise InvalidInputError(f"a Station needs finite g_p >= 0 m/s^2 and alpha (rad), "
                                    f"got g_p={self.g_p!r}, alpha={self.alpha!r}")  # fmt: skip
        object.__setattr__(self, "g_p", g)
        object.__setattr__(self, "alpha", a)


def mismatched(params: ObjectParams, mu_factor: float = 1.3,
               sigma_k_factor: float = 0.8) -> ObjectParams:  # fmt: skip
    """``params`` with mu and sigma_k (and a separate static level) scaled: a true object the
    nominal model does not know (issue 18: mu x 1.3, sigma_k x 0.8)."""
    for name, f in (("mu_factor", mu_factor), ("sigma_k_factor", sigma_k_factor)):
        if not (math.isfinite(f) and f > 0):
            raise InvalidInputError(f"{name} must be a finite factor > 0, got {f!r}")
    return _perturbed(params, mu_factor, sigma_k_factor, 1.0)


def stations_along(plan, robot, count: int = 8) -> tuple[Station, ...]:
    """``count`` stations spread evenly along ``plan``'s joint path up to its first pivot, the
    last one at that pivot's pose (its g_p and alpha exactly); the path's start is not one."""
    count = _count(count)
    if not plan.pivots:
        raise InvalidInputError(f"plan for {plan.scene!r} has no pivot: no path to split")
    piv = plan.pivots[0]
    path = np.concatenate([np.asarray(s.path, float) for s in plan.segments[: piv.segment + 1]])
    idx = np.unique(np.linspace(0, len(path) - 1, count + 1).round().astype(int)[1:])
    out = [Station(*robot.gravity_in_plane(path[i]), index=int(i)) for i in idx[:-1]]
    return (*out, Station(float(piv.g_p), float(piv.alpha), index=int(idx[-1])))


@dataclasses.dataclass(frozen=True, eq=False)
class OnlineExecution:
    """``n`` simulated runs of the on-line loop (see the module docstring); K = stations.

    Attributes:
        theta: true object angle, rad, (n, K + 1): column 0 at the start, column k after
            station k (unchanged where the run did not pivot there; NaN once dropped).
        perceived: the camera's reading of ``theta``, rad, (n, K + 1).
        pivoted: bool (n, K): the run pivoted at station k.
        infeasible: bool (n, K): the estimate found no action that lands within delta there.
        mu, sigma_k: the run's estimate before station 1 (column 0) and after station k, (n, K + 1).
        true_params: the true object. nominal: the planner's starting coefficients.
        theta_d, delta, accept: rad. learn: the estimate was updated. noise: the NoiseModel.
        stations: the stations used. n, seed.
        stop_model: ``"braking"`` (station pivots as real motions,
            :mod:`jaxpivot.sim.online_braking`) or ``"instantaneous"`` (eq. 6's stop).
        d: commanded finger distance, m, (n, K) (NaN where the run did not pivot).
        t_release: the release instant on the motion's clock, s, (n, K) (braking; NaN
            otherwise). predicted: the rest angle the run's estimate predicted, rad, (n, K).
        motion: int (n, K): 0 no pivot, 1 on the path's braking, 2 on a re-pivot motion at the
            station (braking), 1 for an instantaneous pivot.
        refused: per station, the lines of the runs refused there (braking; "" the station's
            motion itself when it was refused: its reason first).
    """

    theta: np.ndarray
    perceived: np.ndarray
    pivoted: np.ndarray
    infeasible: np.ndarray
    mu: np.ndarray
    sigma_k: np.ndarray
    true_params: ObjectParams
    nominal: ObjectParams
    theta_d: float
    delta: float
    accept: float
    learn: bool
    noise: NoiseModel
    stations: tuple
    n: int
    seed: int
    stop_model: str = "instantaneous"
    d: np.ndarray | None = None
    t_release: np.ndarray | None = None
    predicted: np.ndarray | None = None
    motion: np.ndarray | None = None
    refused: tuple = ()

    @property
    def errors(self) -> np.ndarray:
        """True landing error after each station, rad, (n, K + 1)."""
        return self.theta - self.theta_d

    @property
    def success_rate(self) -> float:
        """Share of runs whose true final angle lies within delta of theta_d."""
        return float(np.mean(_within(self.theta[:, -1], self.theta_d, self.delta)))

    @property
    def perceived_success_rate(self) -> float:
        """Share of runs whose last reading lies within delta of theta_d (the camera's view)."""
        return float(np.mean(_within(self.perceived[:, -1], self.theta_d, self.delta)))

    @property
    def pivots(self) -> np.ndarray:
        """Pivots each run executed, (n,) int."""
        return self.pivoted.sum(axis=1)

    def per_pivot(self) -> list[dict]:
        """One row per station k = 1..K: ``pivoting`` (share of runs that pivot there),
        ``mu_error``/``sigma_k_error`` (median |estimate / truth - 1| after it, over all runs),
        ``landing_error_deg`` (median |true error| of the runs that pivoted there, deg),
        ``success_rate`` (true, all runs, after station k), ``perceived_success_rate``."""
        rows = []
        for k in range(1, self.pivoted.shape[1] + 1):
            piv = self.pivoted[:, k - 1]
            land = np.abs(self.errors[piv, k])
            land = land[np.isfinite(land)]  # a dropped object has no landing angle
            rows.append({
                "pivot": k, "pivoting": float(piv.mean()),
                "mu_error": float(np.median(np.abs(self.mu[:, k] / self.true_params.mu - 1))),
                "sigma_k_error": float(np.median(np.abs(
                    self.sigma_k[:, k] / self.true_params.sigma_k - 1))),
                "landing_error_deg": math.degrees(float(np.median(land))) if land.size
                else math.nan,
                "success_rate": float(np.mean(_within(self.theta[:, k], self.theta_d,
                                                      self.delta))),
                "perceived_success_rate": float(np.mean(_within(
                    self.perceived[:, k], self.theta_d, self.delta))),
            })  # fmt: skip
        return rows


def _within(theta, theta_d, delta):
    with np.errstate(invalid="ignore"):
        return np.abs(np.asarray(theta) - theta_d) <= delta  # NaN (dropped): a failure


def execute_online(stations, theta0: float, theta_d: float, nominal: ObjectParams,
                   true_params: ObjectParams, *, noise: NoiseModel | None = None, n: int = 200,
                   seed: int = 0, learn: bool = True, accept: float | None = None,
                   max_pivots: int = 8, method: str = "refine", d_set=PAPER_FINGER_DISTANCES,
                   omega_max: float = PAPER_OMEGA_MAX, delta: float = PAPER_TOLERANCE,
                   estimator_options: dict | None = None, plan=None, scene=None,
                   stop_model: str | None = None, ctx=None) -> OnlineExecution:  # fmt: skip
    """Simulate ``n`` runs of the on-line estimation loop along ``stations`` (module docstring).

    Args:
        stations: :class:`Station` s in path order (at most ``max_pivots`` are used; from
            :func:`stations_along` for the braking loop).
        theta0: the perceived initial angle the plan starts from, rad (the true one is off by
            the reading's error). theta_d: the desired angle, rad.
        nominal: the planner's object (the estimator's prior centre). true_params: the object
            the runs really move (same geometry, other friction).
        noise: execution and camera errors (default ``NoiseModel.paper()``).
        n, seed: runs and numpy seed. learn: update the estimate after each pivot (False:
            keep the nominal coefficients). accept: a run is done when its reading lies
            within this of theta_d, rad (default delta / 2; 0 pivots at every station).
        max_pivots: at most this many stations (1..8 in the paper's sense; any >= 1).
        method: the instantaneous loop's action solver (``"refine"``, ``"robust"``: then under
            ``noise`` without its friction error, ...), d_set (m), omega_max (rad/s), delta
            (rad): as for :func:`jaxpivot.action.solve.solve_actions`; the braking loop uses
            the plan's release solver and finger distances, and ``delta``.
        estimator_options: keywords for :class:`jaxpivot.fit.online.OnlineEstimator`.
        plan: the plan whose path the stations lie on; with a braking first pivot the
            station pivots are real motions under the braking stop model
            (:mod:`jaxpivot.sim.online_braking`). scene: its scene (default the plan's).
        stop_model: ``"braking"`` (the default for a braking ``plan``) or
            ``"instantaneous"`` (eq. 6's stop with a motion along +-r_perp: the paper's
            model, the default without a plan).
        ctx: the braking loop's planning context (default
            :func:`jaxpivot.task.repivot.repivot_context` of ``plan`` with its releases robust
            under ``noise`` without its friction error).

    Returns:
        :class:`OnlineExecution`.
    """
    noise = NoiseModel.paper() if noise is None else noise
    if not isinstance(noise, NoiseModel):
        raise InvalidInputError(f"noise must be a NoiseModel, got {type(noise).__name__}")
    stations, accept = _checked(stations, max_pivots, delta, accept, theta0, theta_d)
    n = _count(n)  # before the stations' motions are planned
    _checks.seed("seed", seed)
    if _braking(plan, stop_model):
        from jaxpivot.sim.online_braking import BrakingStations, online_context

        ctx = online_context(plan, scene, noise, nominal) if ctx is None else ctx
        step = BrakingStations.build(plan, stations, ctx, delta, theta_d)
    else:
        options = {"method": method, "d_set": d_set, "omega_max": omega_max, "delta": delta}
        if method == "robust":  # the robust choice under the runs' own errors
            options["noise"] = noise.replace(friction=0.0)
        step = Instantaneous(nominal, options, float(theta_d), int(seed))
    rng = np.random.default_rng(seed)
    loop = _Loop.start(n, len(stations), float(theta0), nominal, noise.sample(n, rng),
                       estimator_options)  # fmt: skip
    for k, st in enumerate(progress(stations, "on-line pivots")):
        loop.station(k, st, step, rng, noise, true_params, theta_d, accept, learn)
    return OnlineExecution(loop.theta, loop.seen, loop.pivoted, loop.infeasible, loop.mu,
                           loop.sk, true_params, nominal, float(theta_d), float(delta),
                           float(accept), bool(learn), noise, stations, n, int(seed),
                           step.stop_model, motion=loop.motion, refused=tuple(loop.refused),
                           **loop.rec)  # fmt: skip


def _braking(plan, stop_model) -> bool:
    """Whether the loop runs the braking station pivots; InvalidInputError for a bad choice."""
    braking = plan is not None and bool(plan.pivots) and plan.pivots[0].stop is not None
    if stop_model is None:
        return braking
    if stop_model not in ("braking", "instantaneous"):
        raise InvalidInputError(f"stop_model must be 'braking' or 'instantaneous', got "
                                f"{stop_model!r}")  # fmt: skip
    if stop_model == "braking" and not braking:
        raise InvalidInputError("stop_model='braking' needs the braking plan whose path the "
                                "stations lie on (plan=, its first pivot with a stop)")
    return stop_model == "braking"


@dataclasses.dataclass(eq=False)
class _Loop:
    """The arrays of :class:`OnlineExecution` as the loop fills them, and the estimators."""

    theta: np.ndarray
    seen: np.ndarray
    mu: np.ndarray
    sk: np.ndarray
    pivoted: np.ndarray
    infeasible: np.ndarray
    rec: dict
    motion: np.ndarray
    est: list
    bias: np.ndarray
    refused: list = dataclasses.field(default_factory=list)

    @classmethod
    def start(cls, n, K, theta0, nominal, e, estimator_options) -> _Loop:
        from jaxpivot.fit.online import OnlineEstimator

        full = lambda v: np.full((n, K + 1), v)  # noqa: E731
        theta, seen = full(np.nan), full(np.nan)
        theta[:, 0], seen[:, 0] = theta0 - e.theta0, theta0
        return cls(theta, seen, full(float(nominal.mu)), full(float(nominal.sigma_k)),
                   np.zeros((n, K), bool), np.zeros((n, K), bool),
                   {f: np.full((n, K), np.nan) for f in ("d", "t_release", "predicted")},
                   np.zeros((n, K), int),
                   [OnlineEstimator(nominal, **(estimator_options or {})) for _ in range(n)],
                   e.bias)  # fmt: skip

    def station(self, k, st, step, rng, noise, true_params, theta_d, accept, learn) -> None:
        """Station ``k``: choose, execute, read, learn (the module docstring's steps)."""
        th, ob = self.theta[:, k].copy(), self.seen[:, k].copy()
        n = th.shape[0]
        go = np.isfinite(ob) & (np.abs(ob - theta_d) > accept)
        ok = step.choose(k, st, go, ob, self.mu[:, k], self.sk[:, k])
        self.refused.append(step.refused)
        go_ok = go & ok
        self.infeasible[:, k] = go & ~ok
        e = noise.sample(n, rng, bias=self.bias)
        moved = step.execute(true_params, noise, e, th, ob, st)
        step.record(self.rec, self.motion, k, go_ok)
        self.theta[:, k + 1] = np.where(go_ok, moved, th)
        e = noise.sample(n, rng, bias=self.bias)
        self.seen[:, k + 1] = np.where(go_ok, self.theta[:, k + 1] + e.theta_f, ob)
        self.pivoted[:, k] = go_ok
        self.mu[:, k + 1], self.sk[:, k + 1] = self.mu[:, k], self.sk[:, k]
        if learn:
            step.learn(self.est, go_ok & np.isfinite(self.seen[:, k + 1]), ob,
                       self.seen[:, k + 1], self.mu[:, k + 1], self.sk[:, k + 1], st)  # fmt: skip


def _checked(stations, max_pivots, delta, accept, theta0, theta_d):
    """(stations to use, accept) checked; InvalidInputError names the bad value."""
    stations = tuple(stations)
    if not stations or not all(isinstance(s, Station) for s in stations):
        raise InvalidInputError(f"stations must be a non-empty sequence of Station, got "
                                f"{stations!r}")  # fmt: skip
    if isinstance(max_pivots, bool) or not isinstance(max_pivots, int) or max_pivots < 1:
        raise InvalidInputError(f"max_pivots must be an integer >= 1, got {max_pivots!r}")
    if not (math.isfinite(delta) and delta > 0):
        raise InvalidInputError(f"delta must be > 0 rad, got {delta!r}")
    accept = 0.5 * delta if accept is None else float(accept)
    if not (math.isfinite(accept) and accept >= 0):
        raise InvalidInputError(f"accept must be >= 0 rad, got {accept!r}")
    for name, v in (("theta0", theta0), ("theta_d", theta_d)):
        try:
            x = math.nan if isinstance(v, str | bytes | bool) else float(v)
        except (TypeError, ValueError):
            x = math.nan
        if not math.isfinite(x):
            raise InvalidInputError(f"{name} must be a finite angle (rad), got {v!r}")
    return stations[:max_pivots], accept


def replan(plan, reading: float, *, max_pivots: int = 3, ctx=None, scene=None, noise=None):
    """The executor's step after a miss: ``plan`` with a braking re-pivot from the camera's
    ``reading`` (rad, the object's angle once the last swing has settled) appended, planned
    from the object's state whatever its angle (:func:`jaxpivot.task.repivot.extend_plan`).

    Args:
        plan: a braking plan (its last pivot has a ``stop``), possibly already extended.
        reading: the perceived object angle, rad (finite).
        max_pivots: most pivots the extended plan may hold (first shot(s) included), >= 1.
        ctx: the re-pivots' planning context (default
            :func:`jaxpivot.task.repivot.repivot_context` of ``plan``, ``scene``, ``noise``).

    Returns the extended :class:`~jaxpivot.task.records.Plan`.

    Raises:
        InvalidInputError: a bad reading or ``max_pivots``, a plan without a braking pivot, or
            one that already holds ``max_pivots`` pivots.
        TaskInfeasibleError: no re-pivot lands from there (every candidate's reason listed).
    """
    from jaxpivot.task.repivot import extend_plan, repivot_context

    if isinstance(max_pivots, bool) or not isinstance(max_pivots, int) or max_pivots < 1:
        raise InvalidInputError(f"max_pivots must be an integer >= 1, got {max_pivots!r}")
    if not math.isfinite(float(reading)):
        raise InvalidInputError(f"reading must be a finite angle (rad), got {reading!r}")
    if len(plan.pivots) >= max_pivots:
        raise InvalidInputError(f"plan for {plan.scene!r} already holds {len(plan.pivots)} "
                                f"pivot(s): max_pivots = {max_pivots} allows no re-pivot")
    if ctx is None:
        ctx = repivot_context(plan, scene, noise=noise)
    return extend_plan(plan, float(reading), ctx=ctx)
