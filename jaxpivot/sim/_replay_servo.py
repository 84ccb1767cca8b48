"""The batched replay's MuJoCo model: the arm driven by its own actuators, the grip by controls.

No Python runs per step in a replay on this model (:mod:`jaxpivot.sim._replay_batch` rolls it
out with ``mujoco.rollout``): every input is an open-loop control sequence.

* **Arm**: one general actuator per arm joint, ``force = ctrl - kp q - kd q'`` (gain 1, affine
  bias ``(0, -kp, -kd)``), clipped at the joint's effort limit (``forcerange``). The control is
  ``u = tau_ff + kp q_ref + kd q'_ref`` with ``tau_ff`` the reference's inverse dynamics less
  the gravity spring: the actuator applies feed-forward plus a PD servo on the tracking error,
  ``tau_ff + kp (q_ref - q) + kd (q'_ref - q')``. The gains are diagonal, ``kp = omega_n^2
  M_jj``, ``kd = 2 omega_n M_jj`` with ``M_jj`` the joint's diagonal of the arm's inertia
  (object included) at the release pose: per joint the critically damped loop of the
  computed-torque controller of :mod:`jaxpivot.sim._replay_engine` (whose gains are
  ``omega_n^2 M(q)``, the full matrix). Other servos (gains and latency, a first-order lag:
  actuator ``dyntype`` filter) are other ``gainprm``/``biasprm``/``dynprm`` of the same
  actuators (:class:`Servo`).
* **Gravity spring** (``robot.gravity_compensated``): an applied joint force
  (``qfrc_applied``, a control) equal to the joint's static gravity torque at the reference;
  the motor (the actuator, clipped) supplies the rest, as in the per-step engine.
* **Grip**: the object on its hinge (as :func:`jaxpivot.sim.mujoco_model.build_arm_model`
  builds it: damping mu, friction loss the release grip ``sigma_k (d0 - d)``) and an equality
  constraint, switched by a control (``eq_active``), that locks the hinge at the case's start
  angle until the fingers reach d (the command time plus the fingers' delay, i.e. the plan's
  ``t_release``). A locked carry is what the per-step engine computes wherever the carrying
  grip holds (the torque that keeps the object still stays below its Coulomb level
  ``sigma_k (d0 - d_hold)``: the object sticks), which :mod:`jaxpivot.sim._replay_batch`
  checks for every case.

The integrator is MuJoCo's ``implicitfast`` at the same dt (1e-4 s) by default, 2.5 times
cheaper per step than the per-step engine's RK4; on exp1 with the paper's noise the rest
angles of 16 samples agree with the per-step engine's to 0.006 deg (RK4: 0.005 deg).
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any, NamedTuple

import numpy as np

from jaxpivot.sim.mujoco_model import (
    HINGE,
    OBJECT_BODY,
    SOLIMP_HARD,
    _add_object,
    _check_dt,
    arm_spec,
    mujoco_module,
)


class Servo(NamedTuple):
    """Diagonal PD gains per arm joint: kp (n,) N m/rad, kd (n,) N m s/rad."""

    kp: np.ndarray
    kd: np.ndarray

    @classmethod
    def critical(cls, inertia_diag, omega_n: float) -> Servo:
        """Critically damped per joint at natural frequency ``omega_n`` (rad/s) for the joint
        inertias ``inertia_diag`` (n,) kg m^2."""
        m = np.asarray(inertia_diag, float)
        return cls(omega_n**2 * m, 2.0 * omega_n * m)

    @classmethod
    def scaled(cls, inertia_diag, kp, kd) -> Servo:
        """Per joint the acceleration gains ``kp`` (1/s^2) and ``kd`` (1/s) (one value or
        (n,)) times the joint inertias ``inertia_diag`` (n,) kg m^2."""
        m = np.asarray(inertia_diag, float)
        return cls(np.asarray(kp, float) * m, np.asarray(kd, float) * m)


@dataclasses.dataclass(eq=False)
class ServoArm:
    """The compiled servo-driven arm (see the module docstring).

    Attributes:
        model: ``mujoco.MjModel``. qpos_adr, dof_adr: the arm joints' addresses (n,).
        hinge_qpos, hinge_dof: the object hinge's addresses. link_body: the body the
            plane frame is fused into (the last arm link; ``plane_in_link`` (4, 4) the
            plane frame in it). servo: the gains in the model.
        limit: (n,) effort limits, N m. spring: (n,) bool, the spring-carried joints.
        control_spec: the ``mjtState`` bits of a control vector (ctrl, qfrc_applied,
            eq_active); ncontrol: its length. gravity_compensation: the arm's bodies carry
            MuJoCo's gravity compensation (:func:`build_servo_arm`). robot: the arm.
        law: the :mod:`jaxpivot.arm.controller` record whose controls the cases get (None:
            computed torque's feed-forward; a ``Servo``: its set-points and feed-forward).
    """

    model: Any
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    hinge_qpos: int
    hinge_dof: int
    link_body: int
    plane_in_link: np.ndarray
    servo: Servo
    limit: np.ndarray
    spring: np.ndarray
    control_spec: int
    ncontrol: int
    gravity_compensation: bool = False
    robot: Any = None
    law: Any = None

    def set_servo(self, servo: Servo) -> None:
        """Put the gains ``servo`` into the model's actuators."""
        self.servo = servo
        self.model.actuator_biasprm[:, 1] = -np.asarray(servo.kp, float)
        self.model.actuator_biasprm[:, 2] = -np.asarray(servo.kd, float)

    def sample_model(self, mu: float, theta_lock: float, release_level: float):
        """A copy of the model with hinge damping ``mu`` (N m s/rad), the release lock at
        ``theta_lock`` (rad) and the release grip's friction level (N m)."""
        m = copy.copy(self.model)
        m.dof_damping[self.hinge_dof] = float(mu)
        m.dof_frictionloss[self.hinge_dof] = float(release_level)
        m.eq_data[0, 0] = float(theta_lock)
        return m

    def controls(self, u, spring, locked) -> np.ndarray:
        """Control vectors (K, ncontrol) from actuator controls ``u`` (K, n) N m, spring
        torques ``spring`` (K, n) N m and the release lock ``locked`` (K,) bool."""
        K, nv = len(locked), self.model.nv
        out = np.zeros((K, self.ncontrol))
        nu = self.model.nu
        out[:, :nu] = u
        out[:, nu + self.dof_adr] = spring
        out[:, nu + nv] = locked
        return out

    def initial_state(self, q, qd, theta: float, theta_dot: float) -> np.ndarray:
        """The full physics state (mjSTATE_FULLPHYSICS) of the arm at (q, qd) rad, rad/s, the
        object at theta (rad) turning at theta_dot (rad/s); time 0."""
        mj = mujoco_module()
        d = mj.MjData(self.model)
        d.qpos[self.qpos_adr], d.qvel[self.dof_adr] = q, qd
        d.qpos[self.hinge_qpos], d.qvel[self.hinge_dof] = theta, theta_dot
        spec = mj.mjtState.mjSTATE_FULLPHYSICS
        out = np.zeros(mj.mj_stateSize(self.model, spec))
        mj.mj_getState(self.model, d, out, spec)
        return out


INTEGRATORS = ("rk4", "implicitfast", "euler")
"""MuJoCo integrators the batched replay may use."""


def build_servo_arm(robot, params, *, dt: float = 1e-4, integrator: str = "implicitfast",
                    gravity_compensation: bool = False) -> ServoArm:  # fmt: skip
    """The servo-driven arm of ``robot`` holding ``params`` (module docstring); gains zero
    until :meth:`ServoArm.set_servo`. ``integrator`` (:data:`INTEGRATORS`) at ``dt`` (s),
    contacts off. ``gravity_compensation``: the arm's bodies (not the object) carry MuJoCo's
    gravity compensation at the measured q, through the actuators of the motor joints (clipped
    with them at the effort limit: the joints' actuator force range) and passive on the
    spring-carried ones (a :class:`jaxpivot.arm.controller.Servo` with gravity compensation)."""
    mj = mujoco_module()
    dt = _check_dt(dt)
    spec, grip, (pos, quat) = arm_spec(robot, dt)
    _add_object(grip, params, dt, pos, quat)
    limit = np.asarray(robot.effort_limits, float)
    spring = np.asarray(robot.spring_mask, bool)
    on = mj.mjtLimited.mjLIMITED_TRUE
    for name, lim, sp in zip(robot.joint_names, limit, spring, strict=True):
        a = spec.add_actuator(name=f"jaxpivot_servo_{name}", target=name,
                              trntype=mj.mjtTrn.mjTRN_JOINT)  # fmt: skip
        a.gaintype, a.biastype = mj.mjtGain.mjGAIN_FIXED, mj.mjtBias.mjBIAS_AFFINE
        a.gainprm = [1.0] + [0.0] * 9
        a.biasprm = [0.0] * 10
        if gravity_compensation:  # the servo + its gravity share clipped together, per joint
            j = spec.joint(name)
            j.actgravcomp, j.actfrclimited = not sp, on
            j.actfrcrange = [-float(lim), float(lim)]
        else:
            a.forcelimited = on
            a.forcerange = [-float(lim), float(lim)]
    if gravity_compensation:
        for b in spec.bodies:
            if b.name != OBJECT_BODY:
                b.gravcomp = 1.0
    eq = spec.add_equality(name="jaxpivot_release_lock", type=mj.mjtEq.mjEQ_JOINT, name1=HINGE)
    eq.data = [0.0] * len(eq.data)
    eq.solref, eq.solimp = [2.0 * dt, 1.0], list(SOLIMP_HARD)
    spec.compiler.fusestatic = True  # the frozen bodies merged: half the cost per step
    model = spec.compile()
    model.opt.integrator = getattr(mj.mjtIntegrator, f"mjINT_{integrator.upper()}")
    jid = [mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names]
    h = mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, HINGE)
    obj = mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, OBJECT_BODY)
    link = int(model.body_parentid[obj])
    S = mj.mjtState
    cspec = int(S.mjSTATE_CTRL | S.mjSTATE_QFRC_APPLIED | S.mjSTATE_EQ_ACTIVE)
    n = len(jid)
    return ServoArm(
        model, np.array([model.jnt_qposadr[j] for j in jid]),
        np.array([model.jnt_dofadr[j] for j in jid]), int(model.jnt_qposadr[h]),
        int(model.jnt_dofadr[h]), link, _body_pose(model, obj), Servo(np.zeros(n), np.zeros(n)),
        limit, spring, cspec, mj.mj_stateSize(model, cspec), bool(gravity_compensation), robot,
    )  # fmt: skip


def _body_pose(model, body: int) -> np.ndarray:
    """(4, 4) pose of ``body`` in its parent body, m (the compiled model's body_pos/quat)."""
    mj = mujoco_module()
    R = np.zeros(9)
    mj.mju_quat2Mat(R, model.body_quat[body])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R.reshape(3, 3), model.body_pos[body]
    return T
