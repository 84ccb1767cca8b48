"""The on-line loop's station pivots as real motions under the braking stop model (issue 28,
part 4): what :func:`jaxpivot.sim.executor.execute_online` runs for a braking plan.

The arm carries the object along the plan's joint path up to its first pivot, split at the
stations (:func:`~jaxpivot.sim.executor.stations_along`), and comes to rest at each:

1. **The motion into a station** (:func:`station_motions`, one per station, shared by all
   runs): the path from the previous station (the path's start for the first) to this one,
   timed rest to rest by the timing law within the joint velocity, acceleration and effort
   limits (a station whose motion needs more torque than allowed is refused, with the timing
   law's reason), its release window (:func:`jaxpivot.timing.release_family.release_window`)
   and its forcing table (:func:`jaxpivot.task.braking.forcing_table`).
2. **The release of each run** (:func:`station_release`): the release solver of the plan
   (:func:`jaxpivot.action.release.solve_release` with the plan's finger-distance choice and
   its robust choice under the run's noise model without friction error), from the run's
   reading to theta_d with the run's **current estimate** of mu and sigma_k; then the
   carrying grip's check up to the release, the path checked with the object at the reading
   (every ``_PATH_CHECKS``-th point), the swing checked for collisions with the arm where it
   is (:func:`jaxpivot.task.braking.pivot_with_braking`'s checks).
3. **Or a re-pivot motion at the station**: grip, back-off and return with a release during
   its braking (:mod:`jaxpivot.task.repivot`), planned once per perceived-angle bin and
   station (:class:`jaxpivot.sim.braking_correction.BrakingCorrections` from the station's
   pose), its release solved again with the run's estimate: where the path's braking cannot
   land the run (it turns the object the wrong way, too little, or a check fails), or where
   the re-pivot's estimated success probability beats the path's (a short piece of path
   between two stations gives little speed: only a loose grip lands from it, which the
   finger error may drop).
4. **Execution** (:func:`jaxpivot.sim.braking_correction.execute_release`, all runs of one
   motion in one call): the true object from its true angle, with the run's executed errors
   (finger distance, release time, speed and direction of the arm from the release on,
   friction spread).
5. **The trial the estimator learns from**: a stop-model trial (:mod:`jaxpivot.fit.trials`:
   the reading before, the commanded d, gravity at the release, the pivot point's velocity
   along r_perp and r_hat at the reading and the gripper's rate about the plane normal at the
   release, t_brake = the arm's time from the release to rest), which
   :class:`jaxpivot.fit.online.OnlineEstimator` fits with the uniform line brake of
   :mod:`jaxpivot.fit._predict`: the estimator's model of a braking, not the timing law's
   braking profile itself.

Angles in rad, lengths in m, times in s; world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from jaxpivot.errors import InvalidInputError

__all__ = ["PATH", "REPIVOT", "BrakingStations", "StationMotion", "StationRelease",
           "online_context", "station_motions", "station_release", "stop_trial"]

PATH, REPIVOT = 1, 2  # how a run pivoted at a station (0: it did not)
_MIN_BRAKE = 1e-3  # s: the shortest t_brake of a trial (a release at the arm's rest)
_PATH_CHECKS = 12  # points of a station's path checked with the object at the run's reading


@dataclasses.dataclass(frozen=True, eq=False)
class StationMotion:
    """The arm's motion into one station (module docstring, step 1).

    Attributes:
        index: the station's point on the plan's joint path. q: its pose, (n,) rad.
        path: the joint path from the previous station, (N, n) rad.
        trajectory: its rest-to-rest trajectory (None when refused).
        forcing: the trajectory's Forcing table from the window's start (None when refused).
        window: (lo, hi), s on the trajectory's clock: the release times to choose from.
        reason: why the station was refused ("" when planned).
    """

    index: int
    q: np.ndarray
    path: np.ndarray
    trajectory: Any = None
    forcing: Any = None
    window: tuple[float, float] = (math.nan, math.nan)
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.trajectory is not None


class StationRelease(NamedTuple):
    """One run's release at a station: the solver's :class:`~jaxpivot.action.release.
    ReleaseAction` (``d`` m, ``t_release`` s, predicted ``theta_f`` rad under the run's
    estimate), the motion's trajectory and forcing, the release window (s) and ``kind``
    (PATH or REPIVOT)."""

    action: Any
    trajectory: Any
    forcing: Any
    window: tuple[float, float]
    kind: int


def station_motions(ctx, plan, stations) -> tuple[StationMotion, ...]:
    """The motion into each of ``stations`` (their ``index`` on ``plan``'s joint path up to
    its first pivot, increasing) under ``ctx``'s robot, limits and timing options."""
    from jaxpivot.task._context import CandidateFailed, timed_path
    from jaxpivot.task.braking import _release_window, executed_motion, forcing_table

    piv = plan.pivots[0]
    path = np.concatenate([np.asarray(s.path, float) for s in plan.segments[: piv.segment + 1]])
    idx = [int(s.index) for s in stations]
    if any(i < 0 or i >= len(path) for i in idx) or np.any(np.diff(idx) <= 0):
        raise InvalidInputError(f"braking stations need increasing indices on the plan's path "
                                f"(0..{len(path) - 1}), got {idx} (use stations_along)")
    out, prev = [], 0
    for i in idx:
        piece = path[prev: i + 1]
        prev = i
        m = StationMotion(i, path[i].copy(), piece)
        if len(piece) < 2:
            out.append(dataclasses.replace(m, reason="no motion into the station"))
            continue
        try:
            traj = timed_path(ctx, piece, 0.0, "on-line station (rest to rest)",
                              require="the motion into the station: ")  # fmt: skip
            lo, hi, _ = _release_window(ctx.robot, traj, ctx.robot.finger_delay)
            forcing = forcing_table(ctx.robot, executed_motion(ctx.robot, traj), lo)
        except CandidateFailed as e:
            out.append(dataclasses.replace(m, reason=str(e)))
            continue
        out.append(dataclasses.replace(m, trajectory=traj, forcing=forcing, window=(lo, hi)))
    return tuple(out)


