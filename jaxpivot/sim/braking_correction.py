"""Corrective re-pivots of a braking plan, planned as real motions and executed for many draws.

A plan whose last pivot uses the braking stop model ends at rest at ``q_stop``. Where the
camera's reading misses theta_d, a re-pivot (:mod:`jaxpivot.task.repivot`: grip, back-off,
return with a release during its braking) turns the object back from wherever it lies, past
gravity's balance point included. Planning one motion per Monte Carlo draw would cost seconds
each, so the draws share motions:

* **Bins.** The perceived error e = theta - theta_d is cut into bins on each side of theta_d:
  ``bin_width`` rad wide up to ``FINE_SPAN``, ``FAR_WIDTH`` beyond (far misses, e.g. an object
  fallen past gravity's balance point, are rare and each bin costs a plan); one re-pivot is
  planned from each bin's centre
  (lazily, for the bins some draw needs, and cached with the plan): its path, rest-to-rest
  timing, forcing table and robust release (d, t_release) under the simulation's noise model.
* **Per draw.** Each draw keeps its bin's motion and finger distance and gets its own release
  time: the one at which the stop model lands the object from the draw's own perceived angle
  on theta_d (a batched grid over the release window, then secant steps; all draws of a bin in
  one call of :func:`jaxpivot.pivot.stop.stop_swing`).
* **Execution.** With the first shot's error sources (as ``simulate`` executes a braking
  pivot): the true angle differs from the perceived one by the reading's error, the fingers
  reach ``d + e_d`` ``e_release`` s late, the arm runs ``1 + e_speed`` times faster from the
  release point on and its acceleration turns by ``e_dir``, friction scaled per draw.

A bin whose re-pivot cannot be planned (no line, no landing release) is recorded with its
reason and its draws are not corrected. Angles in rad, times in s, lengths in m.
"""

from __future__ import annotations

import dataclasses
import math
import weakref
from typing import NamedTuple

import numpy as np

from jaxpivot.errors import TaskInfeasibleError
from jaxpivot.sim._errors import p_within
from jaxpivot.sim._errors import perturbed as _perturbed

__all__ = ["BIN_WIDTH", "BrakingActions", "BrakingCorrections", "braking_corrections",
           "execute_release"]

BIN_WIDTH = math.radians(1.0)  # perceived-angle bins sharing one re-pivot motion, rad (2 deg: exp3
# 96.2 % full strategy at seed 0 against 97.1 % at 1 deg; the motions are planned per bin)
FINE_SPAN = math.radians(12.0)  # |theta - theta_d| up to which bins are BIN_WIDTH wide, rad
FAR_WIDTH = math.radians(8.0)  # width of the bins beyond, rad
_GRID = 24  # release times of the per-draw grid
_SECANT = 4  # secant refinements of each draw's release time
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class BrakingActions(NamedTuple):
    """The re-pivot of each of m draws (:meth:`BrakingCorrections.solve`), (m,) arrays.

    ``key``: the bin (signed int, 0: no re-pivot); ``d`` (m), ``t_release`` (s, return segment
    clock); ``feasible``: a motion exists and the nominal landing is within delta;
    ``theta_f``: nominal rest angle, rad; ``probability``: the bin's estimated success
    probability (NaN where none)."""

    key: np.ndarray
    d: np.ndarray
    t_release: np.ndarray
    feasible: np.ndarray
    theta_f: np.ndarray
    probability: np.ndarray


