"""MuJoCo models for the replay: the arm holding the object on a hinge, and the hinge alone.

MuJoCo (pip ``mujoco``, the extra ``jaxpivot[mujoco]``) is imported only inside the functions
here (:func:`mujoco_module`), so jaxpivot imports without it; a missing package raises
:class:`MujocoMissingError` naming the install command.

The arm (:func:`build_arm_model`) is built from the same URDF Pinocchio reads
(``robot.spec.urdf``), with MuJoCo's own URDF parser:

* ``<visual>`` elements and the collisions that are meshes (Baxter's are ``.DAE``, which MuJoCo
  cannot read) are stripped; the primitive collisions stay, but contacts are switched off: the
  planner checks collisions, the replay judges dynamics. The finger ``<mimic>`` couplings are
  removed. ``<compiler fusestatic="false"/>`` keeps the gripper frame as a body;
  ``inertiafromgeom="false"`` takes the link inertias from ``<inertial>`` only, as Pinocchio does.
* Every joint but the planned arm's is frozen at the value :mod:`jaxpivot.arm.robot` locks it
  at (``[locked]``, the other arm's park/neutral pose, the finger positions; 0 otherwise): the
  joint is deleted and its displacement folded into its child body's pose.
* The arm's joints carry no damping, friction loss, armature or limits (the URDF's 0.7 N m s
  damping is dropped: Pinocchio's RNEA, which the planner's torque check uses, has none).
* The object: a body ``jaxpivot_plane`` fixed in the gripper body at ``robot.plane_in_gripper``
  (origin = pivot point, z = finger-closing axis) and in it a body ``jaxpivot_object`` on a hinge
  about plane z through the origin (hinge angle = theta, 0 along plane x), mass m at (r, 0, 0),
  isotropic central inertia ``diaginertia = (I, I, I)`` (no gyroscopic term, as the stop model
  assumes), damping mu and ``frictionloss`` = the grip's Coulomb torque (:meth:`ArmModel.set_grip`).
* Hard Coulomb friction (measured, see the notes): ``solreffriction = (2 dt, 1)`` and
  ``solimpfriction = (0.9999, 0.9999, 0.001, 0.5, 2)``; RK4 at dt = 1e-4 s by default.

The hinge alone (:func:`build_hinge_model`, :func:`hinge_rest_angles`) is the same object body
in a world whose gravity is the in-plane field ``g_p (cos beta, sin beta, 0)``, beta = pi - alpha
(so the gravity torque is ``m g_p r sin(theta + alpha)``, eq. 1): an independent check of
``jaxpivot.pivot.dynamics.rest_angle``.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from typing import Any, NamedTuple

import numpy as np

from jaxpivot.errors import InvalidInputError, JaxPivotError

__all__ = [
    "ArmModel",
    "HingeResult",
    "MujocoMissingError",
    "build_arm_model",
    "build_hinge_model",
    "hinge_rest_angles",
    "mujoco_module",
]

SOLIMP_HARD = (0.9999, 0.9999, 0.001, 0.5, 2.0)
"""``solimpfriction`` making MuJoCo's dry friction hard Coulomb (with ``solref = (2 dt, 1)``)."""

PLANE_BODY, OBJECT_BODY, HINGE = "jaxpivot_plane", "jaxpivot_object", "jaxpivot_hinge"


class MujocoMissingError(JaxPivotError, ImportError):
    """The ``mujoco`` package is not installed (``pip install jaxpivot[mujoco]``)."""


def mujoco_module():
    """The ``mujoco`` module, or :class:`MujocoMissingError` with the install command."""
    try:
        import mujoco
    except ModuleNotFoundError as exc:
        raise MujocoMissingError(
            "the MuJoCo replay needs the 'mujoco' package (>= 4.0.1): "
            "pip install 'jaxpivot[mujoco]'  (or: pip install mujoco)") from exc
    return mujoco


def _check_dt(dt) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and 1e-6 <= dt <= 1e-2):
        raise InvalidInputError(f"dt (MuJoCo time step) must lie in [1e-6, 1e-2] s, got {dt!r}")
    return dt


def _friction_settings(joint, dt: float) -> None:
    joint.solref_friction = [2.0 * dt, 1.0]
    joint.solimp_friction = list(SOLIMP_HARD)