def _checked_release(ctx, traj, forcing, window, theta: float, kind: int) -> StationRelease:
    """The release solver on one motion with ``ctx.params`` (the run's estimate), then the
    grip and swing checks; raises CandidateFailed with the reason."""
    from jaxpivot.pivot.stop import stop_trace
    from jaxpivot.task.braking import _check_swing, _hold, _release

    act = _release(ctx, theta, forcing, window)
    _hold(ctx, traj, theta, act.t_release)
    t, th, _ = stop_trace(ctx.params, theta, act.d, forcing, act.t_release)
    _check_swing(ctx, traj, np.asarray(t, float), np.asarray(th, float))
    return StationRelease(act, traj, forcing, tuple(window), kind)


def _path_free(ctx, path, theta: float) -> None:
    """The station's path with the object held at ``theta``: raises CandidateFailed where a
    checked point collides."""
    from jaxpivot.task._context import CandidateFailed

    idx = np.unique(np.linspace(0, len(path) - 1, _PATH_CHECKS).round().astype(int))
    for i in idx:
        if not ctx.checker.is_free(path[i], object_angle=float(theta)):
            raise CandidateFailed(f"the path into the station collides with the object at "
                                  f"{math.degrees(theta):.1f} deg")  # fmt: skip


def station_release(ctx, motion: StationMotion, repivots, theta: float,
                    params) -> StationRelease:  # fmt: skip
    """Run's release at a station (module docstring, steps 2 and 3) from the reading
    ``theta`` (rad) with the run's estimate ``params``: on the path's braking, or on the
    re-pivot motion of ``repivots`` (a BrakingCorrections at the station's pose; None: none)
    where the path's release fails or the re-pivot's estimated success probability is the
    higher (its bin's, then the run's own; without noise, the path's release when it lands).
    Raises CandidateFailed naming both reasons when neither lands."""
    from jaxpivot.task._context import CandidateFailed

    if not motion.ok:
        raise CandidateFailed(motion.reason)
    run = dataclasses.replace(ctx, params=params)
    path, why = None, ""
    try:
        _path_free(run, motion.path, theta)
        path = _checked_release(run, motion.trajectory, motion.forcing, motion.window, theta,
                                PATH)  # fmt: skip
    except CandidateFailed as e:
        why = f"on the path: {e}"
    if repivots is None or (path is not None and _probability(path.action) is None):
        if path is None:
            raise CandidateFailed(why)
        return path
    key = int(repivots.bin_of(np.array([theta]))[0])
    rp = repivots.motion(key)
    if rp is None or (path is not None and not rp.success_probability > _probability(
            path.action)):  # fmt: skip
        if path is None:
            raise CandidateFailed(f"{why}; re-pivot: {repivots.motions[key]}")
        return path
    try:
        rel = _checked_release(run, rp.segments[rp.release_index].trajectory, rp.forcing,
                               rp.window, theta, REPIVOT)  # fmt: skip
    except CandidateFailed as e:
        if path is None:
            raise CandidateFailed(f"{why}; re-pivot: {e}") from None
        return path
    if path is not None and not _probability(rel.action) > _probability(path.action):
        return path
    return rel