def execute_release(params, theta_true, d, forcing, t_release, e) -> tuple[np.ndarray, np.ndarray]:
    """The stop model's execution of releases under one draw's errors ``e`` (a
    :class:`~jaxpivot.action.noise.NoiseSample` of the lanes): the fingers reach ``d + e.d`` (m)
    ``e.release_time`` s late, the arm runs ``1 + e.speed`` times faster from the release point
    on, its acceleration turns by ``e.direction``. ``params`` carry the lanes' friction.
    Returns (rest angles rad, Regime codes), (m,) each; NaN where the fingers open past d0
    (the object drops)."""
    from jaxpivot.action.release import scaled_time
    from jaxpivot.pivot.stop import stop_swing

    k = 1.0 + np.asarray(e.speed, float)
    t = np.maximum(scaled_time(forcing, t_release, k) + e.release_time, forcing.t0)
    dd = np.asarray(d, float) + e.d
    held = dd < float(np.min(np.asarray(params.d0, float)))
    res = stop_swing(params, theta_true, np.where(held, dd, np.asarray(d, float)), forcing, t,
                     speed_scale=k, turn=e.direction, host=True)  # fmt: skip
    theta = np.where(held, np.asarray(res.theta_f, float), np.nan)
    return theta, np.where(held, np.asarray(res.regime), -1)