def _add_object(parent, params, dt: float, pos, quat):
    """Plane body at (pos, quat) in ``parent``; the object body on the hinge inside it."""
    plane = parent.add_body(name=PLANE_BODY, pos=list(pos), quat=list(quat))
    obj = plane.add_body(name=OBJECT_BODY)
    obj.explicitinertial = True
    obj.mass = float(params.mass)
    obj.ipos = [float(params.r), 0.0, 0.0]
    obj.inertia = [float(params.inertia)] * 3
    hinge = obj.add_joint(name=HINGE, type=_mj().mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0])
    hinge.damping = [float(params.mu), 0.0, 0.0]   # MuJoCo 4: (linear, higher orders)
    hinge.frictionloss = 0.0
    hinge.armature = 0.0
    _friction_settings(hinge, dt)
    return plane


def _mj():
    return mujoco_module()


# ---------------------------------------------------------------------------------------------
# the arm


@dataclasses.dataclass(eq=False)
class ArmModel:
    """A compiled MuJoCo model of one arm holding the object, and its data (mutable state).

    Attributes:
        model, data: ``mujoco.MjModel`` / ``mujoco.MjData``.
        joint_names: the arm's joints (``robot.joint_names``).
        qpos_adr, dof_adr: their qpos / dof addresses, (n,) int, in that order.
        hinge_qpos, hinge_dof: the object hinge's addresses.
        gripper_body, plane_body: body ids of the gripper frame and of the plane frame.
        params: the object (``ObjectParams``) it was built with.
    """

    model: Any
    data: Any
    joint_names: tuple[str, ...]
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    hinge_qpos: int
    hinge_dof: int
    gripper_body: int
    plane_body: int
    params: Any

    def set_grip(self, d: float | None) -> float:
        """Set the hinge's friction loss to the grip at finger distance ``d`` (m):
        ``sigma_k (d0 - d)`` N m, 0 where ``d >= d0``; ``None`` locks the object (a friction
        level of 1e3 N m, far above any torque on it). Returns the level, N m."""
        p = self.params
        level = 1e3 if d is None else max(float(p.sigma_k) * (float(p.d0) - float(d)), 0.0)
        self.model.dof_frictionloss[self.hinge_dof] = level
        return level

    def set_object(self, params) -> None:
        """Use the friction of ``params`` (mu as the hinge damping, sigma_k and d0 in
        :meth:`set_grip`); mass, r and inertia stay those the model was built with."""
        self.params = params
        self.model.dof_damping[self.hinge_dof] = float(params.mu)

    def set_state(self, q, qd, theta: float, theta_dot: float = 0.0) -> None:
        """Arm at (q rad, qd rad/s), object at theta (rad) turning at theta_dot (rad/s)
        relative to the gripper; time 0; forward kinematics done."""
        d = self.data
        _mj().mj_resetData(self.model, d)
        d.qpos[self.qpos_adr] = q
        d.qvel[self.dof_adr] = qd
        d.qpos[self.hinge_qpos] = theta
        d.qvel[self.hinge_dof] = theta_dot
        _mj().mj_forward(self.model, d)

    def frame(self, body: int) -> np.ndarray:
        """(4, 4) pose of body ``body`` in the world (= robot base) frame, m."""
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[body].reshape(3, 3)
        T[:3, 3] = self.data.xpos[body]
        return T

    def gripper_pose(self) -> np.ndarray:
        """(4, 4) gripper-frame pose at the current state (after ``mj_forward``), m."""
        return self.frame(self.gripper_body)

    def plane_frame(self) -> np.ndarray:
        """(4, 4) rotation-plane frame (origin = pivot point) at the current state, m."""
        return self.frame(self.plane_body)


def _lock_values(robot) -> dict[str, float]:
    """Joint -> value for every joint the robot locks (as :class:`jaxpivot.arm.robot.Robot`)."""
    spec = robot.spec
    values = dict(spec.locked)
    for other in spec.other_arms:
        pose = other.park if other.park is not None else other.neutral
        values.update(zip(other.joints, (float(v) for v in pose), strict=True))
        values.update(zip(other.finger_joints, (float(v) for v in other.finger_positions),
                          strict=True))  # fmt: skip
    arm = spec.arm
    values.update(zip(arm.finger_joints, (float(v) for v in arm.finger_positions), strict=True))
    return values