def _probability(act) -> float | None:
    """A release's estimated success probability (None: chosen without noise)."""
    p = act.success_probability
    return None if p is None else float(p)


def stop_trial(robot, rel: StationRelease, theta: float) -> dict:
    """The stop-model trial's conditions of a release (module docstring, step 5) as keywords
    of :meth:`jaxpivot.fit.online.OnlineEstimator.update` besides theta0, d and theta_f:
    ``g_p`` (m/s^2), ``alpha`` (rad), ``v_perp``, ``v_radial`` (m/s), ``omega_g`` (rad/s),
    ``t_brake`` (s) at the release of the reference trajectory, ``theta`` the reading (rad).
    A release at the trajectory's end gets ``_MIN_BRAKE``: the arm is at rest there (v = 0,
    omega_g = 0), so the trial is the release in a gripper at rest whatever t_brake is."""
    from jaxpivot.arm.motion import gripper_motion

    t = float(rel.action.t_release)
    q, qd, qdd = rel.trajectory.sample([t])
    mo = gripper_motion(robot, q, qd, qdd)
    R, v = mo.R[0], mo.velocity[0]
    r_perp = R @ np.array([-math.sin(theta), math.cos(theta), 0.0])
    r_hat = R @ np.array([math.cos(theta), math.sin(theta), 0.0])
    g_p, alpha = robot.gravity_in_plane(q[0])
    t_brake = max(float(rel.trajectory.duration) - t, _MIN_BRAKE)
    return {"g_p": float(g_p), "alpha": float(alpha), "v_perp": float(v @ r_perp),
            "v_radial": float(v @ r_hat), "omega_g": float(mo.omega[0] @ R[:, 2]),
            "t_brake": t_brake}  # fmt: skip


def online_context(plan, scene, noise, params=None):
    """The braking loop's planning context: :func:`jaxpivot.task.repivot.repivot_context` of
    ``plan`` (its scene, object and finger distances; aiming at theta_d) with the releases
    robust under ``noise`` without its friction error (the estimate stands for it), or the
    nominal choice where ``noise`` has no error; ``params``: the nominal object (default the
    plan's)."""
    from jaxpivot.task.repivot import repivot_context

    ctx = repivot_context(plan, scene, params=params)
    robust = noise.replace(friction=0.0)
    ctx.action_options["noise"] = None if robust.is_zero else robust
    return ctx