@dataclasses.dataclass(eq=False)
class BrakingCorrections:
    """Re-pivots of one braking plan (module docstring); ``motions`` fills as bins are used.

    Attributes:
        plan: the plan. ctx: the re-pivots' planning context (its scene, robot, noise).
        theta_d, delta: rad. bin_width: the near bins' width, rad. q_stop: the stop pose,
            (n,) rad.
        motions: bin -> :class:`jaxpivot.task.repivot.Repivot`, or the reason (str) none planned.
        turns: the turned poses the bins' re-pivots may use
            (:func:`jaxpivot.task.repivot_turn.stop_pose_turns`, listed on first use).
        won: the label of the first turn that won a bin (tried first, and alone, by the
            bins planned after it).
    """

    plan: object
    ctx: object
    theta_d: float
    delta: float
    q_stop: np.ndarray
    bin_width: float = BIN_WIDTH
    motions: dict = dataclasses.field(default_factory=dict)
    turns: list | None = None  # the turned poses a bin's re-pivot may try (None: not yet listed)
    won: str | None = None  # the label of the first turn that won a bin

    def _edges(self) -> np.ndarray:
        """Bin edges of |theta - theta_d|, rad: 0, w, 2 w, ... up to FINE_SPAN, then FAR_WIDTH
        apart up to beyond 2 pi."""
        fine = np.arange(0.0, FINE_SPAN - 1e-12, self.bin_width)
        start = fine[-1] + self.bin_width
        return np.concatenate([fine, np.arange(start, 2 * math.pi + FAR_WIDTH, FAR_WIDTH)])

    def bin_of(self, theta) -> np.ndarray:
        """The signed bin (int, (m,)) of perceived angles ``theta`` (rad): the sign of theta -
        theta_d times 1 + the index of the bin that holds |theta - theta_d|."""
        e = np.asarray(theta, float) - self.theta_d
        s = np.where(e >= 0, 1, -1)
        edges = self._edges()
        m = np.searchsorted(edges, np.abs(np.nan_to_num(e)), side="right") - 1
        return s * (1 + np.minimum(m, len(edges) - 2))  # beyond the last edge: the last bin

    def centre(self, key: int) -> float:
        """The perceived angle a bin's motion is planned from, rad."""
        edges = self._edges()
        m = abs(int(key)) - 1
        return self.theta_d + np.sign(key) * 0.5 * (edges[m] + edges[m + 1])

    def motion(self, key: int):
        """The bin's :class:`~jaxpivot.task.repivot.Repivot` (planned once), or None.

        Turned poses (:mod:`jaxpivot.task.repivot_turn`) are tried beside the stop pose's
        own re-pivots; once one wins a bin, later bins try that one alone (each turn costs a
        re-pivot's planning: measured, trying two more turns per bin doubled exp2's
        corrections' planning time and gained nothing: 97.7 % against 98.0 %), and the
        others only where nothing plans with it."""
        from jaxpivot.task.repivot import plan_repivot
        from jaxpivot.task.repivot_turn import stop_pose_turns

        key = int(key)
        if key not in self.motions:
            if self.turns is None:
                self.turns = stop_pose_turns(self.ctx, self.q_stop)
            every = self.turns
            first = every if self.won is None else [t for t in every if t.label == self.won]
            theta = self.centre(key)
            try:
                try:
                    rp = plan_repivot(self.ctx, self.q_stop, theta, turns=first)
                except TaskInfeasibleError:
                    if len(first) == len(every):
                        raise
                    rp = plan_repivot(self.ctx, self.q_stop, theta,
                                      turns=[t for t in every if t.label != self.won])
            except TaskInfeasibleError as e:
                self.motions[key] = str(e)
            else:
                self.motions[key] = rp
                if rp.turn is not None and self.won is None:
                    self.won = rp.turn[0]
        m = self.motions[key]
        return None if isinstance(m, str) else m

    def solve(self, perceived, active) -> BrakingActions:
        """Each active draw's re-pivot from its perceived angle (rad, (m,)); see the module
        docstring. Inactive draws get key 0, NaN action."""
        th = np.asarray(perceived, float)
        act = np.asarray(active, bool) & np.isfinite(th)
        m = th.shape[0]
        key = np.where(act, self.bin_of(th), 0)
        d, t = np.full(m, np.nan), np.full(m, np.nan)
        tf, prob = th.copy(), np.full(m, np.nan)
        for k in np.unique(key[key != 0]):
            lanes = np.flatnonzero(key == k)
            rp = self.motion(int(k))
            if rp is None:
                key[lanes] = 0
                continue
            d[lanes] = rp.pivot.d
            t[lanes], tf[lanes] = self._release_times(rp, th[lanes])
            prob[lanes] = rp.success_probability
        feas = (key != 0) & (np.abs(tf - self.theta_d) <= self.delta)
        return BrakingActions(key, d, t, feas, tf, prob)

    def _release_times(self, rp, theta) -> tuple[np.ndarray, np.ndarray]:
        """Release times (s) landing each perceived angle (rad, (m,)) on theta_d with the
        motion's d, and their nominal rest angles (rad): the grid crossing nearest the
        motion's own release time, then secant steps inside the window."""
        from jaxpivot.action.release import release_rest_angles

        p, f, d = self.ctx.params, rp.forcing, float(rp.pivot.d)
        lo, hi = rp.window
        grid = np.linspace(lo, hi, _GRID)
        e = release_rest_angles(p, theta[:, None], d, f, grid[None, :]) - self.theta_d
        e = np.nan_to_num(e, nan=np.inf)
        cross = (np.sign(e[:, :-1]) != np.sign(e[:, 1:])) & np.isfinite(e[:, :-1] + e[:, 1:])
        dist = np.abs(0.5 * (grid[:-1] + grid[1:]) - rp.pivot.stop.t_release)
        j = np.argmin(np.where(cross, dist[None, :], np.inf), axis=1)
        has = cross[np.arange(len(theta)), j]
        best = np.argmin(np.abs(e), axis=1)
        a, b = np.where(has, j, best), np.where(has, j + 1, np.minimum(best + 1, _GRID - 1))
        ta, tb = grid[a], grid[b]
        ea, eb = e[np.arange(len(theta)), a], e[np.arange(len(theta)), b]
        for _ in range(_SECANT):
            ok = has & (ea != eb) & np.isfinite(ea) & np.isfinite(eb)
            tn = np.where(ok, tb - eb * (tb - ta) / np.where(ok, eb - ea, 1.0), tb)
            tn = np.clip(tn, lo, hi)
            en = release_rest_angles(p, theta, d, f, tn) - self.theta_d
            ta, ea = np.where(ok, tb, ta), np.where(ok, eb, ea)
            tb, eb = np.where(ok, tn, tb), np.where(ok, en, eb)
        use_b = np.abs(np.nan_to_num(eb, nan=np.inf)) <= np.abs(np.nan_to_num(ea, nan=np.inf))
        t = np.where(use_b, tb, ta)
        return t, self.theta_d + np.where(use_b, eb, ea)

    def step(self, j: int, theta_true, perceived, *, params, noise, draw, theta_d, delta,
             trigger, seed, swing_options=None):  # fmt: skip
        """Correction ``j`` of ``simulate`` (as :meth:`CorrectionPlan.step`): where the reading
        misses theta_d by more than ``trigger`` and the bin's estimated success probability
        beats the probability that the object is within ``delta`` already, the draw's
        re-pivot is executed with fresh errors (``draw()``). ``seed``, ``swing_options``:
        unused (the releases' Monte Carlo ran when the bins' motions were planned). Returns
        (true angles, perceived angles, executed mask, record entries), (n,) each."""
        need = np.isfinite(perceived) & (np.abs(perceived - theta_d) > trigger)
        act = self.solve(perceived, need)
        sure = p_within(perceived - theta_d, delta, noise.final_reading_std)
        need = need & act.feasible & (np.nan_to_num(act.probability, nan=-1.0) > sure)
        e = draw()
        true_params = _perturbed(params, e.mu_factor, e.sigma_k_factor, noise.friction)
        theta_true, regime = self.execute(true_params, theta_true, act, need, e)
        rec = {f"repivot{j}_d": np.where(need, act.d + e.d, np.nan),
               f"repivot{j}_omega0": np.full(need.shape, np.nan),  # no single omega0
               f"repivot{j}_t_release": np.where(need, act.t_release, np.nan),
               f"repivot{j}_bin": np.where(need, act.key, 0),
               f"repivot{j}_regime": regime, f"repivot{j}_feasible": act.feasible}  # fmt: skip
        e = draw()
        return theta_true, np.where(need, theta_true + e.theta_f, perceived), need, rec

    def execute(self, params, theta_true, acts: BrakingActions, mask, e):
        """Execute the masked draws' re-pivots with their errors ``e`` (a NoiseSample of all
        m draws; ``params`` with (m,) friction arrays or scalars). Returns (rest angles rad,
        Regime codes), (m,): unchanged angle and -1 where not executed."""
        theta = np.asarray(theta_true, float).copy()
        regime = np.full(theta.shape[0], -1)
        for k in np.unique(acts.key[mask]):
            lanes = np.flatnonzero(mask & (acts.key == k))
            rp = self.motion(int(k))
            sub = _subset(params, lanes, theta.shape[0])
            ek = dataclasses.replace(e, **{f.name: np.asarray(getattr(e, f.name))[lanes]
                                           for f in dataclasses.fields(e)})  # fmt: skip
            theta[lanes], regime[lanes] = execute_release(
                sub, theta[lanes], acts.d[lanes], rp.forcing, acts.t_release[lanes], ek)
        return theta, regime


