"""The pivoting action of the stop model: when to open the fingers, and how far, during the braking.

With the stop model (:mod:`jaxpivot.pivot.stop`) the arm follows a timed trajectory that ends at
rest; the object is held firmly until the fingers open to ``d`` at ``t_release``, then it swings
in the decelerating gripper (the :class:`~jaxpivot.pivot.forcing.Forcing` table) and comes to
rest after the arm. The action is the pair (d, t_release), d from the allowed finger distances
(a set, or with ``d_range`` any distance from the gripper's tightest grip to the object's
holding limit, :mod:`jaxpivot.action.holding`) and t_release in a window of the table.
:func:`solve_release` chooses it:

1. **Grid.** Every allowed d against ``n_times`` release times spread over the window: the
   nominal rest angles theta_f (one batched call).
2. **Success windows.** For each d, the runs of release times whose theta_f lands within delta
   of theta_d; inside a run the crossing theta_f = theta_d is located by linear interpolation
   and refined by two zooms of the grid interval that holds it (batched over the candidates,
   :mod:`jaxpivot.action._release_refine`). A run's ends, interpolated where
   |theta_f - theta_d| = delta, give the action's ``interval`` (s) and ``margin`` (s, the
   distance to the nearer end).
3. **Robust choice.** With a :class:`~jaxpivot.action.noise.NoiseModel` (finger distance,
   initial angle, speed, direction, release time), each candidate's success probability is
   estimated on the same ``n_samples`` Latin-hypercube draws (common random numbers); the most
   likely wins, ties going to the wider margin. Without noise the widest margin wins. Either
   way the candidates whose refined rest angle lands within ``AIM_SHARE`` delta (delta / 4)
   of the aim come first: the nominal plan aims at theta_d (a run of release times without
   a crossing, whose best rest angle is off-centre, is chosen only when no candidate has one).

With ``d_range`` (continuous d) step 1 runs on ``n_d`` distances crowded near the limit (plus
the set's values inside the range); with noise a 64-draw screen keeps the three likeliest and
a finer grid around them is added before step 3; and step 3 obeys a chance constraint: at most
``max_loose`` of the finger errors may loosen the grip past the holding limit at theta_d (such
a miss slides on past theta_d, where a corrective re-pivot can rarely bring it back; a miss
of a tight grip stops short and is corrected easily).

Noise model of one execution: the fingers open to ``d + e_d`` at ``t_release + e_t``; the
object's true angle is ``theta0 - e_theta0`` (the plan used the perceived one); the arm runs
``1 + e_v`` times faster from the release point on (its velocity at the release and its braking
scaled, see ``speed_scale`` of :func:`~jaxpivot.pivot.stop.stop_swing`), and its acceleration
in the plane turns by ``e_dir``. Units: SI, angles in rad, times on the table's clock (s).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

import jaxpivot._checks as _checks
from jaxpivot.action._release_grid import candidates as _candidates
from jaxpivot.action._release_mc import (
    SCREEN_DRAWS,
    keep_best,
    release_rest_angles,
    scaled_time,
    score,
    screen_rates,
    success_rates,
)
from jaxpivot.action._release_refine import ZOOM, refine
from jaxpivot.action.budgets import MAX_CANDIDATES, MAX_D, MAX_TIMES
from jaxpivot.action.holding import loose_share, nearby
from jaxpivot.action.noise import NoiseModel
from jaxpivot.errors import InvalidInputError, NotHeldError
from jaxpivot.pivot.batching import lane_bucket

__all__ = ["ReleaseAction", "release_rest_angles", "scaled_time", "solve_release",
           "success_rates"]

AIM_SHARE = 0.25  # the chosen release lands within this share of delta of its aim, if any can


@dataclasses.dataclass(frozen=True)
class ReleaseAction:
    """A release during the braking and what the stop model predicts for it.

    Attributes:
        d: finger distance after the release, m.
        t_release: when the fingers are at ``d``, s on the forcing table's clock.
        theta_f: predicted rest angle, rad; ``theta0``, ``theta_d``, ``delta``: the task, rad.
        feasible: the nominal theta_f lies within ``delta`` of theta_d (of the planned aim
            ``info["aim"]`` for a release that aims short, see ``undershoot`` of
            :func:`solve_release`).
        interval: (lo, hi), s: the release times around ``t_release`` that land within delta
            at this d (grid resolution, ends interpolated); ``margin``: distance to the nearer
            end, s (0 when infeasible).
        sensitivity: d theta_f / d t_release at the action, rad/s (the refinement's last
            bracket).
        success_probability: Monte Carlo estimate under ``noise``, or None without noise.
        rollouts: stop-model rollouts spent; ``reason``: why infeasible ("" otherwise).
        method: ``"release"``.
    """

    d: float
    t_release: float
    theta_f: float
    feasible: bool
    theta0: float
    theta_d: float
    delta: float
    interval: tuple[float, float] = (math.nan, math.nan)
    margin: float = 0.0
    sensitivity: float = math.nan
    success_probability: float | None = None
    rollouts: int = 0
    reason: str = ""
    method: str = "release"
    info: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def error(self) -> float:
        """theta_f - theta_d, rad."""
        return self.theta_f - self.theta_d


def _check(params, theta0, theta_d, forcing, d_set, window, delta) -> tuple:
    d_set = np.atleast_1d(np.asarray(d_set, dtype=float))
    if d_set.ndim != 1 or d_set.size == 0 or not np.all(np.isfinite(d_set)):
        raise InvalidInputError(f"d_set must be a non-empty list of finite distances (m), "
                                f"got {d_set.tolist()}")  # fmt: skip
    d0 = float(np.min(np.asarray(params.d0, float)))
    if np.any(d_set <= 0) or np.any(d_set >= d0):
        raise NotHeldError(f"finger distances {d_set.tolist()} m must lie in (0, d0 = {d0:g} m)")
    for name, v in (("theta0", theta0), ("theta_d", theta_d), ("delta", delta)):
        if not math.isfinite(float(v)):
            raise InvalidInputError(f"{name} must be finite (rad), got {v!r}")
    if not float(delta) > 0:
        raise InvalidInputError(f"delta must be > 0 rad, got {delta!r}")
    t0, t_end = float(forcing.t0), float(forcing.t_end)
    lo, hi = (float(x) for x in window)
    if not (math.isfinite(lo) and math.isfinite(hi) and t0 <= lo < hi <= t_end + 1e-12):
        raise InvalidInputError(f"release window {window!r} s must satisfy t0 = {t0:g} <= lo "
                                f"< hi <= t_end = {t_end:g}")  # fmt: skip
    return d_set, lo, hi


def _aims(theta0, theta_d, delta, undershoot, noise) -> tuple:
    """(offset, shift) pairs, rad, of the rest angles a release may aim at: theta_d itself,
    and with ``undershoot`` > 0 and noise also theta_d - sign * k * delta (k = 1, 2, ...,
    k delta <= undershoot; sign that of theta_d - theta0): planned shortfalls."""
    if noise is None or noise.is_zero or not undershoot > 0:
        return ((0.0, 0.0),)
    sign = 1.0 if theta_d >= theta0 else -1.0
    ks = np.arange(0, int(math.floor(float(undershoot) / float(delta) + 1e-9)) + 1)
    return tuple((float(k * delta), float(-sign * k * delta)) for k in ks)


def _continuous(params, theta0, theta_d, forcing, t, delta, noise, d_range, n_d, keep, seed,
                d_set, max_loose, sw, aims):  # fmt: skip
    """Candidates of the continuous finger distance: a coarse grid up to the band limit
    (:func:`jaxpivot.action.holding.range_grid`), then (with noise) the best of it screened
    by a short Monte Carlo (the chance constraint first) and a finer grid around the best
    three distances (each candidate's screen score in ``c["screen"]``). Returns (candidates,
    nominal errors of the coarse grid (D, T), its D distances, rollouts, holding limit at
    theta_d m)."""
    from jaxpivot.action.holding import range_grid

    # at rest the field is gravity alone (the table's last row holds the braking's left limit
    # of the acceleration, not the rest that follows it)
    robust = noise is not None and not noise.is_zero
    d, limit = range_grid(params, theta_d, delta, np.asarray(forcing.gravity, float)[-1],
                          d_range, n_d, d_set,
                          half_width=noise.finger_distance if robust else 0.0)  # fmt: skip
    e = release_rest_angles(params, theta0, d[:, None], forcing, t[None, :]) - theta_d
    rollouts = e.size
    cands = _candidates(t, e, d, delta, aims)
    if not cands or noise is None or noise.is_zero:
        return cands, e, d, rollouts, limit

    def ok(dd):
        return loose_share(dd, limit, noise.finger_distance) <= max_loose + 1e-12

    rate = screen_rates(params, theta0, theta_d, forcing, delta, noise, cands, seed, sw)
    rollouts += rate.size * SCREEN_DRAWS
    best = keep_best(cands, rate, 3, ok)
    fine = nearby(np.unique([c["d"] for c in best]), d)
    e2 = release_rest_angles(params, theta0, fine[:, None], forcing, t[None, :]) - theta_d
    rollouts += e2.size
    new = _candidates(t, e2, fine, delta, aims)
    if new:  # the first screen's rates stand: the same draws (common random numbers)
        more = screen_rates(params, theta0, theta_d, forcing, delta, noise, new, seed, sw)
        rollouts += more.size * SCREEN_DRAWS
        cands, rate = cands + new, np.concatenate([rate, more])
    cands = [{**c, "screen": float(r)} for c, r in zip(cands, rate, strict=True)]
    return keep_best(cands, rate, keep, ok), e, d, rollouts, limit


def _budgets(n_times, n_samples, n_candidates, n_d, seed, noise, refine) -> None:
    """InvalidInputError for a budget, seed, noise model or ``refine`` that
    :func:`solve_release` cannot take (before any work)."""
    _checks.integer("n_times", n_times, 2, MAX_TIMES)
    _checks.integer("n_samples", n_samples, 1, _checks.MAX_DRAWS)
    _checks.integer("n_candidates", n_candidates, 1, MAX_CANDIDATES)
    _checks.integer("n_d", n_d, 2, MAX_D)
    _checks.seed("seed", seed)
    _checks.flag("refine", refine)
    if noise is not None and not isinstance(noise, NoiseModel):
        raise InvalidInputError(f"noise must be a NoiseModel or None (the nominal choice), "
                                f"got {type(noise).__name__}")  # fmt: skip


def solve_release(params, theta0, theta_d, forcing, *, d_set, window, delta,
                  noise: NoiseModel | None = None, n_times: int = 64, n_samples: int = 256,
                  n_candidates: int = 8, seed: int = 0, d_range=None, n_d: int = 48,
                  max_loose: float = 0.0, short_weight: float = 0.0,
                  undershoot: float = 0.0, refine: bool = True) -> ReleaseAction:  # fmt: skip
    """The release (d, t_release) that lands the object within ``delta`` of ``theta_d``.

    Args:
        params: :class:`~jaxpivot.pivot.params.ObjectParams` (scalar fields).
        theta0, theta_d: object angle before the release and the wanted rest angle, rad.
        forcing: the gripper's :class:`~jaxpivot.pivot.forcing.Forcing` table (shared).
        d_set: allowed finger distances, m, each in (0, d0) (the paper's five, say); ignored
            with ``d_range``.
        window: (lo, hi), s: the release times to consider (inside the table).
        delta: success tolerance, rad (> 0).
        noise: execution errors for the robust choice (None: the nominal choice).
        n_times: release times of the grid; n_samples: Monte Carlo draws per candidate;
        n_candidates: how many candidates (widest windows first) get a Monte Carlo estimate.
        d_range: (tightest, widest), m: the gripper's reach; the finger distance is then
            continuous, from the tightest grip to the loosest that can rest within delta of
            theta_d in gravity at the table's end (:mod:`jaxpivot.action.holding`): ``n_d``
            distances crowded near that limit (with ``d_set``'s inside the range), and with
            noise a finer grid around the three likeliest (a 64-draw screen), before the
            final ``n_samples`` estimate. With noise no distance within the finger error's
            half-width of d0 is searched (``holding.closed_top``): a draw that opens the
            fingers to d0 drops the object.
        max_loose: with ``d_range`` and noise, the largest share of finger errors that may
            loosen the grip past the holding limit at theta_d (a chance constraint, in closed
            form for the uniform finger error: such a miss overshoots and slides on, which a
            corrective re-pivot can rarely undo). Candidates above it are chosen only when
            no candidate meets it (``info["loose_fallback"]``).
        short_weight: in [0, 1]: the robust choice maximises P(hit) + short_weight *
            P(a miss that stops short of theta_d), the planned full strategy's view (a
            corrective re-pivot undoes a short miss far more often than an overshoot); 0 (the
            default) is the single shot's success. ``success_probability`` stays P(hit).
        undershoot: rad, >= 0 (with noise only): the release may also aim short of theta_d,
            at theta_d - k delta toward theta0 (k = 1, 2, ... while k delta <= undershoot),
            chosen by the same score: a planned first shot of the full strategy, where
            landings spread so wide that an aim at theta_d overshoots past gravity's balance
            point too often (exp3). 0 (the default): aim at theta_d only. An aimed-short
            action is ``feasible`` when it lands within delta of its aim (``info["aim"]``,
            rad; ``info["undershoot"]`` its distance from theta_d, rad).
        refine: False: a screen only, for ranking several tables (the braking's timing
            family): no refinement and no final Monte Carlo; the candidates' screen scores
            (``SCREEN_DRAWS`` draws at the grid's crossing times; with ``d_range`` those the
            search already computed) choose, ``success_probability`` is the chosen one's
            screen hit rate, ``theta_f`` the grid's estimate (``info["refined"]`` False).

    Returns:
        A :class:`ReleaseAction`; infeasible (with the nearest rest angle found and a reason)
        when no allowed release lands within delta. ``info`` holds ``holding_limit`` (m),
        ``d_range`` and (with noise) ``loose`` (the action's share past the limit) and
        ``loose_fallback`` with ``d_range``.
    """
    _budgets(n_times, n_samples, n_candidates, n_d, seed, noise, refine)
    for name, v in (("max_loose", max_loose), ("short_weight", short_weight)):
        if not 0.0 <= float(v) <= 1.0:
            raise InvalidInputError(f"{name} must lie in [0, 1], got {v!r}")
    if not 0.0 <= float(undershoot) < math.pi:
        raise InvalidInputError(f"undershoot must lie in [0, pi) rad, got {undershoot!r}")
    d_set, lo, hi = _check(params, theta0, theta_d, forcing, d_set, window, delta)
    aims = _aims(float(theta0), float(theta_d), float(delta), float(undershoot), noise)
    t = np.linspace(lo, hi, int(n_times))
    info: dict[str, Any] = {}
    if d_range is None:
        e = release_rest_angles(params, theta0, d_set[:, None], forcing, t[None, :]) - theta_d
        rollouts = e.size
        cands = _candidates(t, e, d_set, delta, aims)
        cands = sorted(cands, key=lambda c: -(c["hi"] - c["lo"]))[: int(n_candidates)]
    else:
        cands, e, d_set, rollouts, limit = _continuous(
            params, theta0, theta_d, forcing, t, delta, noise, d_range, n_d, int(n_candidates),
            seed, d_set, float(max_loose), short_weight, aims)  # fmt: skip
        cands = sorted(cands, key=lambda c: -(c["hi"] - c["lo"]))[: int(n_candidates)] if (
            noise is None or noise.is_zero) else cands  # fmt: skip
        info = {"holding_limit": limit, "d_range": (float(d_set[0]), float(d_set[-1]))}
    common = {"theta0": float(theta0), "theta_d": float(theta_d), "delta": float(delta)}
    if not cands:
        k, m = np.unravel_index(int(np.nanargmin(np.abs(e))), e.shape)
        where = (f"d in {np.round(d_set * 1e3, 2).tolist()} mm" if d_range is None else
                 f"d in [{d_set[0] * 1e3:.2f}, {d_set[-1] * 1e3:.2f}] mm")  # fmt: skip
        return ReleaseAction(float(d_set[k]), float(t[m]), float(theta_d + e[k, m]), False,
                             rollouts=rollouts, reason=(
                                 f"no release in [{lo:.3f}, {hi:.3f}] s with {where} lands "
                                 f"within {math.degrees(delta):.2f} deg (nearest "
                                 f"{math.degrees(theta_d + e[k, m]):.2f} deg)"),
                             info=info, **common)  # fmt: skip
    if not refine:
        return _screened(params, theta0, theta_d, forcing, cands, delta, noise, seed, rollouts,
                         info, common, max_loose, short_weight)  # fmt: skip
    return _choose(params, theta0, theta_d, forcing, cands, delta, noise, n_samples, seed,
                   rollouts, info, common, max_loose, short_weight)  # fmt: skip


def _screened(params, theta0, theta_d, forcing, cands, delta, noise, seed, rollouts, info,
              common, max_loose, sw) -> ReleaseAction:  # fmt: skip
    """The choice of ``refine=False``: :func:`_choose`'s order (aimed within AIM_SHARE delta,
    the chance constraint, the score, the margin) on the candidates' grid estimates and screen
    scores (scored here where the search did not: a discrete ``d_set``)."""
    d_c = np.array([c["d"] for c in cands])
    t_c = np.array([c["t"] for c in cands])
    e_c = np.array([c["e"] for c in cands])
    margin = np.array([min(c["t"] - c["lo"], c["hi"] - c["t"]) for c in cands])
    aimed = np.abs(e_c) <= AIM_SHARE * delta
    aimed = aimed if aimed.any() else np.ones_like(aimed)
    prob, ok = None, np.ones(len(cands), bool)
    if noise is not None and not noise.is_zero:
        if sw == 0 and all("screen" in c for c in cands):  # the search's scores: hit rates
            rate = np.array([c["screen"] for c in cands])
        else:  # (with short_weight the score ranks, the hit rate is reported)
            val, rate = score(params, theta0, theta_d, forcing, d_c, t_c, delta, noise,
                              SCREEN_DRAWS, seed, sw)  # fmt: skip
            rollouts += rate.size * SCREEN_DRAWS
        if "holding_limit" in info:
            ok = loose_share(d_c, info["holding_limit"], noise.finger_distance) <= max_loose + 1e-12
            ok = ok if ok.any() else np.ones_like(ok)
        best = int(np.lexsort((-margin, -(rate if sw == 0 else val), ~ok, ~aimed))[0])
        prob = float(rate[best])
    else:
        best = int(np.lexsort((-margin, ~aimed))[0])
    c = cands[best]
    return ReleaseAction(
        float(d_c[best]), float(t_c[best]), float(theta_d + c["shift"] + e_c[best]),
        bool(abs(e_c[best]) <= delta), interval=(c["lo"], c["hi"]),
        margin=float(max(margin[best], 0.0)), success_probability=prob, rollouts=int(rollouts),
        info={"candidates": len(cands), "refined": False, **info}, **common)  # fmt: skip


def _choose(params, theta0, theta_d, forcing, cands, delta, noise, n_samples, seed, rollouts,
            info, common, max_loose=1.0, sw=0.0) -> ReleaseAction:  # fmt: skip
    """The crossing of every candidate's release time refined (two batched zooms,
    :mod:`jaxpivot.action._release_refine`; its nominal rest angle there computed in the
    Monte Carlo's call), then the likeliest success under
    ``noise`` (ties: the wider margin) among those within the chance constraint ``max_loose``
    (continuous d only; all of them when none is), or the widest margin without noise."""
    n_real = len(cands)  # (the stop model pads its lanes to a few bucket sizes itself)
    d_c = np.array([c["d"] for c in cands])
    aim_c = theta_d + np.array([c["shift"] for c in cands])
    t_c, slope = refine(params, theta0, forcing, d_c, aim_c, *(
        np.array([c[k] for c in cands]) for k in ("a", "b", "t")))  # fmt: skip
    rollouts += 2 * ZOOM * len(cands) + len(cands)
    margin = np.array([min(tc - c["lo"], c["hi"] - tc) for tc, c in zip(t_c, cands, strict=True)])
    robust = noise is not None and not noise.is_zero
    n = int(n_samples)
    # the nominal rest angles at t_c ride along in the Monte Carlo's call where its lanes stay
    # in the same compiled bucket (8 x 256 draws fill one: then a call of their own)
    fold = robust and lane_bucket(len(cands) * (n + 1)) == lane_bucket(len(cands) * n)
    if robust:
        val, rate, *nom = score(params, theta0, theta_d, forcing, d_c, t_c, delta, noise, n,
                                seed, sw, nominal=fold)  # fmt: skip
        rollouts += rate.size * n
    th_c = nom[0] if fold else release_rest_angles(params, theta0, d_c, forcing, t_c)
    e_c = th_c - aim_c
    # the nominal plan aims at its target: a candidate whose refined rest angle misses it by
    # more than AIM_SHARE * delta (a run without a crossing) is taken only when all do
    aimed = np.abs(e_c) <= AIM_SHARE * delta
    aimed = aimed if aimed.any() else np.ones_like(aimed)
    prob = None
    if robust:
        ok = np.ones(len(cands), bool)
        if "holding_limit" in info:
            loose = loose_share(d_c, info["holding_limit"], noise.finger_distance)
            ok = loose <= max_loose + 1e-12
            info = {**info, "loose_fallback": not ok.any()}
            ok = ok if ok.any() else np.ones_like(ok)
        best = int(np.lexsort((-margin, -val, ~ok, ~aimed))[0])
        prob = float(rate[best])
        if "holding_limit" in info:
            info["loose"] = float(loose[best])
    else:
        best = int(np.lexsort((-margin, ~aimed))[0])
    c = cands[best]
    aim = theta_d + c["shift"]
    if c["offset"] > 0:
        info = {**info, "aim": aim, "undershoot": float(c["offset"])}
    return ReleaseAction(
        float(d_c[best]), float(t_c[best]), float(aim + e_c[best]),
        bool(abs(e_c[best]) <= delta), interval=(c["lo"], c["hi"]),
        margin=float(max(margin[best], 0.0)), sensitivity=float(slope[best]),
        success_probability=prob, rollouts=int(rollouts),
        info={"candidates": n_real, **info}, **common)  # fmt: skip
