"""Shared pieces of the integrated planner: its context, and the checked paths it plans.

Used by :mod:`jaxpivot.task.algorithm1` (Algorithm 1) and :mod:`jaxpivot.task.algorithm2`
(Algorithm 2, eq. 12).
Angles in rad, lengths in m, world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from jaxpivot.errors import JaxPivotError
from jaxpivot.task.scene_records import PathKind

if TYPE_CHECKING:
    from jaxpivot.arm.collision import CollisionChecker
    from jaxpivot.arm.robot import Robot
    from jaxpivot.pivot.params import ObjectParams
    from jaxpivot.task.scene_records import Scene


@dataclasses.dataclass
class StageTimes:
    """Seconds spent per stage of one planning run (wall clock, summed over every call)."""

    action: float = 0.0  # the pivoting-action solver
    planning: float = 0.0  # path planning (RRTConnect, Cartesian lines)
    timing: float = 0.0  # the timing law
    total: float = 0.0  # the whole of plan_task


class StageReporter:
    """Shows the planner's stages as notes on a :func:`jaxpivot.progress.progress` bar.

    ``enter(phase)`` starts a phase (the direct path, a waypoint, a split candidate);
    ``step(what)`` a step inside it (path, action, timing), shown as ``"phase: what"``. Each
    call counts one step on the bar; with ``bar=None`` nothing is shown.
    """

    def __init__(self, bar: Any = None):
        self.bar = bar
        self.phase = ""

    def enter(self, phase: str) -> None:
        self.phase = phase
        self._show(phase)

    def step(self, what: str) -> None:
        self._show(f"{self.phase}: {what}" if self.phase else what)

    def _show(self, note: str) -> None:
        if self.bar is not None:
            self.bar.update(1, note=note)


@dataclasses.dataclass
class PlanningContext:
    """What every stage of one :func:`jaxpivot.task.algorithm1.plan_task` run shares.

    Attributes:
        scene: the scene; robot: its loaded robot; checker: the scene's collision checker.
        params: object parameters (SI) the actions are solved for.
        method: action solver name; seed: planner/IK/Monte-Carlo seed (>= 1).
        time_limit: RRTConnect time per planned segment, s.
        cos_range: accepted |cos phi| range (lo, hi), 0 <= lo < hi <= 1.
        h: waypoint distance from P_f, m; n_grid: timing-law grid size.
        action_options: extra keywords for ``solve_action``.
        timings: :class:`StageTimes`, accumulated; fallbacks: one sentence per fallback taken.
        stages: :class:`StageReporter` for the progress bar.
    """

    scene: Scene
    robot: Robot
    checker: CollisionChecker
    params: ObjectParams
    method: str
    seed: int
    time_limit: float
    cos_range: tuple[float, float]
    h: float
    n_grid: int
    action_options: dict[str, Any]
    timings: StageTimes = dataclasses.field(default_factory=StageTimes)
    fallbacks: list[str] = dataclasses.field(default_factory=list)
    stages: StageReporter = dataclasses.field(default_factory=StageReporter)


class CandidateFailed(Exception):
    """A candidate (path, waypoint, split point) that did not work; the reason is recorded."""


def pivot_position(robot, q) -> np.ndarray:
    """The pivot point's position (3,) at joint vector q, m, world frame."""
    return robot.plane_frame(q)[:3, 3].copy()


# ---------------------------------------------------------------------------------------------
# paths


def plan_segment_path(ctx: PlanningContext, q_a, q_b, theta: float, *,
                      line: bool | None = None, waypoints=(),
                      to_goal: bool = True) -> np.ndarray:  # fmt: skip
    """A checked joint path from q_a to the goal q_b with the object at ``theta``.

    Uses the scene's straight Cartesian line (``planner.path = "cartesian_line"``, no
    waypoints) or RRTConnect; with ``planner.final_approach`` the path ends with that straight
    move into the goal. Raises CandidateFailed with the reason (waypoint failures included).
    """
    from jaxpivot.path.cartesian import plan_cartesian_line
    from jaxpivot.path.rrt import plan_path

    rb, planner = ctx.robot, ctx.scene.planner
    t0 = time.perf_counter()
    ctx.stages.step("path")
    if line is None:
        line = planner.path == PathKind.CARTESIAN_LINE and not waypoints
    try:
        if line:
            res = plan_cartesian_line(rb, ctx.checker, q_a, rb.gripper_pose(q_b),
                                      object_angle=theta)  # fmt: skip
            return np.asarray(res.q)
        approach = planner.final_approach if to_goal else None
        q_end, tail = q_b, None
        if approach is not None:
            q_end = _pre_approach(ctx, q_b, theta)
        res = plan_path(rb, ctx.checker, q_a, q_end, waypoints=list(waypoints),
                        object_angle=theta, time_limit=ctx.time_limit, seed=ctx.seed,
                        on_waypoint_failure="return")  # fmt: skip
        if res.status == "waypoint_failed":
            w = res.waypoints[0]
            raise CandidateFailed(f"waypoint {w.status}: {w.message or w.status}")
        if approach is not None:
            tail = plan_cartesian_line(rb, ctx.checker, q_end, rb.gripper_pose(q_b),
                                       object_angle=theta)  # fmt: skip
            return np.vstack([res.q, np.asarray(tail.q)[1:]])
        return np.asarray(res.q)
    except JaxPivotError as e:
        raise CandidateFailed(f"{type(e).__name__}: {e}") from None
    finally:
        ctx.timings.planning += time.perf_counter() - t0


def _pre_approach(ctx: PlanningContext, qf, theta: float) -> np.ndarray:
    """Joint vector at the start of the final approach (goal pose shifted by -approach)."""
    from jaxpivot.path.check import TimedChecker, resolve_target

    pose = ctx.robot.gripper_pose(qf)
    pose[:3, 3] -= np.asarray(ctx.scene.planner.final_approach)
    check = TimedChecker(ctx.robot, ctx.checker, theta)
    return resolve_target(ctx.robot, check, pose, q_seed=qf, n_seeds=8, seed=ctx.seed,
                          what="pre-approach")  # fmt: skip


def approach_waypoint(ctx: PlanningContext, qf, u,
                      scales=(1.0, 0.75, 0.5)) -> np.ndarray | None:  # fmt: skip
    """A joint-space waypoint q_w whose straight joint line to q_f ends moving along -u.

    The line's direction is the velocity-limit-weighted pseudo-inverse of the wanted pivot
    direction, q' = W J^T (J W J^T)^-1 (-u) with W = diag(v_max^2): of the joint directions
    that move the pivot point along -u, the one that lets it move fastest within the joint
    velocity limits. Its length puts P_w about h from P_f. None if q_w leaves the limits.
    """
    rb = ctx.robot
    J = rb.jacobian(qf, point=rb.pivot_point)[:3]
    W = np.diag(np.asarray(rb.velocity_limits, float) ** 2)
    dq = W @ J.T @ np.linalg.solve(J @ W @ J.T, -u)
    dq /= np.linalg.norm(J @ dq)  # unit pivot speed per unit joint step
    for scale in scales:
        qw = qf - scale * ctx.h * dq
        if rb.in_limits(qw):
            return qw
    return None
