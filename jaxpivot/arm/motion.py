"""The gripper's motion along a timed joint trajectory, as the grasped object feels it.

For the stop model (issue 13) the object's swing relative to the gripper is driven by how the
rotation-plane frame moves: the pivot point's classical acceleration a_P, the frame's angular
velocity Ω and angular acceleration Ω̇, and the plane's orientation R (which turns gravity in the
plane). :func:`gripper_motion` computes them with Pinocchio at joint samples (q, q̇, q̈) and
:func:`plane_channels` expresses them in the plane frame, the numbers the pivot side's
``jaxpivot.pivot.forcing.Forcing`` table holds (the arm side never imports the pivot side; the
task layer joins the two).

Frames: world = the robot's base frame; ``R`` has the plane axes as columns (x = θ = 0, z = the
finger-closing axis); the pivot point is the plane frame's origin. Units: m, s, rad.

Kinematics: with ``J`` the pivot point's LOCAL_WORLD_ALIGNED Jacobian, v_P = J_lin q̇ and
a_P = J_lin q̈ + J̇_lin q̇ (the classical acceleration, not the spatial one); Ω = J_ang q̇ and
Ω̇ = J_ang q̈ + J̇_ang q̇. Pinocchio gives the gripper frame origin's classical acceleration
(``getFrameClassicalAcceleration``); the pivot point, rigidly offset by ρ (world), adds
Ω̇ × ρ + Ω × (Ω × ρ).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from jaxpivot.errors import InvalidInputError

__all__ = ["GripperMotion", "PlaneChannels", "gripper_motion", "plane_channels"]


class GripperMotion(NamedTuple):
    """The plane frame's motion at M samples (world frame)."""

    R: np.ndarray  # (M, 3, 3) plane axes as columns
    position: np.ndarray  # (M, 3) pivot point, m
    velocity: np.ndarray  # (M, 3) pivot-point velocity, m/s
    accel: np.ndarray  # (M, 3) pivot-point classical acceleration, m/s^2
    omega: np.ndarray  # (M, 3) angular velocity of the gripper, rad/s
    omega_dot: np.ndarray  # (M, 3) its angular acceleration, rad/s^2


class PlaneChannels(NamedTuple):
    """The motion in plane coordinates: what a forcing table holds (each per sample)."""

    gravity: np.ndarray  # (M, 2) gravity's plane x, y components, m/s^2
    accel: np.ndarray  # (M, 2) a_P's plane x, y components, m/s^2
    velocity: np.ndarray  # (M, 2) v_P's plane x, y components, m/s
    omega: np.ndarray  # (M, 3) Ω in plane coordinates, rad/s
    omega_dot_z: np.ndarray  # (M,) z . Ω̇ (about the plane normal), rad/s^2


def _samples(robot, q, qd, qdd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    arrs = [np.atleast_2d(np.asarray(x, dtype=np.float64)) for x in (q, qd, qdd)]
    shape = arrs[0].shape
    if any(a.shape != shape for a in arrs) or shape[1] != robot.nq:
        raise InvalidInputError(f"q, qd, qdd must all have shape (M, {robot.nq}); got "
                                f"{[a.shape for a in arrs]}")
    if not all(np.all(np.isfinite(a)) for a in arrs):
        raise InvalidInputError("q, qd, qdd must be finite")
    return arrs[0], arrs[1], arrs[2]


def gripper_motion(robot, q, qd, qdd) -> GripperMotion:
    """The plane frame's pose and motion at joint samples ``q``, ``qd``, ``qdd`` ((M, n) each, or
    (n,) for one sample): rad, rad/s, rad/s². Returns a :class:`GripperMotion` (world frame)."""
    q, qd, qdd = _samples(robot, q, qd, qdd)
    model, data, fid = robot.pin_model, robot.pin_model.createData(), robot.gripper_frame_id
    Tpg = robot.plane_in_gripper
    m = len(q)
    origin, lin_v, lin_a, w, wd = (np.empty((m, 3)) for _ in range(5))
    rot_g = np.empty((m, 3, 3))
    frame = pin.LOCAL_WORLD_ALIGNED
    for i in range(m):
        pin.forwardKinematics(model, data, q[i], qd[i], qdd[i])
        pin.updateFramePlacements(model, data)
        oMf = data.oMf[fid]
        v = pin.getFrameVelocity(model, data, fid, frame)
        a = pin.getFrameClassicalAcceleration(model, data, fid, frame)
        rot_g[i], origin[i] = oMf.rotation, oMf.translation
        lin_v[i], lin_a[i], w[i], wd[i] = v.linear, a.linear, v.angular, a.angular
    rho = rot_g @ Tpg[:3, 3]  # gripper origin -> pivot, world, (m, 3)
    rots = rot_g @ Tpg[:3, :3]
    out = {"position": origin + rho, "velocity": lin_v + np.cross(w, rho),
           "accel": lin_a + np.cross(wd, rho) + np.cross(w, np.cross(w, rho)),
           "omega": w, "omega_dot": wd}  # fmt: skip
    return GripperMotion(R=rots, **out)


def plane_channels(motion: GripperMotion, gravity) -> PlaneChannels:
    """:class:`PlaneChannels` of ``motion``: every vector expressed in the plane frame.

    ``gravity``: the world's gravity, m/s², (3,) (``robot.gravity``).
    """
    g = np.asarray(gravity, dtype=np.float64)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise InvalidInputError(f"gravity must be a finite 3-vector (m/s^2), got {gravity!r}")
    Rt = np.swapaxes(motion.R, 1, 2)

    def local(v):
        return np.einsum("mij,mj->mi", Rt, v)

    return PlaneChannels(
        gravity=np.einsum("mij,j->mi", Rt, g)[:, :2],
        accel=local(motion.accel)[:, :2],
        velocity=local(motion.velocity)[:, :2],
        omega=local(motion.omega),
        omega_dot_z=local(motion.omega_dot)[:, 2],
    )
