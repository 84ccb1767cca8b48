"""A longer run-up for the braking pivot: back off along the approach line, then run the whole way.

Under the braking stop model (:mod:`jaxpivot.task.braking`) the object gets its energy from
the arm's braking after the release, and how long that braking lasts is set by the pivot
point's speed when it starts. A segment whose path is short cannot reach the speed a release
may need: its time optimum brakes as soon as it has sped up. A run-up of ``length`` m then
extends the segment backwards:

1. **Back-off.** From the segment's start q0 (the arm at rest there) the joints move back
   along the path's own tangent there, q(u) = q0 - u t0, until the gripper origin is
   ``length`` m from where it started: to first order back along the approach line (the
   direction the gripper starts the segment in), and the joined path keeps its tangent at
   q0, so the arm need not slow down there. Every row (densified, ``MAX_STEP``) is checked
   for the joint limits and for collisions with the object held at theta0
   (:func:`jaxpivot.path.check.verify_path`, the planners' checker); where one fails the
   back-off is halved, and refused below ``MIN_SHARE`` of ``length``. It is timed rest to
   rest within the limits, and the braking pivot checks that the carrying grip holds the
   object all along it.
2. **Run.** Tried only where the segment's time optimum keeps every joint below its velocity
   limit (:func:`velocity_limited`: otherwise more run-up cannot add speed). The pivot
   segment is then the back-off reversed followed by the original path:
   timed rest to rest like any pivot segment (the timing family, the release), with a longer
   run-up before the braking.

Lengths in m, angles in rad, times in s; world = robot base frame.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from jaxpivot.errors import InvalidInputError
from jaxpivot.task._context import CandidateFailed, PlanningContext, timed_path

__all__ = ["DEFAULT_RUN_UPS", "RunUp", "approach_direction", "check_run_ups", "run_up",
           "velocity_limited"]

DEFAULT_RUN_UPS: tuple[float, ...] = ()  # back-off lengths tried by default, m (none)
MAX_STEP = 0.01  # rad: the largest joint step between the back-off's checked rows
MIN_SHARE = 0.25  # a back-off shortened below this share of its length is refused
MAX_RUN_UP = 0.5  # m: the longest back-off accepted


class RunUp(NamedTuple):
    """A planned run-up.

    Attributes:
        length: the back-off asked for, m; distance: the gripper origin's distance from its
            start at the back-off's end, m (half or less where the back-off was halved:
            ``shortened`` says why).
        back_path: (M, n) joint path q0 -> q_b, rad; back: its rest-to-rest Trajectory.
        pivot_path: (M + N - 1, n): q_b -> q0 -> the original path's end.
        hold_margin: the carrying grip's smallest margin on the back-off, N m (NaN until
            the caller checked it).
        shortened: why the back-off is shorter than asked ("" if it is not).
    """

    length: float
    distance: float
    back_path: np.ndarray
    back: Any
    pivot_path: np.ndarray
    hold_margin: float
    shortened: str = ""


def check_run_ups(lengths) -> tuple[float, ...]:
    """``lengths`` (m) as a sorted tuple of distinct floats in (0, MAX_RUN_UP]; raises
    InvalidInputError naming what is allowed otherwise (empty: no run-up)."""
    try:
        vals = [float(x) for x in np.atleast_1d(np.asarray(lengths, dtype=float))]
    except (TypeError, ValueError):
        vals = [math.nan]
    if not all(math.isfinite(v) and 0.0 < v <= MAX_RUN_UP for v in vals):
        raise InvalidInputError(f"run_up must be back-off lengths in (0, {MAX_RUN_UP:g}] m, "
                                f"got {lengths!r}")  # fmt: skip
    return tuple(sorted(set(vals)))


def _tangent(ctx: PlanningContext, path) -> np.ndarray:
    """dq/du at the path's start (n,) (the timing law's spline through the waypoints), scaled
    so that the gripper origin starts moving at 1 m per unit u."""
    from jaxpivot.timing.spline import JointSpline

    spl = JointSpline.from_waypoints(np.asarray(path, float))
    _, dq, _ = spl.derivatives(np.array([0.0]))
    speed = float(np.linalg.norm(ctx.robot.jacobian(path[0])[:3] @ dq[0]))
    if speed < 1e-9:
        raise CandidateFailed("run-up: the gripper does not translate at the segment's start")
    return dq[0] / speed


def approach_direction(ctx: PlanningContext, path) -> np.ndarray:
    """The gripper origin's unit direction of motion at the path's start (world (3,))."""
    return ctx.robot.jacobian(path[0])[:3] @ _tangent(ctx, path)


def _line(ctx: PlanningContext, q0, t0, length: float) -> tuple[np.ndarray, float]:
    """Rows q0 - u t0 (densified, MAX_STEP) whose end puts the gripper origin ``length`` m
    from its start (two secant corrections of u), and that distance, m."""
    from jaxpivot.path.check import densify

    p0 = ctx.robot.gripper_pose(q0)[:3, 3]

    def dist(u):
        return float(np.linalg.norm(ctx.robot.gripper_pose(q0 - u * t0)[:3, 3] - p0))

    u = length
    for _ in range(2):
        got = dist(u)
        u = u * length / got if got > 1e-12 else u
    return densify(np.array([q0, q0 - u * t0]), MAX_STEP), dist(u)


def _back_path(ctx: PlanningContext, path, theta0: float, length: float):
    """(back-off rows (M, n) q0 -> q_b, gripper distance m, why shortened): the path's start
    tangent continued backwards, checked row by row; halved while a row collides or leaves
    the joint limits, refused below MIN_SHARE."""
    from jaxpivot.path.check import TimedChecker, verify_path

    q0 = np.asarray(path[0], float)
    t0 = _tangent(ctx, path)
    check = TimedChecker(ctx.robot, ctx.checker, float(theta0))
    tried, why = float(length), ""
    while tried >= MIN_SHARE * length * (1.0 - 1e-9):
        rows, dist = _line(ctx, q0, t0, tried)
        bad = verify_path(ctx.robot, check, rows, max_step=MAX_STEP)
        if bad is None:
            return rows, dist, (f"shortened ({why})" if why else "")
        why = f"at {tried * 1e3:.0f} mm it {check.why(rows[bad])}"
        tried *= 0.5
    raise CandidateFailed(f"run-up of {length * 1e3:.0f} mm refused: shorter than "
                          f"{MIN_SHARE:.0%} of it would still fail ({why})")


def velocity_limited(robot, traj, timing_options=None, share: float = 0.99) -> bool:
    """Whether some joint reaches ``share`` of its velocity limit on ``traj`` (5 ms samples;
    the limits of ``timing_options``, ``vel_limits`` and ``safety``, where it sets them):
    then a longer run-up cannot raise the speed there."""
    opts = timing_options or {}
    vmax = opts.get("vel_limits")
    vmax = np.asarray(robot.velocity_limits if vmax is None else vmax, float)
    t = np.linspace(0.0, float(traj.duration), max(int(traj.duration / 5e-3), 2) + 1)
    qd = traj.sample(t)[1]
    return bool(np.max(np.abs(qd) / vmax) >= share * float(opts.get("safety", 1.0)))


def run_up(ctx: PlanningContext, path, theta0: float, length: float) -> RunUp:
    """The run-up of ``length`` m before the pivot segment ``path`` ((N, n), rad) with the
    object at ``theta0`` (rad): see the module docstring. Raises CandidateFailed (refused: a
    collision or a joint limit too close, or the back-off's timing). The carrying grip along
    the back-off is checked by the caller (``hold_margin`` NaN until then; the braking pivot,
    :mod:`jaxpivot.task.braking`, holds the forcing tables)."""
    rows, dist, why = _back_path(ctx, path, theta0, float(length))
    back = timed_path(ctx, rows, 0.0, "timing (run-up back-off)", require="run-up back-off: ")
    pivot_path = np.concatenate([rows[::-1], np.asarray(path, float)[1:]])
    return RunUp(float(length), dist, rows, back, pivot_path, math.nan, why)
