"""Algorithm 1's strategies and their order: the direct path, the waypoints of eq. 11 and the
split of eq. 12 (Algorithm 2), in our order or the paper's (:class:`StrategyOrder`).

Every path is timed by :func:`_timed_attempt`, which re-plans it with a new seed when its
trajectory breaks the arm's limits (sec. V-C: "it is discarded and a new path is preferred"),
at most ``ctx.replans`` times, before the caller moves on. Each try is recorded in
``ctx.attempts`` (:class:`jaxpivot.task.records.StrategyAttempt`), each failure in
``ctx.fallbacks``.
Angles in rad, lengths in m, world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import NamedTuple

import numpy as np

from jaxpivot.arm import transmission
from jaxpivot.errors import InvalidInputError
from jaxpivot.task._context import (
    CandidateFailed,
    PlanningContext,
    TimingInfeasible,
    plan_segment_path,
)
from jaxpivot.task._context import approach_waypoint as _approach_waypoint
from jaxpivot.task._context import pivot_position as _pivot_position
from jaxpivot.task.algorithm2 import pivot_at_end as _pivot_at_end
from jaxpivot.task.algorithm2 import split as _split
from jaxpivot.task.choices import StrategyOrder, WaypointRetry
from jaxpivot.task.records import PivotEvent, Segment, StrategyAttempt, WaypointAttempt
from jaxpivot.task.scene_records import PathKind, WaypointKind

SEED_STEP = 7919  # seed offset between re-plans (a prime: the re-planned seeds never repeat)


class Strategy(enum.StrEnum):
    """How Algorithm 1 reached the goal: ``Plan.strategy`` (plan.json holds its value).

    * ``DIRECT``: the path P_0 -> P_f, timed so the arm pivots the object at P_f.
    * ``WAYPOINT``: P_0 -> P_w -> P_f through a soft waypoint h from P_f (eq. 11), or through
      two (Algorithm 1's retry w ∪ P'_w).
    * ``SPLIT``: a pivot mid-path at a well-transmitting point P_i (eq. 12), then P_i -> P_f
      with the object at its new angle. The path split may be the direct one or one through
      waypoints (``Plan.attempts`` says which).
    * ``CARRY``: theta0 = theta_d, nothing to turn: the path P_0 -> P_f carrying the object,
      timed rest to rest, without a pivot (``Plan.pivots`` is empty).
    """

    DIRECT = "direct"
    WAYPOINT = "waypoint"
    SPLIT = "split"
    CARRY = "carry"


class TaskEnds(NamedTuple):
    """The task's two ends and Algorithm 1's direction check on them (world frame)."""

    q0: np.ndarray  # start joint vector, rad, (n,)
    qf: np.ndarray  # goal joint vector, rad, (n,)
    sign: float  # +1 for a positive rotation theta0 -> theta_d, else -1
    along_r_perp: float  # d . r_perp at P_f of the unit direction d = P_0 -> P_f
    concordant: bool  # the straight direction agrees with the rotation


class Outcome(NamedTuple):
    """A strategy that worked: its segments and pivot events, in order."""

    strategy: Strategy
    segments: list[Segment]
    pivots: list[PivotEvent]


class Waypoint(NamedTuple):
    """A waypoint candidate of eq. 11: its kind and unit direction u from P_f (world)."""

    kind: WaypointKind
    u: np.ndarray


class Planned(NamedTuple):
    """A path Algorithm 1 planned (kept for a later split) and its label."""

    base: str  # "direct", "waypoint eq11", "waypoints eq11+up", ...
    path: np.ndarray  # (N, n) joint path, rad


def task_ends(ctx: PlanningContext, q0, qf) -> TaskEnds:
    """The task's ends (joint vectors, rad) and Algorithm 1's direction check on them: is the
    straight direction P_0 -> P_f concordant with the rotation, with r_perp at P_f?"""
    sc, rb = ctx.scene, ctx.robot
    p0, pf = _pivot_position(rb, q0), _pivot_position(rb, qf)
    sign = 1.0 if sc.theta_d >= sc.theta0 else -1.0
    d_hat = pf - p0
    dist = float(np.linalg.norm(d_hat))
    dot = float(d_hat @ rb.r_perp(qf, sc.theta0))
    concordant = dist > 1e-9 and (
        (dot > 0 and sc.theta0 <= sc.theta_d) or (dot <= 0 and sc.theta0 > sc.theta_d)
    )
    return TaskEnds(q0, qf, sign, dot / max(dist, 1e-12), concordant)


def run_strategies(ctx: PlanningContext, ends: TaskEnds, tried: list[WaypointAttempt],
                   allow_waypoints: bool, allow_split: bool) -> Outcome | None:  # fmt: skip
    """The first strategy that works, in ``ctx.order``; None when none does.

    Appends each waypoint tried to ``tried`` and each failure to ``ctx.fallbacks``.
    """
    if not (ends.concordant or not allow_waypoints):
        ctx.fallbacks.append(
            f"direction check failed: P0->Pf has d.r_perp = {ends.along_r_perp:+.3f} for a "
            f"{'positive' if ends.sign > 0 else 'negative'} rotation; adding a waypoint (eq. 11)"
        )
    if ctx.order == StrategyOrder.PAPER:
        return _paper_order(ctx, ends, tried, allow_waypoints, allow_split)
    return _our_order(ctx, ends, tried, allow_waypoints, allow_split)


def _our_order(ctx, ends, tried, allow_waypoints, allow_split) -> Outcome | None:
    """Ours: direct (if concordant) -> waypoints -> the split of every path planned, direct
    first (planned now if it was not)."""
    planned: list[Planned] = []
    outcome = None
    if ends.concordant or not allow_waypoints:
        outcome = _compute(ctx, ends, [], planned, split=False)
    if outcome is None and allow_waypoints:
        for group in _waypoint_groups(ctx, ends):
            outcome = _compute(ctx, ends, group, planned, split=False, tried=tried)
            if outcome is not None:
                break
    if outcome is None and allow_split:
        if not planned or planned[0].base != "direct":
            ctx.stages.enter("split (eq. 12)")
            try:
                path = plan_segment_path(ctx, ends.q0, ends.qf, ctx.scene.theta0)
                planned.insert(0, Planned("direct", path))
            except CandidateFailed as e:
                ctx.fallbacks.append(f"split path (eq. 12): {e}")
        for p in planned:
            outcome = _split_planned(ctx, ends, p)
            if outcome is not None:
                break
    return outcome


def _paper_order(ctx, ends, tried, allow_waypoints, allow_split) -> Outcome | None:
    """Algorithm 1 as written: compute_trajectory (which splits its own path when the timing
    fails) on the direct path or, when the direction check fails, through P_w; then, if that
    gives nothing, through w' = w ∪ P'_w (or P'_w alone with ``waypoint_retry="alone"``)."""
    planned: list[Planned] = []
    first: list[Waypoint] = []
    directions = _waypoint_directions(ctx, ends.qf, ends.sign) if allow_waypoints else []
    if not (ends.concordant or not allow_waypoints):
        first = directions[:1]
        if not first:
            ctx.fallbacks.append("no waypoint direction satisfies eq. 11")
            return None
    outcome = _compute(ctx, ends, first, planned, split=allow_split,
                       tried=tried if first else None)  # fmt: skip
    if outcome is not None or not allow_waypoints:
        return outcome
    second = [w for w in directions if not any(w.kind == f.kind for f in first)][:1]
    if not second:
        ctx.fallbacks.append("no second waypoint direction satisfies eq. 11")
        return None
    group = first + second if ctx.waypoint_retry == WaypointRetry.UNION else second
    return _compute(ctx, ends, group, planned, split=allow_split, tried=tried)


def _waypoint_groups(ctx: PlanningContext, ends: TaskEnds) -> list[list[Waypoint]]:
    """Our order's waypoint tries: the first direction of eq. 11, then the second, alone or
    (``waypoint_retry="union"``) together with the first."""
    dirs = _waypoint_directions(ctx, ends.qf, ends.sign)[:2]
    if len(dirs) < 2:
        return [dirs] if dirs else []
    second = dirs if ctx.waypoint_retry == WaypointRetry.UNION else dirs[1:]
    return [dirs[:1], second]


# ---------------------------------------------------------------------------------------------
# compute_trajectory (Algorithm 2) with the re-plans of sec. V-C


def _label(group: list[Waypoint]) -> str:
    if not group:
        return "direct"
    kinds = "+".join(str(w.kind) for w in group)
    return f"waypoint{'s' if len(group) > 1 else ''} {kinds}"


def _compute(ctx: PlanningContext, ends: TaskEnds, group: list[Waypoint], planned: list[Planned],
             *, split: bool, tried: list[WaypointAttempt] | None = None) -> Outcome | None:
    """Plan and time P_0 -> (waypoints ``group``) -> P_f; with ``split`` (the paper's
    compute_trajectory) split that path when its trajectory fails. Paths planned are appended
    to ``planned``; a waypoint attempt to ``tried``."""
    base = _label(group)
    ctx.stages.enter(base)
    strategy = Strategy.WAYPOINT if group else Strategy.DIRECT
    reasons, path, result = [], None, None
    for targets in _target_sets(ctx, ends.qf, group):
        got, result, why = _timed_attempt(ctx, ends, targets, strategy, base)
        path = got if path is None else path
        if result is not None:
            break
        reasons.append(why)
    if path is not None:
        planned.append(Planned(base, path))
    if group and tried is not None:
        tried.append(_waypoint_record(ctx, ends.qf, group, result is not None, reasons))
    if result is not None:
        return Outcome(strategy, *result)
    if group:
        last = tried[-1] if tried else None
        where = "" if last is None else f" at {np.round(last.position, 3).tolist()}"
        ctx.fallbacks.append(f"{base}{where}: failed ({'; '.join(reasons)})")
    else:
        ctx.fallbacks.append(f"direct path: {'; '.join(reasons)}")
    return _split_planned(ctx, ends, planned[-1]) if split and path is not None else None


def _timed_attempt(ctx: PlanningContext, ends: TaskEnds, targets, strategy: Strategy,
                   base: str) -> tuple[np.ndarray | None, tuple | None, str]:  # fmt: skip
    """Plan through ``targets`` and pivot at P_f; on an infeasible trajectory re-plan with a
    new seed (at most ``ctx.replans`` times; not a deterministic straight line).

    Returns (the first path planned or None, (segments, pivots) or None, the last reason).
    """
    sc = ctx.scene
    first, reason = None, ""
    deterministic = sc.planner.path == PathKind.CARTESIAN_LINE and not targets
    for k in range(ctx.replans + 1):
        c = ctx if k == 0 else dataclasses.replace(ctx, seed=ctx.seed + k * SEED_STEP)
        if k:
            ctx.stages.step(f"re-plan {k} (seed {c.seed})")
        try:
            path = plan_segment_path(c, ends.q0, ends.qf, sc.theta0, waypoints=targets)
        except CandidateFailed as e:
            ctx.attempts.append(StrategyAttempt(str(strategy), base, c.seed, "failed", str(e)))
            return first, None, str(e)
        first = path if first is None else first
        try:
            result = _pivot_at_end(c, path, sc.theta0, 0.0)
        except TimingInfeasible as e:
            reason = str(e)
            ctx.attempts.append(StrategyAttempt(str(strategy), base, c.seed,
                                                "timing_infeasible", reason))  # fmt: skip
            if deterministic:
                break
            continue
        except CandidateFailed as e:
            ctx.attempts.append(StrategyAttempt(str(strategy), base, c.seed, "failed", str(e)))
            return first, None, str(e)
        ctx.attempts.append(StrategyAttempt(str(strategy), base, c.seed, "used"))
        return first, result, ""
    if not deterministic and ctx.replans:
        reason += f" (and after {ctx.replans} re-plan(s) with new seeds)"
    return first, None, reason


def _split_planned(ctx: PlanningContext, ends: TaskEnds, planned: Planned) -> Outcome | None:
    """The split of eq. 12 on a planned path; records the attempt."""
    ctx.stages.enter(f"split (eq. 12) of the {planned.base} path")
    try:
        out = Outcome(Strategy.SPLIT, *_split(ctx, planned.path, ends.qf))
    except CandidateFailed as e:
        ctx.attempts.append(StrategyAttempt("split", planned.base, ctx.seed, "failed", str(e)))
        what = "" if planned.base == "direct" else f" of the {planned.base} path"
        ctx.fallbacks.append(f"split path (eq. 12){what}: {e}")
        return None
    ctx.attempts.append(StrategyAttempt("split", planned.base, ctx.seed, "used"))
    return out


# ---------------------------------------------------------------------------------------------
# waypoints (eq. 11)


def _waypoint_directions(ctx: PlanningContext, qf, sign: float) -> list[Waypoint]:
    """Candidate unit directions u from P_f to P_w (eq. 11), in the scene's order of preference.

    ``"eq11"``: the in-plane optimum u_p = -sign * r_perp(theta0) at P_f (the motion P_w -> P_f
    is then along +-r_perp, |cos phi'| = 1). ``"up"``: straight up in the world (an approach from
    above, e.g. into a cup), kept only if its motion direction is concordant and within range.
    """
    sc, rb = ctx.scene, ctx.robot
    R = rb.plane_frame(qf)[:3, :3]
    r_perp = rb.r_perp(qf, sc.theta0)
    found = []
    for kind in sc.integration.waypoints:
        u = -sign * r_perp if kind == WaypointKind.EQ11 else np.array([0.0, 0.0, 1.0])
        try:
            c = transmission.cos_phi(-u, R, sc.theta0)
        except InvalidInputError:
            continue
        if transmission.direction_acceptable(c, sign, ctx.cos_range):
            found.append(Waypoint(kind, u / np.linalg.norm(u)))
    return found


def _target_sets(ctx: PlanningContext, qf, group: list[Waypoint]) -> list[list]:
    """The soft waypoint targets to plan through, in order of preference: first each
    waypoint's joint-space approach (:func:`approach_waypoint`; the pose where it leaves the
    joint limits), then each waypoint's pose P_w itself (IK). ``[[]]`` without waypoints."""
    if not group:
        return [[]]
    poses = []
    for w in group:
        pose = ctx.robot.gripper_pose(qf)
        pose[:3, 3] += ctx.h * w.u
        poses.append(pose)
    joint = [_approach_waypoint(ctx, qf, w.u) for w in group]
    if all(q is None for q in joint):
        return [poses]
    return [[q if q is not None else p for q, p in zip(joint, poses, strict=True)], poses]


def _waypoint_record(ctx: PlanningContext, qf, group: list[Waypoint], used: bool,
                     reasons: list[str]) -> WaypointAttempt:  # fmt: skip
    """The :class:`WaypointAttempt` of the group's last waypoint (the one the path ends from),
    naming the waypoints passed before it."""
    rb, w = ctx.robot, group[-1]
    pw = tuple(float(x) for x in (_pivot_position(rb, qf) + ctx.h * w.u))
    c = float(transmission.cos_phi(-w.u, rb.plane_frame(qf)[:3, :3], ctx.scene.theta0))
    status, reason = ("used", "") if used else ("failed", "; ".join(reasons))
    return WaypointAttempt(pw, tuple(float(x) for x in w.u), c, str(w.kind), status, reason,
                           tuple(str(v.kind) for v in group[:-1]))  # fmt: skip