@dataclasses.dataclass(eq=False)
class BrakingStations:
    """The braking station pivots of one on-line run set (module docstring): the shared
    motions, the re-pivot motions planned so far, and the runs' releases at the station in
    progress (the loop's step: ``choose``, ``execute``, ``record``, ``learn``).

    Attributes:
        ctx: the planning context (the plan's scene, robot, finger distances; the release's
            noise model), its ``params`` the nominal object. motions: one
            :class:`StationMotion` per station. repivots: per station a
            :class:`~jaxpivot.sim.braking_correction.BrakingCorrections` at its pose (None
            where the station was refused). releases: the current station's
            :class:`StationRelease` per run (None: no pivot). refused: the current station's
            lines for the runs refused (the station's own reason first where it was).
    """

    ctx: Any
    motions: tuple[StationMotion, ...]
    repivots: tuple
    releases: list = dataclasses.field(default_factory=list)
    refused: tuple = ()
    stop_model: str = "braking"

    @classmethod
    def build(cls, plan, stations, ctx, delta: float, theta_d: float) -> BrakingStations:
        """The stations' motions under ``ctx``; ``theta_d`` (rad) must be its scene's aim."""
        from jaxpivot.sim.braking_correction import BrakingCorrections

        if not math.isclose(float(theta_d), float(ctx.scene.theta_d), abs_tol=1e-12):
            raise InvalidInputError(f"theta_d = {theta_d!r} rad is not the plan's scene's "
                                    f"{ctx.scene.theta_d!r} rad (the braking loop's aim)")
        motions = station_motions(ctx, plan, stations)
        theta_d = float(ctx.scene.theta_d)
        reps = tuple(BrakingCorrections(plan, ctx, theta_d, float(delta), m.q) if m.ok
                     else None for m in motions)  # fmt: skip
        return cls(ctx, motions, reps)

    def choose(self, k: int, st, go, reading, mu, sigma_k) -> np.ndarray:
        """Each going run's release at station ``k`` from its reading (rad, (n,)) with its
        estimate (mu, sigma_k, (n,)); returns the mask of the runs that have one."""
        from jaxpivot.task._context import CandidateFailed

        out: list = [None] * len(reading)
        m = self.motions[k]
        why: list[str] = [] if m.ok else [f"station {k + 1}: {m.reason}"]
        base = self.ctx.params
        for i in np.flatnonzero(go) if m.ok else ():
            p = base.replace(mu=float(mu[i]), sigma_k=float(sigma_k[i]))
            try:
                out[i] = station_release(self.ctx, m, self.repivots[k], float(reading[i]), p)
            except CandidateFailed as e:
                why.append(f"run {i} from {math.degrees(reading[i]):.2f} deg: {e}")
        self.releases, self.refused = out, tuple(why)
        return np.array([r is not None for r in out], bool)

    def execute(self, true_params, noise, e, theta_true, reading=None, st=None) -> np.ndarray:
        """The true objects' rest angles (rad, (n,)) after the current releases (None:
        unchanged) with their errors ``e`` (a NoiseSample of all n runs); NaN where dropped.
        The runs of one motion are executed in one call."""
        from jaxpivot.sim._errors import perturbed
        from jaxpivot.sim.braking_correction import _subset, execute_release

        rels = self.releases
        theta = np.asarray(theta_true, float).copy()
        params = perturbed(true_params, e.mu_factor, e.sigma_k_factor, noise.friction)
        groups: dict[int, list[int]] = {}
        for i, r in enumerate(rels):
            if r is not None:
                groups.setdefault(id(r.forcing), []).append(i)
        for lanes in map(np.asarray, groups.values()):
            sub = _subset(params, lanes, theta.shape[0])
            ek = dataclasses.replace(e, **{f.name: np.asarray(getattr(e, f.name))[lanes]
                                           for f in dataclasses.fields(e)
                                           if getattr(e, f.name) is not None})  # fmt: skip
            d = np.array([rels[i].action.d for i in lanes])
            t = np.array([rels[i].action.t_release for i in lanes])
            theta[lanes], _ = execute_release(sub, theta[lanes], d, rels[lanes[0]].forcing, t,
                                              ek)  # fmt: skip
        return theta

    def record(self, rec, motion, k: int, go_ok) -> None:
        """The current releases into the loop's (n, K) records, column ``k``."""
        for i in np.flatnonzero(go_ok):
            r = self.releases[i]
            rec["d"][i, k], rec["t_release"][i, k] = r.action.d, r.action.t_release
            rec["predicted"][i, k], motion[i, k] = r.action.theta_f, r.kind

    def learn(self, est, mask, before, after, mu_out, sk_out, st=None) -> None:
        """Add each masked run's stop-model trial (:func:`stop_trial`) to its estimator and
        write the new mu, sigma_k in place."""
        for i in np.flatnonzero(mask):
            r = self.releases[i]
            trial = stop_trial(self.ctx.robot, r, float(before[i]))
            g_p, alpha = trial.pop("g_p"), trial.pop("alpha")
            p = est[i].update(float(before[i]), None, float(r.action.d), g_p, alpha,
                              float(after[i]), **trial)  # fmt: skip
            mu_out[i], sk_out[i] = float(p.mu), float(p.sigma_k)
