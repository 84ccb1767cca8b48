"""The release on each member of a timing family, and the robust choice among them.

Under the braking stop model every rest-to-rest timing of the family
(:mod:`jaxpivot.timing.release_family`: the time optimum and its cruises at shares of the peak
speed) gets its release (d, t_release) from :func:`jaxpivot.action.release.solve_release`,
over the window from ``LEAD`` s before the last instant at the peak pivot-point speed to the
arm's rest, robust to the scene's noise model. With more than one member the members are only
ranked by a cheap screen (``SCREEN``'s budgets); the one tried is solved again in full
(:func:`_final`). The likeliest success comes first; the family's estimates go in
``action.info``.

Angles in rad, lengths in m, times in s from the segment start.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, NamedTuple

from jaxpivot.task._context import CandidateFailed, PlanningContext, servo_reserve
from jaxpivot.task.forcing_tables import executed_motion, forcing_table

LEAD = 0.1  # s before the last instant at the peak speed where the release window opens
# the release solver's budgets when it only ranks the family's members (the one tried first
# is solved again in full): 16 distances x 32 times, 64 draws, 4 candidates, ranked on the
# screen's own scores (no refinement, no further Monte Carlo: solve_release's refine=False)
SCREEN = {"n_d": 16, "n_times": 32, "n_samples": 64, "n_candidates": 4, "refine": False}


def screen_options(ctx: PlanningContext) -> dict:
    """``ctx``'s release-solver options with the screen's budgets (``SCREEN``)."""
    return {**ctx.action_options, **SCREEN}


def release_floor(ctx: PlanningContext) -> float:
    """The earliest release on a pivot segment's clock, s: ``ctx.release_floor``, else the
    robot's finger delay (the fingers commanded at the segment's start at the earliest)."""
    return float(ctx.robot.finger_delay if ctx.release_floor is None else ctx.release_floor)


def _release_window(robot, traj, finger_delay: float) -> tuple[float, float, float]:
    """(lo, hi, t_peak), s: release times from LEAD s before the last instant at the peak
    pivot speed (the end of a cruise) to the end; never before the finger command could be
    sent (``finger_delay``; :func:`jaxpivot.timing.release_family.release_window`)."""
    from jaxpivot.errors import TimingInputError
    from jaxpivot.timing.release_family import release_window

    try:
        return release_window(robot, traj, finger_delay, LEAD)
    except TimingInputError as e:
        raise CandidateFailed(str(e)) from None


def _release(ctx: PlanningContext, theta0: float, forcing, window, screen: bool = False,
             traj=None):
    """The release on ``forcing`` over ``window`` (s); with ``screen`` a cheap one (SCREEN's
    budgets) that only ranks the timing family's members. With ``traj`` (the reference the
    table's motion executes) and not ``screen``, a noise model's tracking errors are drawn
    through the robot file's controller (:mod:`jaxpivot.task.tracking_tables`). Raises
    CandidateFailed."""
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.action.release import solve_release
    from jaxpivot.task.tracking_tables import tracked_noise

    ctx.stages.step("release (screen)" if screen else "release")
    integ = ctx.scene.integration
    options = screen_options(ctx) if screen else dict(ctx.action_options)
    noise = options.pop("noise", NoiseModel.paper())
    if traj is not None and not screen:
        noise = tracked_noise(ctx.robot, traj, forcing, noise,
                              lambda tr, t0: forcing_table(ctx.robot, tr, t0, bucket=False))
    t0 = time.perf_counter()
    try:
        act = solve_release(ctx.params, theta0, ctx.scene.theta_d, forcing, d_set=integ.d_set,
                            window=window, delta=integ.delta, noise=noise, seed=ctx.seed,
                            **options)  # fmt: skip
    finally:
        ctx.timings.action += time.perf_counter() - t0
    if not act.feasible:
        raise CandidateFailed(act.reason)
    return act


class FamilyRelease(NamedTuple):
    """The release solved on one timing of the family (:mod:`jaxpivot.timing.release_family`)."""

    share: float  # the cruise cap, share of the time optimum's peak speed (1: the optimum)
    trajectory: Any  # the member's rest-to-rest Trajectory
    forcing: Any  # its Forcing table from the release window's start
    action: Any  # the ReleaseAction solved on it (info["speed_share"], info["family"])
    t_peak: float  # s: the last instant at the peak pivot speed
    window: tuple[float, float] = (math.nan, math.nan)  # s: the release window
    screened: bool = False  # the action is the screen's (solve again before use)
    brake: float = 1.0  # the braking's share of the limits' room (1: time-optimal)


def _member(share: float, brake: float = 1.0) -> str:
    """The family member named in a reason."""
    out = "the time optimum" if share >= 1.0 else f"a cruise at {share:.2f} of its peak speed"
    return out if brake >= 1.0 else f"{out}, braking at {brake:.2f} of the limits"


def _family_releases(ctx: PlanningContext, path, theta0: float, optimum,
                     reasons: list[str]) -> tuple[list[FamilyRelease], tuple]:  # fmt: skip
    """The release solved on every timing of the family (``ctx.speed_shares``), the likeliest
    success first (the widest margin without noise; the optimum first on ties); the family's
    (share, success probability) pairs go in each action's ``info["family"]``. With more than
    one member the ranking is the screen's (cheap solves, ``SCREEN``; ``screened`` set: see
    :func:`_final`). Members whose release fails append their reason to ``reasons``."""
    from jaxpivot.timing.release_family import timing_family

    ctx.stages.step("timing (release speeds)")
    t0 = time.perf_counter()
    members = timing_family(ctx.robot, path, ctx.speed_shares, brakes=ctx.brake_shares,
                            optimum=optimum, n_grid=ctx.n_grid, **ctx.timing_options)  # fmt: skip
    ctx.timings.timing += time.perf_counter() - t0
    out, screen = [], len(members) > 1
    before = None if ctx.lead_in is None else executed_motion(ctx.robot, ctx.lead_in)
    for m in members:
        try:
            m = m._replace(trajectory=servo_reserve(ctx, m.trajectory))
            lo, hi, t_peak = _release_window(ctx.robot, m.trajectory, release_floor(ctx))
            forcing = forcing_table(ctx.robot, executed_motion(ctx.robot, m.trajectory), lo,
                                    before=before)  # fmt: skip
            act = _release(ctx, theta0, forcing, (lo, hi), screen=screen, traj=m.trajectory)
        except CandidateFailed as e:
            reasons.append(f"{e} ({_member(m.share, m.brake)})")
            continue
        out.append(FamilyRelease(m.share, m.trajectory, forcing, act, t_peak, (lo, hi), screen,
                                 m.brake))  # fmt: skip
    if not out:
        raise CandidateFailed("; ".join(reasons) if len(reasons) > 1 else reasons[0])
    family = tuple((c.share, c.action.success_probability) for c in out)
    members = tuple((c.share, c.brake, c.action.success_probability) for c in out)

    def key(c):
        p = c.action.success_probability
        return -(c.action.margin if p is None else p)

    return sorted(out, key=key), (family, members)  # stable: the optimum first on ties


def _final(ctx: PlanningContext, theta0: float, c: FamilyRelease, family) -> Any:
    """The member's release in full (solved again where ``c`` holds the screen's), with
    ``info["speed_share"]`` and the family's screened estimates ``info["family"]``; raises
    CandidateFailed."""
    act = _release(ctx, theta0, c.forcing, c.window, traj=c.trajectory) if c.screened else \
        c.action
    pairs, members = family
    return dataclasses.replace(act, info={**act.info, "speed_share": c.share,
                                          "brake_share": c.brake, "family": pairs,
                                          "family_members": members})  # fmt: skip