def urdf_for_mujoco(path) -> str:
    """The URDF at ``path`` as text MuJoCo loads: no visuals, no mesh collisions, no mimic
    tags, with ``<mujoco><compiler fusestatic="false" .../></mujoco>``."""
    root = ET.parse(path).getroot()
    for link in root.findall("link"):
        for v in link.findall("visual"):
            link.remove(v)
        for c in link.findall("collision"):
            if c.find("geometry/mesh") is not None:
                link.remove(c)
    for joint in root.findall("joint"):
        for m in joint.findall("mimic"):
            joint.remove(m)
    for old in root.findall("mujoco"):
        root.remove(old)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", fusestatic="false", discardvisual="true",
                  inertiafromgeom="false", angle="radian")  # fmt: skip
    return ET.tostring(root, encoding="unicode")


def _freeze(spec, joint, value: float) -> None:
    """Delete ``joint`` and fold its displacement ``value`` (rad or m) into its body's pose."""
    mj = _mj()
    body = joint.parent
    if np.linalg.norm(np.asarray(joint.pos)) > 1e-12:
        raise InvalidInputError(f"joint {joint.name!r}: only joints at their body's origin "
                                f"can be frozen (pos {list(joint.pos)})")  # fmt: skip
    axis = np.asarray(joint.axis, float)
    axis = axis / np.linalg.norm(axis)
    quat = np.asarray(body.quat, float)
    if joint.type == mj.mjtJoint.mjJNT_HINGE:
        dq = np.zeros(4)
        mj.mju_axisAngle2Quat(dq, axis, float(value))
        out = np.zeros(4)
        mj.mju_mulQuat(out, quat, dq)
        body.quat = out
    elif joint.type == mj.mjtJoint.mjJNT_SLIDE:
        R = np.zeros(9)
        mj.mju_quat2Mat(R, quat / np.linalg.norm(quat))
        body.pos = np.asarray(body.pos, float) + R.reshape(3, 3) @ (axis * float(value))
    else:
        raise InvalidInputError(f"joint {joint.name!r}: only hinge/slide joints can be frozen")
    spec.delete(joint)


def arm_spec(robot, dt: float):
    """(spec, gripper body, plane pose (pos, quat)): the ``MjSpec`` of ``robot``'s arm alone
    (frozen joints, no damping or limits, options set: see the module docstring) and where the
    rotation plane sits in its gripper body (m, unit quaternion)."""
    mj = mujoco_module()
    spec = mj.MjSpec.from_string(urdf_for_mujoco(robot.spec.urdf))
    arm = set(robot.joint_names)
    values = _lock_values(robot)
    for joint in list(spec.joints):
        if joint.name in arm:
            joint.damping, joint.frictionloss, joint.armature = [0.0, 0.0, 0.0], 0.0, 0.0
            joint.limited = mj.mjtLimited.mjLIMITED_FALSE
        else:
            _freeze(spec, joint, values.get(joint.name, 0.0))
    grip = spec.body(robot.spec.arm.gripper_frame)
    if grip is None:
        raise InvalidInputError(f"gripper frame {robot.spec.arm.gripper_frame!r} is not a "
                                f"body of the MuJoCo model")  # fmt: skip
    P = robot.plane_in_gripper
    quat = np.zeros(4)
    mj.mju_mat2Quat(quat, np.ascontiguousarray(P[:3, :3]).reshape(-1))
    _options(spec, dt, robot.gravity)
    return spec, grip, (P[:3, 3], quat)


def build_arm_model(robot, params, *, dt: float = 1e-4) -> ArmModel:
    """The arm of ``robot`` (a :class:`jaxpivot.arm.robot.Robot`) holding the object ``params``
    (``ObjectParams``) on its hinge, as MuJoCo model + data (see the module docstring).

    Integrator RK4 at time step ``dt`` (s), gravity ``robot.gravity``, contacts off. The grip
    starts locked (:meth:`ArmModel.set_grip`)."""
    mj = mujoco_module()
    dt = _check_dt(dt)
    spec, grip, (pos, quat) = arm_spec(robot, dt)
    _add_object(grip, params, dt, pos, quat)
    model = spec.compile()
    data = mj.MjData(model)
    jid = [mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names]
    h = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, HINGE)
    out = ArmModel(
        model, data, tuple(robot.joint_names),
        np.array([model.jnt_qposadr[j] for j in jid]), np.array([model.jnt_dofadr[j] for j in jid]),
        int(model.jnt_qposadr[h]), int(model.jnt_dofadr[h]),
        mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, robot.spec.arm.gripper_frame),
        mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, PLANE_BODY), params,
    )  # fmt: skip
    out.set_grip(None)
    return out