def _subset(params, lanes, m: int):
    """``params`` with every (m,) array field cut to ``lanes``."""
    fields = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    cut = {k: np.asarray(v)[lanes] for k, v in fields.items()
           if v is not None and np.ndim(v) > 0 and np.shape(v)[0] == m}  # fmt: skip
    return params.replace(**cut) if cut else params


def braking_corrections(plan, scene=None, *, params=None, delta: float, noise=None):
    """The :class:`BrakingCorrections` of ``plan`` (cached per plan, scene, params, delta and
    noise): ``scene`` (default ``plan.scene_data``), the planning object ``params`` (default the
    plan's), releases chosen robustly under ``noise`` (default ``NoiseModel.paper()``)."""
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.errors import InvalidInputError
    from jaxpivot.task.repivot import repivot_context

    scene = plan.scene_data if scene is None else scene
    if scene is None:
        raise InvalidInputError(f"plan for {plan.scene!r} carries no scene (Plan.scene_data): "
                                "its braking re-pivots need one; pass scene=")  # fmt: skip
    noise = NoiseModel.paper() if noise is None else noise
    key = (id(scene), None if params is None else repr(params.to_dict()), float(delta),
           repr(noise.to_dict()))  # fmt: skip
    per_plan = _CACHE.setdefault(plan, {})
    if key not in per_plan:
        ctx = repivot_context(plan, scene, noise=noise, params=params)
        piv = plan.pivots[-1]
        per_plan[key] = BrakingCorrections(plan, ctx, float(piv.theta_d), float(delta),
                                           np.asarray(piv.q_stop, float))  # fmt: skip
    return per_plan[key]
