"""Straight Cartesian segments at constant gripper orientation (paper sec. VI-B.1, experiment 1).

:func:`plan_cartesian_line` moves the gripper frame's origin along the straight line from its
start position to a goal position while keeping the start orientation, by damped
Newton (differential IK) steps on the pose error, each seeded with the previous sample. The
step along the line adapts so that no joint moves more than ``resolution`` rad between
consecutive rows; every row is checked for joint limits and collisions.

Example::

    res = plan_cartesian_line(robot, checker, q0, robot.gripper_pose(q0)[:3, 3] - [0, 0, 0.2])
    res.positions          # (N, 3) on the vertical line, m, base frame
"""

from __future__ import annotations

import time

import numpy as np

from jaxpivot.errors import (
    GoalInCollisionError,
    InvalidInputError,
    NoPathFoundError,
    StartInCollisionError,
    UnreachablePoseError,
)
from jaxpivot.path.check import TimedChecker
from jaxpivot.path.records import PathResult, PathStatus

__all__ = ["follow_poses", "plan_cartesian_line", "rotation_log"]


def rotation_log(R) -> np.ndarray:
    """Rotation vector (3,) in rad of a rotation matrix (3, 3): axis * angle, angle in [0, pi]."""
    import pinocchio as pin

    return np.asarray(pin.log3(np.asarray(R, dtype=float)), dtype=float)


def _track(robot, q, target, lower, upper, *, tol, max_iter, damping):
    """Damped Newton steps towards the pose ``target`` (4, 4) from q; returns q or None.

    The arithmetic of ``robot.gripper_pose`` and ``robot.jacobian`` (linear rows first,
    LOCAL_WORLD_ALIGNED), called on Pinocchio directly: q stays finite and of the right shape
    inside the loop, so their input checks and copies are left out (the hot path of every
    Cartesian motion)."""
    import pinocchio as pin

    model, data, fid = robot.pin_model, robot.pin_data, robot.gripper_frame_id
    frame = pin.LOCAL_WORLD_ALIGNED
    p_t, R_t = target[:3, 3].copy(), target[:3, :3].copy()
    lo, hi = lower - 1e-9, upper + 1e-9
    q = q.copy()
    reg = damping**2 * np.eye(6)
    e = np.empty(6)
    for _ in range(max_iter):
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        e[:3] = p_t - M.translation
        e[3:] = pin.log3(R_t @ M.rotation.T)  # world-frame rotation error
        if np.abs(e).max() < tol:
            return q
        J = pin.computeFrameJacobian(model, data, q, fid, frame)
        q = q + J.T @ np.linalg.solve(J @ J.T + reg, e)
        if (q < lo).any() or (q > hi).any():
            return None
    return None


def _line_ends(robot, q_start, goal, orientation_tol):
    """(q0 (n,), start pose T0 (4, 4), goal position p1 (3,), m), validated."""
    q0 = np.asarray(q_start, dtype=float)
    if q0.shape != (robot.nq,) or not np.all(np.isfinite(q0)):
        raise InvalidInputError(f"q_start must be a finite joint vector ({robot.nq},), got {q0}")
    T0 = np.asarray(robot.gripper_pose(q0), dtype=float)
    g = np.asarray(goal, dtype=float)
    if g.shape == (4, 4):
        err = float(np.linalg.norm(rotation_log(g[:3, :3] @ T0[:3, :3].T)))
        if err > orientation_tol:
            raise InvalidInputError(
                f"goal orientation differs from the start's by {err:.4g} rad > orientation_tol="
                f"{orientation_tol}; a Cartesian line keeps the orientation constant")
        p1 = g[:3, 3]
    elif g.shape == (3,):
        p1 = g
    else:
        raise InvalidInputError(f"goal must be a position (3,) or a 4x4 pose, got shape {g.shape}")
    if not np.all(np.isfinite(p1)):
        raise InvalidInputError(f"goal contains NaN or inf: {p1}")
    return q0, T0, p1


def _follow_line(robot, check, q0, T0, p1, *, n, step, resolution, tol, max_iter, damping,
                 max_samples) -> list[np.ndarray]:
    """Joint rows (n,) along the line from T0's position to p1 at T0's orientation
    (:func:`follow_poses` with the pose at s the start pose moved by s (p1 - p0))."""
    p0 = T0[:3, 3].copy()
    length = float(np.linalg.norm(p1 - p0))
    target = T0.copy()

    def pose_at(s):
        target[:3, 3] = p0 + s * (p1 - p0)
        return target

    return follow_poses(robot, check, q0, pose_at, length, n=n, step=step,
                        resolution=resolution, tol=tol, max_iter=max_iter, damping=damping,
                        max_samples=max_samples)  # fmt: skip


