"""The pivot with a planned stop (the stop model): brake to rest, open the fingers on the way.

Under ``StopModel.BRAKING`` a pivot segment is timed from rest to rest at the goal pose
(``time_path(..., end_speed=0)``, within the joint velocity, acceleration and effort limits),
and the object is released during the final deceleration:

1. A family of rest-to-rest trajectories along the segment's path
   (:mod:`jaxpivot.timing.release_family`): the timing law's minimum-time one, and the same
   limits with the gripper's speed capped at shares (``ctx.speed_shares``) of its peak: run
   up, cruise, brake time-optimally. The pivot point's speed at the release is part of the
   action: a release during a cruise does not feel the release instant's jitter.
2. The gripper's motion along each (Pinocchio, :mod:`jaxpivot.arm.motion`), sampled every
   ``TABLE_DT`` s, becomes the pivot side's :class:`~jaxpivot.pivot.forcing.Forcing` table on
   the segment's clock, padded with rest samples to a bucket size (so that plans share shapes;
   :mod:`jaxpivot.task.forcing_tables`).
3. On each the release (d, t_release) is chosen by
   :func:`jaxpivot.action.release.solve_release` over the window from ``LEAD`` s before the
   last instant at the peak pivot-point speed (the end of the cruise) to the arm's rest, robust
   to the scene's noise model; the likeliest success of the family is kept (its share and the
   family's estimates in ``action.info``; :mod:`jaxpivot.task.family_release`). The finger
   command goes out ``finger_delay`` s before.
4. Checks: the carrying grip at ``d_hold`` holds the object against gravity and the gripper's
   pseudo-forces from the segment start to the release (the margin is reported); the object
   does not hit anything while it swings, at the arm's pose at each instant of the swing
   (:mod:`jaxpivot.task.stop_checks`).

This module puts them together: the options (the path as planned, run-ups) ranked, the first
member whose full release and checks pass, and the segments and pivot event it makes. It also
offers the names of its parts under their old addresses (``braking.forcing_table``, ...).

Angles in rad, lengths in m, times in s from the segment start, world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from jaxpivot.task._context import (
    EXECUTED_TAIL,
    CandidateFailed,
    PlanningContext,
    end_direction,
    servo_reserve,
    signed_phi,
    timed_path,
)
from jaxpivot.task._context import pivot_position as _pivot_position
from jaxpivot.task.family_release import (
    LEAD,
    SCREEN,
    FamilyRelease,
    _family_releases,
    _final,
    _member,
)
from jaxpivot.task.family_release import _release as _release
from jaxpivot.task.family_release import _release_window as _release_window
from jaxpivot.task.forcing_tables import TABLE_DT, executed_motion, forcing_table, sample_motion
from jaxpivot.task.records import GripperEvent, PivotEvent, ReleaseStop, Segment
from jaxpivot.task.stop_checks import CARRY_DT, _carry_hold, _check_swing, _hold

# the names this module has always offered (its callers and tests import them from here)
__all__ = [
    "CARRY_DT", "EXECUTED_TAIL", "LEAD", "SCREEN", "TABLE_DT", "FamilyRelease",
    "PreparedBraking", "executed_motion", "finish_braking", "forcing_table",
    "pivot_with_braking", "prepare_braking", "release_command", "sample_motion",
    "servo_reserve",
]  # fmt: skip


def _impulse_equivalent(ctx: PlanningContext, traj, theta0: float, t_release: float):
    """At the release: pivot velocity (world (3,)), the gripper's rate about the plane normal
    (rad/s) and the omega0 an instantaneous stop would give from there (rad/s)."""
    from jaxpivot.arm.motion import gripper_motion
    from jaxpivot.pivot.forcing import impulse_omega

    mo = gripper_motion(ctx.robot, *traj.sample([t_release]))
    R = mo.R[0]
    omega_g = float(mo.omega[0] @ R[:, 2])
    v_perp = float(mo.velocity[0] @ (R @ np.array([-math.sin(theta0), math.cos(theta0), 0.0])))
    return mo.velocity[0].copy(), omega_g, float(impulse_omega(ctx.params, v_perp, omega_g))


class _Option(NamedTuple):
    """One way to run the pivot segment: its path, the family's releases on it (ranked), and
    the run-up before it (None: the path as planned)."""

    path: Any
    ranked: list
    family: tuple
    run: Any = None
    attempt: int = -1  # its entry in ctx.attempts (a run-up's)

    @property
    def best(self) -> float:
        p = self.ranked[0].action.success_probability
        return -math.inf if p is None else float(p)


def _options(ctx: PlanningContext, path, theta0: float, reasons: list[str]) -> list[_Option]:
    """The path as planned and, where its likeliest release wants the time optimum's full
    speed, the path is too short for more (no joint reaches its velocity limit) and
    ``ctx.run_ups`` names back-off lengths, the same with each longer run-up
    (:mod:`jaxpivot.task.runup`), likeliest first. Each run-up tried is in ``ctx.attempts``
    (strategy ``"run-up"``, status ``"failed"`` or ``"not_better"``; the one used is marked
    ``"used"`` by :func:`pivot_with_braking`)."""
    from jaxpivot.task.records import StrategyAttempt
    from jaxpivot.task.runup import run_up, velocity_limited

    optimum = timed_path(ctx, path, 0.0, "timing (rest to rest)", require="", reserve=False)
    direct = _Option(path, *_family_releases(ctx, path, theta0, optimum, reasons))
    out = [direct]
    if not ctx.run_ups or direct.ranked[0].share < 1.0:
        return out
    if velocity_limited(ctx.robot, optimum, ctx.timing_options):
        return out
    for length in ctx.run_ups:
        tag = f"back-off {length * 1e3:.0f} mm"
        try:
            run = run_up(ctx, path, theta0, length)
            run = run._replace(hold_margin=_carry_hold(ctx, run.back, theta0))
            opt = timed_path(ctx, run.pivot_path, 0.0, "timing (run-up)", require="",
                             reserve=False)  # fmt: skip
            got = _Option(run.pivot_path, *_family_releases(ctx, run.pivot_path, theta0, opt,
                                                            []), run)  # fmt: skip
        except CandidateFailed as e:
            ctx.attempts.append(StrategyAttempt("run-up", tag, ctx.seed, "failed", str(e)))
            continue
        note = f"success estimate {got.best:.3f} against {direct.best:.3f} without" + (
            f"; {run.shortened} to {run.distance * 1e3:.0f} mm" if run.shortened else "")
        ctx.attempts.append(StrategyAttempt("run-up", tag, ctx.seed, "not_better", note))
        out.append(got._replace(attempt=len(ctx.attempts) - 1))
    return sorted(out, key=lambda o: -o.best)  # stable: the path as planned first on ties


def _settle(ctx: PlanningContext, theta0: float, options: list[_Option], reasons: list[str]):
    """The first (option, member, action, hold margin, swing t, theta) whose full release, grip
    check and swing check pass, likeliest first; raises CandidateFailed with every reason."""
    from jaxpivot.pivot.stop import stop_trace

    for o in options:
        for c in o.ranked:
            try:
                act = _final(ctx, theta0, c, o.family)
                margin = _hold(ctx, c.trajectory, theta0, act.t_release)
                t, theta, _ = stop_trace(ctx.params, theta0, act.d, c.forcing, act.t_release)
                t, theta = np.asarray(t, float), np.asarray(theta, float)
                _check_swing(ctx, c.trajectory, t, theta)
            except CandidateFailed as e:
                run = "" if o.run is None else f", after a {o.run.distance * 1e3:.0f} mm run-up"
                reasons.append(f"{e} ({_member(c.share, c.brake)}{run})")
                continue
            run = 0.0 if o.run is None else o.run.distance
            return o, c, dataclasses.replace(act, info={**act.info, "run_up": run}), margin, \
                t, theta
    raise CandidateFailed("; ".join(reasons) if len(reasons) > 1 else reasons[0])


class PreparedBraking(NamedTuple):
    """A braking pivot planned up to its family's screen (:func:`prepare_braking`): what
    :func:`finish_braking` needs to solve the release in full and check it."""

    path: Any  # (N, n) joint path, rad
    theta0: float  # rad
    end: Any  # end_direction's result at the path's end
    options: list  # [_Option], likeliest first
    reasons: list[str]  # the members' and run-ups' failures so far

    @property
    def estimate(self) -> float | None:
        """The likeliest member's screened success estimate; None where the family was not
        screened (one member: its release is already solved in full) or has no estimate."""
        c = self.options[0].ranked[0]
        p = c.action.success_probability
        return float(p) if c.screened and p is not None else None


def prepare_braking(ctx: PlanningContext, path, theta0: float) -> PreparedBraking:
    """The braking pivot on ``path`` up to the ranking of its timing family (and run-ups):
    the carrying grip's and the end direction's checks, the family's screened releases.
    Raises CandidateFailed with the reason."""
    rb = ctx.robot
    if rb.d_hold is None:
        raise CandidateFailed(f"robot {rb.name!r} has no carrying grip (gripper.d_hold) in its "
                              "robot file; the braking stop model needs one")
    end = end_direction(ctx, path, theta0)
    reasons: list[str] = []
    return PreparedBraking(path, theta0, end, _options(ctx, path, theta0, reasons), reasons)


def pivot_with_braking(ctx: PlanningContext, path, theta0: float, t_start: float,
                       segment: int = 0) -> tuple[list[Segment], list[PivotEvent]]:  # fmt: skip
    """Time ``path`` (N, n, rad) from rest to rest (the timing family's likeliest member) and
    release the object before or during the braking so that it comes to rest at theta_d; the
    segment starts at ``t_start`` (s, plan clock). With a run-up (``ctx.run_ups``,
    :mod:`jaxpivot.task.runup`) its back-off is a segment of its own before the pivot segment
    (then the pivot's ``segment`` is one more), and ``action.info["run_up"]`` its length, m.
    (:func:`prepare_braking`, then :func:`finish_braking`.)

    Returns ([Segment], [PivotEvent]); raises CandidateFailed with the reason otherwise.
    """
    return finish_braking(ctx, prepare_braking(ctx, path, theta0), t_start, segment)


def finish_braking(ctx: PlanningContext, prep: PreparedBraking, t_start: float,
                   segment: int = 0) -> tuple[list[Segment], list[PivotEvent]]:  # fmt: skip
    """The prepared pivot's release solved in full on the likeliest member whose grip and
    swing checks pass, and its segments and pivot event (see :func:`pivot_with_braking`)."""
    rb, sc = ctx.robot, ctx.scene
    path, theta0, end = prep.path, prep.theta0, prep.end
    o, c, act, margin, t, theta = _settle(ctx, theta0, prep.options, list(prep.reasons))
    segs = []
    if o.run is not None:  # the back-off, then the pivot segment from its end
        ctx.attempts[o.attempt] = dataclasses.replace(ctx.attempts[o.attempt], status="used")
        segs.append(Segment(o.run.back, theta0, o.run.back_path, False, t_start))
        t_start, segment = t_start + float(o.run.back.duration), segment + 1
    traj = c.trajectory
    v_rel, omega_g, w_equiv = _impulse_equivalent(ctx, traj, theta0, act.t_release)
    q_end, T = path[-1], float(traj.duration)
    g_p, alpha = rb.gravity_in_plane(q_end)
    stop = ReleaseStop(
        t_release=act.t_release, d_hold=float(rb.d_hold), braking=(c.t_peak, T), predicted_t=t,
        predicted_theta=theta, hold_margin=margin, v_release=v_rel, omega_gripper=omega_g,
        t_settled=float(t[-1]), forcing=c.forcing)
    segs.append(Segment(traj, theta0, o.path, True, t_start,
                        gripper_events=(release_command(rb, act.t_release, act.d),)))
    piv = PivotEvent(
        theta0=theta0, theta_d=sc.theta_d, d=float(act.d), omega0=w_equiv, g_p=float(g_p),
        alpha=float(alpha), theta_f=float(act.theta_f), v_star=v_rel, cos_phi=end.cos_phi,
        phi=signed_phi(end.v_hat, end.R, theta0), q_stop=q_end.copy(),
        position=_pivot_position(rb, q_end), t_stop=t_start + T, segment=segment,
        r_perp=rb.r_perp(q_end, theta0), gripper_end_speed=0.0, action=act,
        stop_model="braking", stop=stop, t_rest=t_start + max(float(t[-1]), T))  # fmt: skip
    return segs, [piv]


def release_command(robot, t_release: float, d: float) -> GripperEvent:
    """The finger command of a release: the fingers at ``d`` (m) at ``t_release`` (s from the
    segment start), so commanded the robot's ``finger_delay`` (s) earlier. Every stop model
    uses it: under the braking model ``t_release`` is the action's release during the
    braking, under the instantaneous ones (``impulse``, ``paper``) the stop at the segment's
    end, where the paper's gripper opens to d as the arm stops."""
    delay = float(robot.finger_delay)
    return GripperEvent(float(t_release) - delay, float(d), delay, "release")
