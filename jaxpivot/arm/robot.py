"""One robot arm (numpy in/out, float64): kinematics, limits, the pivot plane, IK, collision.

``load_robot("baxter")`` reads ``robots/baxter/robot.toml`` (see :mod:`jaxpivot.arm.robot_file`),
builds the URDF model with Pinocchio and reduces it to one arm (``pin.buildReducedModel``: every
other joint, the fingers included, is locked at the value the file gives).

Frames and conventions
----------------------
* World = the robot's base frame (URDF root), z up, gravity (0, 0, −9.81) m/s² unless the file
  says otherwise.
* Gripper frame: the file's ``gripper_frame`` (Baxter: ``right_gripper``; z = approach axis,
  fingers close along y).
* Plane frame: fixed in the gripper frame; origin = pivot point, xy = the object's rotation
  plane, z = finger-closing axis. θ = 0 along plane x, counter-clockwise about plane z.
* ``gravity_in_plane(q) -> (g_p, α)`` for eq. 1, ``J θ̈ = m g_p r sin(θ + α) + τ_f``:
  α = π − β, β = atan2(g·ŷ_plane, g·x̂_plane), wrapped to (−π, π]; the frictionless rest angle is
  θ = π − α = β. Fingers horizontal, plane vertical, gravity along −ŷ_plane → (9.81, −π/2).
* ``r_perp(q, θ) = R_plane @ (−sin θ, cos θ, 0)``; ω0 = (v · r̂⊥)/r for the pivot velocity v
  (``jacobian(q, point=robot.pivot_point)[:3] @ dq``). See :mod:`jaxpivot.arm.transmission`.
* Jacobians are LOCAL_WORLD_ALIGNED, linear rows first: rows 0–2 = d(point position)/dq in the
  world frame, rows 3–5 = angular velocity in the world frame.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pinocchio as pin

import jaxpivot._checks as _checks
from jaxpivot.arm import transmission
from jaxpivot.arm.robot_file import RobotSpec, read_robot_file
from jaxpivot.errors import InvalidInputError, RobotFileError, UnreachablePoseError

__all__ = ["Robot", "load_robot", "shared_robot"]

STALL_STEP = 1e-12  # rad: an IK try whose step moves no joint more than this has stalled


def load_robot(name_or_path: str | os.PathLike = "baxter", *, arm: str | None = None) -> Robot:
    """Load a robot description: a name under ``robots/`` (or ``$JAXPIVOT_ROBOTS``) or a .toml path.

    ``arm``: which ``[arms.<arm>]`` table to use; None = the file's ``default_arm``.

    >>> robot = load_robot("baxter")            # right arm
    >>> robot.gripper_pose(robot.neutral).shape
    (4, 4)
    """
    return Robot(read_robot_file(name_or_path, arm))


_SHARED: dict = {}


def shared_robot(name: str = "baxter", arm: str | None = None) -> Robot:
    """``load_robot(name, arm=arm)``, loaded once per (name, arm) in this process.

    The integrated planner, the simulation and the CLI share it, so a scene's robot is built
    once (loading takes 50-70 ms). Use :func:`load_robot` for a private copy.
    """
    key = (str(name), arm)
    if key not in _SHARED:
        _SHARED[key] = load_robot(name, arm=arm)
    return _SHARED[key]


def _arm_models(spec: RobotSpec):
    """(model, collision model, gripper frame id) of the file's arm: the URDF reduced to the
    arm's joints, every other joint locked at the value the file gives (the other arms at
    their park or neutral pose, the fingers at their positions).

    Raises:
        RobotFileError: a joint or frame the file names is not in the URDF, a locked joint
            with more than one coordinate, the arm's joints not listed base to tip.
    """
    full = pin.buildModelFromUrdf(str(spec.urdf))
    geom = pin.buildGeomFromUrdf(full, str(spec.urdf), pin.COLLISION,
                                 package_dirs=list(spec.package_dirs))
    arm = spec.arm
    for key, names in ((f"arms.{arm.name}.joints", arm.joints),
                       (f"arms.{arm.name}.fingers.joints", arm.finger_joints),
                       ("locked", tuple(spec.locked))):
        for n in names:
            if not full.existJointName(n):
                raise RobotFileError(f"{key}: joint {n!r} is not in {spec.urdf.name}")
    if not full.existFrame(arm.gripper_frame):
        raise RobotFileError(f"arms.{arm.name}.gripper_frame: frame {arm.gripper_frame!r} "
                             f"is not in {spec.urdf.name}")
    q_ref = pin.neutral(full)
    values = dict(spec.locked)
    for other in spec.other_arms:
        values.update(zip(other.joints, other.park if other.park is not None
                          else other.neutral, strict=True))
        values.update(zip(other.finger_joints, other.finger_positions, strict=True))
    values.update(zip(arm.finger_joints, arm.finger_positions, strict=True))
    for name, value in values.items():
        if full.existJointName(name):
            j = full.joints[full.getJointId(name)]
            if j.nq != 1:
                raise RobotFileError(f"joint {name!r} has {j.nq} coordinates; only 1-dof "
                                     "joints can be locked at a value")
            q_ref[j.idx_q] = value
    lock = [full.getJointId(n) for n in full.names[1:] if n not in arm.joints]
    model, geom = pin.buildReducedModel(full, geom, lock, q_ref)
    order = [model.getJointId(n) for n in arm.joints]
    if order != sorted(order):
        raise RobotFileError(f"arms.{arm.name}.joints: list the joints base to tip "
                             f"(URDF order), got {list(arm.joints)}")
    return model, geom, model.getFrameId(arm.gripper_frame)


MAX_RESTARTS = 1000  # IK tries from random starts, at most (each up to max_iters steps)
MAX_IK_ITERS = 10_000  # damped least-squares steps per try, at most


def _ik_settings(restarts, max_iters, seed, pos_tol, rot_tol, damping) -> None:
    """InvalidInputError for IK settings that would hang (10^9 restarts on an unreachable
    pose), run no try at all, or compare against NaN."""
    _checks.integer("restarts", restarts, 0, MAX_RESTARTS)
    _checks.integer("max_iters", max_iters, 1, MAX_IK_ITERS)
    _checks.seed("seed", seed)
    for name, v in (("pos_tol", pos_tol), ("rot_tol", rot_tol), ("damping", damping)):
        _checks.positive(name, v)


class Robot:
    """A one-arm kinematic model. All arrays float64; q in rad, shape (nq,)."""

    def __init__(self, spec: RobotSpec):
        self.spec = spec
        arm = spec.arm
        self._model, self._geom, self._fid = _arm_models(spec)
        self._data = self._model.createData()
        self.name = spec.name
        self.arm = arm.name
        self.joint_names: tuple[str, ...] = arm.joints
        self.nq = int(self._model.nq)
        self._set_limits(arm)
        self.gravity_compensated: tuple[str, ...] = arm.gravity_compensated
        self.spring_mask = np.array([n in arm.gravity_compensated for n in arm.joints])
        self.d_hold = arm.d_hold              # m, carrying finger distance, or None
        self.finger_delay = float(arm.finger_delay)   # s, finger command -> fingers there
        self.d_range = arm.d_range            # m, (tightest, widest) finger distance, or None
        self.neutral = np.array(arm.neutral, dtype=np.float64)
        if not self.in_limits(self.neutral):
            raise RobotFileError(f"arms.{arm.name}.neutral: {self.neutral.tolist()} is outside "
                                 f"[{self.lower.tolist()}, {self.upper.tolist()}]")
        self.gravity = np.array(spec.gravity, dtype=np.float64)
        self._model.gravity.linear = self.gravity
        self.plane_in_gripper = np.array(arm.plane_in_gripper, dtype=np.float64)
        self.pivot_point = self.plane_in_gripper[:3, 3].copy()   # m, gripper frame
        self.touch_links = arm.touch_links
        self.srdf = spec.srdf

    def _set_limits(self, arm) -> None:
        """Position (rad), velocity (rad/s), acceleration (rad/s²) and effort (N m) limits,
        (n,) each: the robot file's where it gives them, else the URDF's."""
        m = self._model
        self.lower = _override(arm.lower, m.lowerPositionLimit, f"arms.{arm.name}.lower")
        self.upper = _override(arm.upper, m.upperPositionLimit, f"arms.{arm.name}.upper")
        if np.any(self.lower >= self.upper):
            raise RobotFileError(f"arms.{arm.name}: lower {self.lower.tolist()} must be below "
                                 f"upper {self.upper.tolist()}")
        self.velocity_limits = _override(arm.velocity_limits, m.velocityLimit,
                                         f"arms.{arm.name}.velocity_limits")
        self.acceleration_limits = np.array(arm.acceleration_limits, dtype=np.float64)
        self.effort_limits = _override(arm.effort_limits, m.effortLimit,
                                       f"arms.{arm.name}.effort_limits")   # N m, (n,)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, arm={self.arm!r}, nq={self.nq})"

    # -- input checking -------------------------------------------------------------------
    def check_q(self, q) -> np.ndarray:
        """q as a float64 (nq,) array; InvalidInputError for a wrong shape or NaN/inf."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.nq,):
            raise InvalidInputError(f"q must have shape ({self.nq},), got {q.shape}")
        if not np.isfinite(q).all():
            raise InvalidInputError(f"q must be finite, got {q.tolist()}")
        return q

    def in_limits(self, q, tol: float = 0.0) -> bool:
        """True when lower − tol ≤ q ≤ upper + tol for every joint (rad)."""
        q = self.check_q(q)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    # -- kinematics ---------------------------------------------------------------------------
    def gripper_pose(self, q) -> np.ndarray:
        """(4, 4) homogeneous transform of the gripper frame in the base frame (m)."""
        pin.framesForwardKinematics(self._model, self._data, self.check_q(q))
        return self._data.oMf[self._fid].homogeneous.copy()

    def jacobian(self, q, point=None) -> np.ndarray:
        """(6, nq) LOCAL_WORLD_ALIGNED Jacobian of the gripper frame, linear rows first.

        ``point``: optional offset (m, (3,)) in the gripper frame, e.g. ``self.pivot_point``:
        the linear rows then give that point's velocity, ``v = J[:3] @ dq`` (world frame).
        """
        q = self.check_q(q)
        p = None if point is None else _check_point(point)
        J = pin.computeFrameJacobian(self._model, self._data, q, self._fid,
                                     pin.LOCAL_WORLD_ALIGNED).copy()
        if p is not None:
            J[:3] = self._point_rows(J, p)
        return J

    def _point_rows(self, J: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The linear rows (3, nq) for the point ``p`` (m, gripper frame) from the frame's
        Jacobian J at the configuration Pinocchio's data holds: v_point = v + w x r."""
        r = self._data.oMf[self._fid].rotation @ p  # frame origin -> point, world
        skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        return J[:3] - skew @ J[3:]

    def point_velocities(self, q, dq, point=None) -> np.ndarray:
        """Linear velocities (world frame, (M, 3)) of the gripper frame's origin, or of
        ``point`` (m, (3,), gripper frame), at M configurations q (rad, (M, nq)) moving at dq
        ((M, nq), per unit of whatever dq is the rate of: rad/s gives m/s). The rows of
        :meth:`jacobian` times dq, the inputs checked once for the whole batch."""
        q = np.asarray(q, dtype=np.float64)
        dq = np.asarray(dq, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != self.nq or dq.shape != q.shape:
            raise InvalidInputError(f"q and dq must both have shape (M, {self.nq}), got "
                                    f"{q.shape} and {dq.shape}")  # fmt: skip
        if not (np.isfinite(q).all() and np.isfinite(dq).all()):
            raise InvalidInputError("q and dq must be finite")
        p = None if point is None else _check_point(point)
        lin = np.empty((q.shape[0], 3, self.nq))
        model, data, fid, frame = self._model, self._data, self._fid, pin.LOCAL_WORLD_ALIGNED
        for i in range(q.shape[0]):  # the arithmetic of jacobian(), row by row
            J = pin.computeFrameJacobian(model, data, q[i], fid, frame)
            lin[i] = J[:3] if p is None else self._point_rows(J, p)
        return np.einsum("mij,mj->mi", lin, dq)

    def plane_frame(self, q) -> np.ndarray:
        """(4, 4) rotation-plane frame in the base frame; origin = pivot point."""
        return self.gripper_pose(q) @ self.plane_in_gripper

    def gravity_in_plane(self, q) -> tuple[float, float]:
        """(g_p in m/s², α in rad) at configuration q; see the module docstring."""
        return transmission.gravity_in_plane(self.plane_frame(q)[:3, :3], self.gravity)

    def r_perp(self, q, theta) -> np.ndarray:
        """Unit vector (world, (3,)) the COM at object angle θ (rad) moves along for θ̇ > 0."""
        return transmission.r_perp_world(self.plane_frame(q)[:3, :3], theta)

    # -- dynamics -----------------------------------------------------------------------------
    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Joint torques τ = M(q) q̈ + C(q, q̇) q̇ + g(q) (N·m, (n,)) by Pinocchio's RNEA.

        ``q`` rad, ``qd`` rad/s, ``qdd`` rad/s², each (n,). Rigid links of the URDF only: the
        gravity springs of ``gravity_compensated`` joints are not in it (see
        :meth:`motor_torque`).
        """
        q, qd, qdd = self.check_q(q), self.check_q(qd), self.check_q(qdd)
        return pin.rnea(self._model, self._data, q, qd, qdd).copy()

    def gravity_torque(self, q) -> np.ndarray:
        """g(q): the joint torques that hold the arm still against gravity, N·m, (n,)."""
        zero = np.zeros(self.nq)
        return self.inverse_dynamics(q, zero, zero)

    def motor_torque(self, q, qd, qdd) -> np.ndarray:
        """What the motors supply, N·m, (n,): the RNEA torque minus the gravity torque of the
        joints whose static gravity load a spring carries (``gravity_compensated``); this is
        what ``effort_limits`` bound."""
        tau = self.inverse_dynamics(q, qd, qdd)
        if self.spring_mask.any():
            tau = tau - np.where(self.spring_mask, self.gravity_torque(q), 0.0)
        return tau

    # -- inverse kinematics -----------------------------------------------------------------
    def ik(self, pose, *, q_seed=None, seed: int = 0, restarts: int = 30,
           pos_tol: float = 1e-4, rot_tol: float = 1e-3, position_only: bool = False,
           max_iters: int = 150, damping: float = 1e-3) -> np.ndarray:
        """Joint vector within limits whose gripper pose matches ``pose`` ((4, 4), base frame).

        Damped least squares on the world-frame error (position in m, rotation vector in rad),
        clamped to the joint limits. The first try starts at ``q_seed`` (or ``neutral``); then
        ``restarts`` tries from uniform random q drawn by ``np.random.default_rng(seed)`` — the
        result is reproducible; a try ends early where its step moves no joint by more than
        ``STALL_STEP`` rad (stuck at a joint limit or a local minimum: the iterations left
        would repeat it). ``position_only`` ignores orientation. Raises
        UnreachablePoseError (with the smallest residuals found) when no try converges, and
        InvalidInputError for settings out of range (``restarts`` in [0, MAX_RESTARTS],
        ``max_iters`` in [1, MAX_IK_ITERS], tolerances and damping finite and > 0).
        """
        _ik_settings(restarts, max_iters, seed, pos_tol, rot_tol, damping)
        T = np.asarray(pose, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError(f"pose must be a finite (4, 4) transform, got {T.shape}")
        R_t = T[:3, :3]
        if np.abs(R_t.T @ R_t - np.eye(3)).max() > 1e-6:
            raise InvalidInputError("pose[:3, :3] must be a rotation matrix")
        p_t = T[:3, 3]
        rng = np.random.default_rng(seed)
        starts = [self.check_q(q_seed) if q_seed is not None else self.neutral]
        best = (math.inf, math.inf)
        rows = slice(0, 3) if position_only else slice(0, 6)
        # the loop's hot path: each quantity computed once (np.linalg.norm of a vector is
        # sqrt(x . x), np.clip is minimum(maximum(.)): the same arithmetic, less overhead)
        model, data, fid, frame = self._model, self._data, self._fid, pin.LOCAL_WORLD_ALIGNED
        lower, upper = self.lower, self.upper
        eye = np.eye(3 if position_only else 6)
        for attempt in range(restarts + 1):
            q = np.clip(starts[0] if attempt == 0 else rng.uniform(lower, upper), lower, upper)
            for _ in range(max_iters):
                pin.framesForwardKinematics(model, data, q)
                M = data.oMf[fid]
                R = M.rotation
                e = np.empty(6)
                e[:3] = p_t - M.translation
                e[3:] = R @ pin.log3(R.T @ R_t)
                ep = math.sqrt(e[:3].dot(e[:3]))
                er = 0.0 if position_only else math.sqrt(e[3:].dot(e[3:]))
                if ep < pos_tol and er < rot_tol:
                    return q
                if ep + er < best[0] + best[1]:
                    best = (ep, er)
                J = pin.computeFrameJacobian(model, data, q, fid, frame)[rows]
                lam = damping + 0.1 * min(ep + er, 1.0) ** 2
                dq = J.T @ np.linalg.solve(J @ J.T + lam * eye, e[rows])
                step = np.abs(dq).max()
                if step > 0.5:
                    dq *= 0.5 / step
                q_next = np.minimum(np.maximum(q + dq, lower), upper)
                if np.abs(q_next - q).max() <= STALL_STEP:
                    break  # a fixed point short of the tolerances (a joint limit, a local
                    # minimum): the iterations left would repeat it; the next try starts
                q = q_next
        raise UnreachablePoseError(
            f"IK failed after {restarts + 1} tries: best residual position {best[0]:.3g} m "
            f"(tol {pos_tol:g}), orientation {best[1]:.3g} rad (tol {rot_tol:g}); target "
            f"position {p_t.tolist()} m, rotation {R_t.tolist()}")

    # -- collision -----------------------------------------------------------------------------
    def collision_checker(self, obstacles=(), grasped=None, margin: float = 0.01):
        """A :class:`jaxpivot.arm.collision.CollisionChecker` for this arm, a scene and an object.

        ``obstacles``: ``Box``/``Cylinder`` (base frame); ``grasped``: ``ObjectShape`` or None;
        ``margin`` (m): pairs involving an obstacle or the object collide below this distance.
        """
        from jaxpivot.arm.collision import CollisionChecker

        return CollisionChecker(self, obstacles=obstacles, grasped=grasped, margin=margin)

    # -- internals shared with jaxpivot.arm.collision --------------------------------------------
    @property
    def pin_model(self):
        """The reduced Pinocchio model (shared; do not modify)."""
        return self._model

    @property
    def pin_geometry(self):
        """The reduced collision GeometryModel (pristine; copy before adding objects)."""
        return self._geom

    @property
    def gripper_frame_id(self) -> int:
        return self._fid

    @property
    def pin_data(self):
        """The Pinocchio Data this robot's own kinematics compute in (scratch: every call
        overwrites it; for hot loops that call Pinocchio directly, one thread at a time)."""
        return self._data


def _check_point(point) -> np.ndarray:
    """A point offset (m, (3,), gripper frame) as float64; InvalidInputError otherwise."""
    p = np.asarray(point, dtype=np.float64)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise InvalidInputError(f"point must be a finite 3-vector (m), got {point!r}")
    return p


def _override(value, urdf_value, key: str) -> np.ndarray:
    out = np.array(urdf_value if value is None else value, dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise RobotFileError(f"{key}: the URDF gives no finite value ({out.tolist()}); set it "
                             "in the robot file")
    return out

