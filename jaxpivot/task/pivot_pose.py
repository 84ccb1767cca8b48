"""The gripper's orientation at a split's pivot pose P_i: turned so that gravity helps.

The paper's future work (sec. VII): "modify the orientation of the gripper in the pose chosen
for pivoting, so that the influence of gravity can be controlled". A split plan (Algorithm 2,
eq. 12) stops at P_i, pivots there and carries the object on to P_f; nothing in the task fixes
the gripper's orientation at P_i, only at the ends. The scene's ``[integration]
pivot_orientation_tolerance_deg`` says how far (the angle of the rotation, 0 to 180 deg) it may
differ from the planned path's orientation there (0: the path's, the paper's).

Where gravity helps: eq. 1, J theta'' = m g_p r sin(theta + alpha) - ..., has its stable
equilibrium at theta = pi - alpha, where the object hangs straight down. A pivot pose where
the object at theta_d hangs, R (cos theta_d, sin theta_d, 0) = g / |g| (R the plane frame,
world), has alpha = pi - theta_d and g_p = |g|: gravity pulls the object toward theta_d from
either side, friction damps its swing about it, and the landing depends far less on the launch.

:func:`pivot_turns` gives the candidate turns at a path point: the shortest rotation about the
pivot point that brings the object's theta_d axis down (or as far toward it as the tolerance
allows), that one turned further about the vertical through the pivot point by ``YAWS`` (which
keeps the object hanging: other reaches and run-up directions), the hanging pose tilted by
``TILTS`` about its horizontal in-plane axis (the object's equilibrium stays at theta_d, gravity
in the plane weakens to g_p = |g| cos(tilt): a weaker pull that needs a tighter grip to slide,
further from d0 and the drops past it, and leaves more of the swing to the launch), and half
of the first turn.
:func:`turned_pose` is the gripper pose it asks for, :func:`resolve_turn` a collision-free
joint vector for it.
Each try is a :class:`PivotPoseAttempt` in ``Plan.attempts``.
Angles in rad, lengths in m, world = robot base frame.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from jaxpivot.arm import transmission
from jaxpivot.errors import JaxPivotError
from jaxpivot.task._context import CandidateFailed, PlanningContext
from jaxpivot.task.records import StrategyAttempt

__all__ = ["PivotPoseAttempt", "PivotTurn", "pivot_turns", "resolve_turn", "turned_pose"]

# further turns about the vertical through the pivot point (rad), tried in this order: the
# hanging poses differ in where the approach axis points, so in reach, limits and collisions
YAWS = tuple(math.radians(y) for y in (30, -30, 60, -60, 90, -90, 120, -120, 150, -150, 180))
# tilts of the hanging pose about its horizontal in-plane axis (rad), tried in this order:
# alpha stays pi - theta_d, g_p = |g| cos(tilt) (exp3: 0.43 against the hanging pose's 0.39,
# benchmarks/RESULTS.md)
TILTS = tuple(math.radians(b) for b in (45, -45))
HALF = 0.5  # the share of the turn also tried
_AT_REST = 1e-6  # rad: the object at theta_d already hangs this close: nothing to turn


class PivotTurn(NamedTuple):
    """A rotation of the gripper about the pivot point at P_i (world frame)."""

    rotation: np.ndarray  # (3, 3): new plane frame = rotation @ the path's
    angle: float  # rad in [0, pi]: its angle
    axis: np.ndarray  # (3,) unit: its axis (world)
    g_p: float  # m/s^2: in-plane gravity at the turned pose
    alpha: float  # rad: eq. 1's alpha there
    hang_error: float  # rad: the angle between the object's theta_d axis and straight down
    label: str  # what it is, for the attempt's base ("hang", "hang, yaw +30 deg",
    # "tilt +45 deg", "half")
    family: str = "hang"  # "hang" (hanging, or toward it), "tilt" or "half": the split
    # solves one turn of each of "hang" and "tilt" per point, "half" where neither


@dataclasses.dataclass(frozen=True)
class PivotPoseAttempt(StrategyAttempt):
    """A turned pivot pose tried at a split point P_i (:mod:`jaxpivot.task.pivot_pose`).

    ``strategy`` is ``"pivot_pose"``; ``status`` ``"used"`` (the split's pivot is here),
    ``"failed"`` (IK, limits, collisions, the run-up or the action; ``reason`` says which) or
    ``"not_better"`` (planned, but another candidate of the split was likelier to succeed).

    Attributes (besides :class:`~jaxpivot.task.records.StrategyAttempt`'s):
        point: i, the path point P_i whose position the pose keeps.
        turn_angle: the rotation's angle from the path's orientation there, rad.
        turn_axis: its unit axis, world frame.
        g_p: in-plane gravity at the turned pose, m/s^2; alpha: eq. 1's alpha there, rad.
        success: the pivot's success estimate (the action's Monte Carlo probability), None
            where no action was solved.
    """

    point: int = -1
    turn_angle: float = 0.0
    turn_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    g_p: float = math.nan
    alpha: float = math.nan
    success: float | None = None


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: the rotation by ``angle`` (rad) about the unit ``axis`` (3,), (3, 3)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _angle_axis(R: np.ndarray) -> tuple[float, np.ndarray]:
    """The angle (rad, [0, pi]) and unit axis (3,) of a rotation (3, 3)."""
    c = float(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0))
    angle = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    n = float(np.linalg.norm(v))
    if n > 1e-9:
        return angle, v / n
    if angle < 1e-9:
        return 0.0, np.array([0.0, 0.0, 1.0])
    # a half turn: R = 2 a a^T - I
    M = 0.5 * (R + np.eye(3))
    k = int(np.argmax(np.diag(M)))
    a = M[:, k] / math.sqrt(max(M[k, k], 1e-300))
    return angle, a / np.linalg.norm(a)


def _hang_axis(R_plane: np.ndarray, theta_d: float) -> np.ndarray:
    """The object's axis at theta_d (plane x rotated by theta_d about plane z), world (3,)."""
    return R_plane @ np.array([math.cos(theta_d), math.sin(theta_d), 0.0])


def pivot_turns(R_plane, theta_d: float, gravity, tolerance: float) -> list[PivotTurn]:
    """Candidate turns of the pivot pose, the likeliest help first; [] when ``tolerance`` (rad)
    is 0 or the object at theta_d already hangs.

    ``R_plane`` (3, 3) is the path's plane frame at P_i (world), ``gravity`` (3,) m/s^2. The
    turns: the shortest rotation bringing the object's theta_d axis toward straight down, by
    the needed angle or the tolerance, whichever is smaller ("hang"); that one followed by
    ``YAWS`` about the vertical ("hang, yaw +30 deg": still hanging; kept where within the
    tolerance); where it hangs, the hanging pose tilted by each of ``TILTS`` about its in-plane
    axis perpendicular to the object at theta_d ("tilt +45 deg": alpha = pi - theta_d,
    g_p = |g| cos(tilt), hang_error = |tilt|; kept where within the tolerance); and ``HALF`` of
    the first ("half").
    """
    R = np.asarray(R_plane, float)
    g = np.asarray(gravity, float)
    down = g / np.linalg.norm(g)
    tol = float(tolerance)
    u = _hang_axis(R, theta_d)
    need = math.acos(float(np.clip(u @ down, -1.0, 1.0)))
    if not tol > 0 or need < _AT_REST:
        return []
    axis = np.cross(u, down)
    n = float(np.linalg.norm(axis))
    axis = axis / n if n > 1e-9 else R[:, 2]  # upside down: turn about the plane's normal
    step = min(need, tol)
    first = axis_rotation(axis, step)
    rots = [("hang" if step >= need else "toward hanging", "hang", first)]
    rots += [(f"hang, yaw {math.degrees(y):+.0f} deg", "hang", axis_rotation(down, y) @ first)
             for y in YAWS if step >= need]  # fmt: skip
    if step >= need:  # the tilts' axis: horizontal, in the hanging plane, across the object
        w = first @ R @ np.array([-math.sin(theta_d), math.cos(theta_d), 0.0])
        rots += [(f"tilt {math.degrees(b):+.0f} deg", "tilt", axis_rotation(w, b) @ first)
                 for b in TILTS]  # fmt: skip
    rots.append(("half", "half", axis_rotation(axis, HALF * step)))
    out = []
    for label, family, rot in rots:
        angle, ax = _angle_axis(rot)
        if angle > tol + 1e-9:
            continue
        g_p, alpha = transmission.gravity_in_plane(rot @ R, g)
        err = math.acos(float(np.clip(_hang_axis(rot @ R, theta_d) @ down, -1.0, 1.0)))
        out.append(PivotTurn(rot, angle, ax, float(g_p), float(alpha), err, label, family))
    return out


def turned_pose(robot, q, turn: PivotTurn) -> np.ndarray:
    """The gripper pose (4, 4) at joints ``q`` (rad) turned by ``turn`` about the pivot point
    (which stays where it is)."""
    T = robot.gripper_pose(q)
    p = robot.plane_frame(q)[:3, 3]
    out = np.eye(4)
    out[:3, :3] = turn.rotation @ T[:3, :3]
    out[:3, 3] = p - turn.rotation @ (p - T[:3, 3])
    return out


def resolve_turn(ctx: PlanningContext, q, turn: PivotTurn) -> np.ndarray:
    """A joint vector (n,) for the pose ``turn`` asks for at ``q``: IK seeded at ``q``, within
    the joint limits, free of collisions with the object held at theta0. Raises
    CandidateFailed with IK's or the checker's reason."""
    from jaxpivot.path.check import TimedChecker, resolve_target

    check = TimedChecker(ctx.robot, ctx.checker, ctx.scene.theta0)
    try:
        return resolve_target(ctx.robot, check, turned_pose(ctx.robot, q, turn), q_seed=q,
                              n_seeds=2, seed=ctx.seed, what="the turned pivot")  # fmt: skip
    except JaxPivotError as e:
        raise CandidateFailed(str(e)) from None


def turn_attempt(i: int, turn: PivotTurn, seed: int, status: str, reason: str = "",
                 success: float | None = None) -> PivotPoseAttempt:  # fmt: skip
    """The attempt record of ``turn`` at point ``i``."""
    base = f"P_{i} turned {math.degrees(turn.angle):.1f} deg ({turn.label})"
    return PivotPoseAttempt("pivot_pose", base, seed, status, reason, point=int(i),
                            turn_angle=float(turn.angle),
                            turn_axis=tuple(float(v) for v in turn.axis), g_p=turn.g_p,
                            alpha=turn.alpha, success=success)  # fmt: skip
