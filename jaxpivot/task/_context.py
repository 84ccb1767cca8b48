"""Shared pieces of the integrated planner: its context, and the checked paths it plans.

Used by :mod:`jaxpivot.task.algorithm1` (Algorithm 1) and :mod:`jaxpivot.task.algorithm2`
(Algorithm 2, eq. 12).
Angles in rad, lengths in m, world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from jaxpivot.arm import transmission
from jaxpivot.errors import InvalidInputError, JaxPivotError
from jaxpivot.task.choices import FingerDistances, SplitRule, StrategyOrder, WaypointRetry
from jaxpivot.task.scene_records import PathKind
from jaxpivot.timing.release_family import DEFAULT_BRAKES, DEFAULT_SHARES

if TYPE_CHECKING:
    from jaxpivot.arm.collision import CollisionChecker
    from jaxpivot.arm.robot import Robot
    from jaxpivot.pivot.params import ObjectParams
    from jaxpivot.task.scene_records import Scene


class StopModel(enum.StrEnum):
    """How the arm's stop starts the swing (``plan_task(stop_model=...)``; plan.json holds it).

    * ``BRAKING`` (default): the arm comes to rest at the end of the segment within its limits
      (torques included); the fingers open to d at a release instant chosen along the motion
      (before the braking or during it) and the object swings in the decelerating gripper
      (:mod:`jaxpivot.pivot.stop`). The plan ends at rest.
    * ``IMPULSE``: the segment ends at speed v* and the stop is instantaneous; angular momentum
      about the pivot axis is conserved, omega0 = omega_g + (m r^2 / J) (v_P . r_perp) / r.
    * ``PAPER``: the paper's eq. 6, omega0 = (v_P . r_perp) / r, segment ending at v*.
    """

    BRAKING = "braking"
    IMPULSE = "impulse"
    PAPER = "paper"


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
        stop_model: a :class:`StopModel`; timing_options: extra keywords for ``time_path``.
        order, waypoint_retry, split_rule: the algorithmic choices
            (:mod:`jaxpivot.task.choices`); replans: re-plans (new seed) of a path whose
            trajectory is infeasible before the next strategy (sec. V-C).
        finger_distances: the release's finger distances in effect
            (:class:`~jaxpivot.task.choices.FingerDistances`).
        roll_tolerance: the gripper roll about its approach axis the task allows at the
            goal, rad (0: no roll strategy).
        speed_shares: the braking stop model's timing family, cruise caps as shares of the
            time optimum's peak speed (:mod:`jaxpivot.timing.release_family`; 1 = the
            optimum alone).
        brake_shares: the family's braking shares of the limits' room (1 = time-optimal
            braking; each cruise is timed with every share).
        run_ups: back-off lengths, m, of the longer run-ups the braking pivot tries
            (:mod:`jaxpivot.task.runup`; empty: none).
        flick_angles: back-off angles, rad, of the flicks tried at a stop pose
            (:mod:`jaxpivot.task.flick`; empty: none).
        release_floor: the earliest release on a pivot segment's clock, s (None: the
            robot's finger delay, the fingers commanded at the segment's start at the
            earliest; a flick's return, which follows its back-off without a stop, may
            command them during the back-off: :func:`jaxpivot.task.repivot_turn.back_and_return`).
        lead_in: the trajectory a pivot segment follows without a stop (a re-pivot's
            back-off; None: the arm at rest before the segment): its forcing tables hold that
            motion before the segment's start, where a release drawn early lets go.
        timings: :class:`StageTimes`, accumulated; fallbacks: one sentence per fallback taken.
        attempts: one :class:`jaxpivot.task.records.StrategyAttempt` per path timed, in order.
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
    stop_model: StopModel = StopModel.BRAKING
    timing_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    order: StrategyOrder = StrategyOrder.OURS
    waypoint_retry: WaypointRetry = WaypointRetry.ALONE
    split_rule: SplitRule = SplitRule.SUCCESS
    replans: int = 2
    finger_distances: FingerDistances = FingerDistances.PAPER
    roll_tolerance: float = 0.0
    speed_shares: tuple[float, ...] = DEFAULT_SHARES
    brake_shares: tuple[float, ...] = DEFAULT_BRAKES
    run_ups: tuple[float, ...] = ()
    flick_angles: tuple[float, ...] = ()
    release_floor: float | None = None
    lead_in: Any = None
    attempts: list[Any] = dataclasses.field(default_factory=list)
    timings: StageTimes = dataclasses.field(default_factory=StageTimes)
    fallbacks: list[str] = dataclasses.field(default_factory=list)
    stages: StageReporter = dataclasses.field(default_factory=StageReporter)


class CandidateFailed(Exception):
    """A candidate (path, waypoint, split point) that did not work; the reason is recorded."""


class TimingInfeasible(CandidateFailed):
    """The candidate's path is fine but its trajectory breaks the arm's limits (the timing law
    is infeasible, or the limits cap omega0 below every landing action): sec. V-C's case, where
    a new path (new seed) is tried before the next strategy."""


_MIN_PLANAR = 0.25  # smallest share of the final velocity that must lie in the rotation plane


class EndDirection(NamedTuple):
    """How the path ends: the pivot point's motion direction and its transmission (eq. 7)."""

    v_hat: np.ndarray  # unit pivot-point direction at the end, world (3,)
    gripper_ratio: float  # gripper-frame speed / pivot-point speed there
    cos_phi: float  # eq. 7 against r_perp at the end pose and theta0
    R: np.ndarray  # plane rotation at the end pose (3, 3)