def follow_poses(robot, check, q0, pose_at, length: float, *, n=None, step: float = 0.01,
                 resolution: float = 0.01, tol: float = 1e-7, max_iter: int = 30,
                 damping: float = 1e-4, max_samples: int = 20000,
                 what: str = "Cartesian line") -> list[np.ndarray]:
    """Joint rows (n,) tracking the gripper poses ``pose_at(s)`` ((4, 4), base frame) for s
    from 0 to 1, from ``q0`` (at pose_at(0)); ``length`` (m) is the motion's size in the
    units of ``step`` (the path's length; for a turn, the angle times a lever arm).

    s advances by steps that keep every joint step within ``resolution`` rad (halved on a
    failed or too large step, grown towards 80 % of the limit) and the motion within ``step``
    between rows; every row passes ``check`` (a :class:`~jaxpivot.path.check.TimedChecker`).
    Raises UnreachablePoseError (IK fails: limits, singularity, a jump), NoPathFoundError (a
    row collides) or GoalInCollisionError (the last one does); ``what`` names the motion in
    their messages.
    """
    lower, upper = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    ds_max = min(1.0 / max(1, (n or 2) - 1), step / max(length, 1e-12))
    qs = [q0]
    s, ds = 0.0, min(ds_max, 0.005 / max(length, 1e-9))
    while s < 1.0 and length > 0:
        if len(qs) > max_samples:
            raise UnreachablePoseError(f"{what} needs more than {max_samples} samples "
                                       f"(near a singularity at s={s:.4f})")
        s_next = min(1.0, s + ds)
        target = pose_at(s_next)
        q = _track(robot, qs[-1], target, lower, upper, tol=tol, max_iter=max_iter,
                   damping=damping)
        if q is None or np.max(np.abs(q - qs[-1])) > resolution:
            ds *= 0.5
            if ds * length < 1e-7:
                where = target[:3, 3].round(4).tolist()
                why = "joint limits or singularity" if q is None else "a jump in joint space"
                raise UnreachablePoseError(
                    f"{what} cannot be followed at s={s:.4f} (position {where} m): {why}")
            continue
        if not check(q):
            msg = (f"{what} collides at s={s_next:.4f} (position "
                   f"{target[:3, 3].round(4).tolist()} m): {check.why(q)}")
            raise (GoalInCollisionError if s_next == 1.0 else NoPathFoundError)(msg)
        qs.append(q)
        # next step: aim at 80 % of the joint-step limit (fewer rejected steps)
        step_q = float(np.max(np.abs(q - qs[-2])))
        grow = 1.5 if step_q == 0 else min(1.5, 0.8 * resolution / step_q)
        ds = min(ds_max, (s_next - s) * grow)
        s = s_next
    return qs


def plan_cartesian_line(robot, checker, q_start, goal, *, n: int | None = None,
                        step: float = 0.01, object_angle=None, resolution: float = 0.01,
                        orientation_tol: float = 1e-3,
                        tol: float = 1e-7, max_iter: int = 30, damping: float = 1e-4,
                        max_samples: int = 20000) -> PathResult:
    """A straight-line gripper motion at constant orientation, as a dense joint path.

    Args:
        robot: a ``jaxpivot.arm.robot`` model (``gripper_pose``, ``jacobian``, limits).
        checker: the scene's collision checker.
        q_start: start joint vector (n,), rad; the line starts at its gripper position.
        goal: goal gripper position (3,) in m, base frame, or a 4x4 pose whose orientation
            must equal the start orientation within ``orientation_tol`` rad.
        n: if given, at least ``n`` rows: consecutive rows are at most 1/(n-1) of the line
            apart (more rows where a joint would otherwise step by more than ``resolution``).
        step: largest Cartesian distance between consecutive rows, m.
        object_angle: object angle in the gripper, rad, for collision checks.
        resolution: largest joint step between consecutive rows, rad.
        tol: pose tracking tolerance per sample (m and rad).

    Returns:
        :class:`jaxpivot.path.records.PathResult` with status ``PathStatus.OK``; ``positions``
        lie on the segment and the orientation is constant within ``tol``.

    Raises:
        StartInCollisionError: the start collides or leaves the limits.
        UnreachablePoseError: the line leaves the workspace or joint limits (IK fails).
        GoalInCollisionError: the line's end collides.
        NoPathFoundError: the line collides in between (the message gives where and what).
    """
    t0 = time.perf_counter()
    q0, T0, p1 = _line_ends(robot, q_start, goal, orientation_tol)
    check = TimedChecker(robot, checker, object_angle)
    if not check(q0):
        raise StartInCollisionError(f"start configuration is invalid ({check.why(q0)})")
    qs = _follow_line(robot, check, q0, T0, p1, n=n, step=step, resolution=resolution, tol=tol,
                      max_iter=max_iter, damping=damping, max_samples=max_samples)
    q_path = np.array(qs)
    positions = np.array([robot.gripper_pose(q)[:3, 3] for q in q_path])
    return PathResult(q_path, positions, PathStatus.OK, (), (), time.perf_counter() - t0,
                      check.time, check.count)