def _options(spec, dt: float, gravity) -> None:
    mj = _mj()
    spec.option.timestep = dt
    spec.option.integrator = mj.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [float(g) for g in gravity]
    spec.option.disableflags |= int(mj.mjtDisableBit.mjDSBL_CONTACT)


# ---------------------------------------------------------------------------------------------
# the hinge alone


def build_hinge_model(params, g_p: float, alpha: float, *, dt: float = 1e-4):
    """(model, data): the object on its hinge alone, in-plane gravity g_p (m/s^2) at angle alpha
    (rad, eq. 1); friction loss 0 until set (``model.dof_frictionloss[0]``)."""
    mj = mujoco_module()
    dt = _check_dt(dt)
    spec = mj.MjSpec()
    _add_object(spec.worldbody, params, dt, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    beta = math.pi - float(alpha)
    _options(spec, dt, (g_p * math.cos(beta), g_p * math.sin(beta), 0.0))
    model = spec.compile()
    return model, mj.MjData(model)


class HingeResult(NamedTuple):
    """Rest angles of the hinge alone, each (N,).

    theta_f: angle where the rule below stopped, rad. t_rest: simulated time then, s.
    settled: True where the stopping rule fired before ``t_max``.
    """

    theta_f: np.ndarray
    t_rest: np.ndarray
    settled: np.ndarray


def settle_rule(omega: float, tol: float) -> bool:
    """The replay's stopping rule on the object's relative rate ``omega`` (rad/s): at rest
    when ``|omega| <= tol`` at two checks in a row (every ``chunk`` of simulated time, see
    :func:`hinge_rest_angles`), so a reversal passing through 0 does not stop it."""
    return abs(omega) <= tol


def hinge_rest_angles(params, theta0, omega0, d, g_p, alpha, *, dt: float = 1e-4,
                      t_max: float = 20.0, chunk: float = 0.01,
                      omega_tol: float = 1e-6) -> HingeResult:  # fmt: skip
    """Rest angles in MuJoCo of the hinge alone for N cases (all arguments broadcast to (N,)).

    Each case: RK4 at ``dt`` from (theta0 rad, omega0 rad/s) with damping mu and friction
    loss ``sigma_k (d0 - d)``; stopped at the first ``chunk`` boundary (s) where
    ``|theta'| <= omega_tol`` (rad/s) at two boundaries in a row, or at ``t_max`` (s; then
    ``settled`` is False). A creeping object approaches its limit angle at a rate lambda
    (1/s), so the stop leaves ``omega_tol / lambda`` rad to go: 2e-6 rad for lambda = 0.5/s.
    A stuck object still drifts at ~1e-7 rad/s (MuJoCo's friction constraint is soft to
    1e-4), below ``omega_tol``.
    """
    mj = mujoco_module()
    args = np.broadcast_arrays(*(np.asarray(a, float).reshape(-1) for a in
                                 (theta0, omega0, d, g_p, alpha)))  # fmt: skip
    n_chunk = max(1, round(chunk / dt))
    out = np.empty((3, args[0].size))
    cache: dict = {}
    for i, (th, om, di, gp, al) in enumerate(zip(*args, strict=True)):
        key = (gp, al)
        if key not in cache:
            cache = {key: build_hinge_model(params, gp, al, dt=dt)}
        model, data = cache[key]
        mj.mj_resetData(model, data)
        model.dof_frictionloss[0] = float(params.sigma_k) * (float(params.d0) - di)
        data.qpos[0], data.qvel[0] = th, om
        calm = 0
        while data.time < t_max and calm < 2:
            mj.mj_step(model, data, nstep=n_chunk)
            calm = calm + 1 if settle_rule(data.qvel[0], omega_tol) else 0
        settled = calm >= 2
        out[:, i] = data.qpos[0], data.time, settled
    return HingeResult(out[0], out[1], out[2].astype(bool))