def end_direction(ctx: PlanningContext, path, theta0: float, *, check: bool = True) -> EndDirection:
    """The direction the path ends in and, with ``check``, the paper's direction test on it:
    raises CandidateFailed when the pivot point does not move at the end, its direction lies
    almost normal to the rotation plane, or |cos phi| is outside the accepted range or of the
    wrong sign for the rotation theta0 -> theta_d."""
    from jaxpivot.timing.law import path_end_velocity

    rb = ctx.robot
    vp = path_end_velocity(rb, path, point=rb.pivot_point)
    n = float(np.linalg.norm(vp))
    if n < 1e-12:
        raise CandidateFailed("the pivot point does not move at the end of the path")
    v_hat = vp / n
    ratio = float(np.linalg.norm(path_end_velocity(rb, path))) / n
    R = rb.plane_frame(path[-1])[:3, :3]
    try:
        c = float(transmission.cos_phi(v_hat, R, theta0))
    except InvalidInputError as e:
        raise CandidateFailed(f"final direction has no component in the rotation plane "
                              f"({e})") from None
    out = EndDirection(v_hat, ratio, c, R)
    if not check:
        return out
    _, planar = transmission.planar_projection(v_hat, R)
    if planar < _MIN_PLANAR:
        raise CandidateFailed(f"final direction lies almost normal to the rotation plane "
                              f"(in-plane share {planar:.3f} < {_MIN_PLANAR})")
    sign = 1.0 if ctx.scene.theta_d >= theta0 else -1.0
    if not transmission.direction_acceptable(c, sign, ctx.cos_range):
        raise CandidateFailed(f"final direction has cos(phi) = {c:+.3f}, outside the accepted "
                              f"{'+' if sign > 0 else '-'}[{ctx.cos_range[0]}, "
                              f"{ctx.cos_range[1]}]")  # fmt: skip
    return out


def signed_phi(v, R, theta) -> float:
    """Angle from r_perp to the planar velocity, rad in (-pi, pi], counter-clockwise about the
    plane's z axis (cos of it is eq. 7's cos phi)."""
    x, y = (R.T @ np.asarray(v, float))[:2]
    rx, ry = -np.sin(theta), np.cos(theta)
    return float(np.arctan2(rx * y - ry * x, rx * x + ry * y))


def timed_path(ctx: PlanningContext, path, end_speed: float, stage: str, *,
               require: str | None = None, reserve: bool = True):
    """The timing law on ``path`` ((N, n), rad) ending at gripper speed ``end_speed`` (m/s),
    with the context's grid and timing options, shown as ``stage`` and counted in
    ``ctx.timings.timing``. With ``require`` (a prefix for the reason) an infeasible
    trajectory raises CandidateFailed instead of being returned. With ``reserve`` (the
    default) a feasible rest-to-rest trajectory (``end_speed`` 0) is slowed for the robot
    file's servo (:func:`servo_reserve`; unchanged under any other controller): every segment
    the plan executes; pass False for a timing that is only measured (a probe, the base of the
    braking pivot's timing family, whose members get their own reserve)."""
    from jaxpivot.timing.law import time_path

    ctx.stages.step(stage)
    t0 = time.perf_counter()
    traj = time_path(ctx.robot, path, end_speed, n_grid=ctx.n_grid, **ctx.timing_options)
    ctx.timings.timing += time.perf_counter() - t0
    if require is not None and not traj.feasible:
        raise TimingInfeasible(f"{require}timing law infeasible ({traj.reason}): {traj.message}")
    if reserve and end_speed == 0.0 and traj.feasible:
        traj = servo_reserve(ctx, traj)
    return traj


EXECUTED_TAIL = 0.3  # s of the predicted execution after the reference's end (a servo's lag)


def servo_reserve(ctx: PlanningContext, traj):
    """``traj`` slowed until the robot file's servo stays within the effort limits with the
    arm 3 sigma of the noise model's speed error fast (:mod:`jaxpivot.timing.servo_reserve`);
    ``traj`` itself otherwise. Raises CandidateFailed where no slowdown fits."""
    from jaxpivot.action.noise import NoiseModel
    from jaxpivot.errors import TimingError
    from jaxpivot.timing.servo_reserve import fit_servo_effort

    noise = ctx.action_options.get("noise")  # None (a caller's "no model"): the paper's
    sigma = float((NoiseModel.paper() if noise is None else noise).speed)
    try:
        return fit_servo_effort(ctx.robot, traj, sigma, tail=EXECUTED_TAIL).trajectory
    except TimingError as e:
        raise CandidateFailed(str(e)) from None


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
