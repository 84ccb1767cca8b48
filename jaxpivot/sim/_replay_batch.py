"""Batched replays: many runs of :func:`jaxpivot.sim._replay_engine.run` at once, no Python
per step.

Each case (:class:`Case`: a reference, a finger schedule, the object's start and its friction)
runs on the servo-driven arm of :mod:`jaxpivot.sim._replay_servo` from ``mujoco.rollout``
(C, one thread per core), its inputs precomputed as open-loop controls:

* the actuator controls ``u = tau_ff + kp q_ref + kd q'_ref``, with the feed-forward
  ``tau_ff = M(q_ref) q''_ref + b(q_ref, q'_ref) - spring(q_ref)``: MuJoCo's joint-space
  inertia and bias (Coriolis + gravity) of the arm, the object at the angle and rate the case
  expects (``Case.theta_ff``), evaluated every ``ff_every`` steps and interpolated linearly
  (the reference's acceleration enters exactly at every step, so the braking's jump in
  q''_ref is not smeared);
* the gravity spring as an applied joint force, the release lock (off from ``t_release``).

The rollout runs in spans of ``span`` steps; after each the per-step engine's rules are applied
at its 10 ms boundaries (same step counts): settled when ``|theta'| <= omega_tol`` at two
boundaries in a row after the reference is at rest and the release is past; handed over to the
hinge alone (the same object in the plane's gravity field at that pose) once the arm moves
slower than 1e-5 rad/s 20 ms after the reference came to rest; stopped at ``t_end +
t_swing_max``. The hand-overs of all blocks run on the hinge alone together at the end
(:mod:`jaxpivot.sim._replay_tail`). The motor torque demand ``u - kp q - kd q'`` (before the
clip) is measured at every step the arm is simulated.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from jaxpivot.errors import InvalidInputError
from jaxpivot.sim._replay_engine import Grip, Reference
from jaxpivot.sim._replay_servo import Servo, ServoArm
from jaxpivot.sim._replay_tail import TAILS, Handoff, hinge_state, run_tail
from jaxpivot.sim.mujoco_model import mujoco_module


class Case(NamedTuple):
    """One batched replay: ``ref`` (from its t0), ``grip``, the object at ``theta`` (rad)
    turning at ``omega`` (rad/s) relative to the gripper at t0; ``params`` the true object;
    ``theta_ff(t)``: (angle rad, rate rad/s) arrays at the reference's grid times that the
    feed-forward assumes for the object (e.g. the nominal run's); ``start_error``: the arm's
    (e, ė) behind the reference at t0 (None: on it)."""

    ref: Reference
    grip: Grip
    theta: float
    omega: float
    params: object
    theta_ff: tuple[np.ndarray, np.ndarray]
    start_error: tuple[np.ndarray, np.ndarray] | None = None


class BatchResult(NamedTuple):
    """Per case (N,): theta_f rad, t_rest s (from each t0), settled, torque_ratio (N, n)
    largest |motor demand| / effort limit per joint, steps, handed (went on on the hinge),
    held: the carrying grip holds the object on the case's reference until the release (the
    torque needed stays below ``HOLD_MARGIN`` times its level); where it does not, the case
    is not run (NaN, zeros): a slipping carry is the per-step engine's to replay."""

    theta_f: np.ndarray
    t_rest: np.ndarray
    settled: np.ndarray
    torque_ratio: np.ndarray
    steps: np.ndarray
    handed: np.ndarray
    held: np.ndarray


HOLD_MARGIN = 0.95
"""A case's carry counts as held where the torque that holds the object is below this share
of the carrying grip's Coulomb level (the rest covers the feed-forward grid's interpolation
and the arm's tracking error)."""


def _grip_levels(params, grip: Grip) -> tuple[float, float]:
    """(carrying, release) grip friction levels, N m (inf: carried locked)."""
    def level(d):
        return max(float(params.sigma_k) * (float(params.d0) - float(d)), 0.0)

    hold = math.inf if grip.d_hold is None else level(grip.d_hold)
    return hold, level(grip.d)


class _Probe:
    """Inverse dynamics pieces on the servo model: M_aa, bias_a, spring at a state."""

    def __init__(self, sa: ServoArm):
        mj = mujoco_module()
        self.mj, self.sa = mj, sa
        self.d = mj.MjData(sa.model)
        nv = sa.model.nv
        self.M = np.zeros((nv, nv))
        self.rne = np.zeros(nv)
        self.idx = np.ix_(sa.dof_adr, sa.dof_adr)

    def at(self, q, qd, theta, omega):
        """(M_aa (n, n), bias_a (n,), spring (n,), M_ha (n,), bias_h) at arm (q, qd), object
        (theta, omega): the arm's inertia, bias and gravity spring, and the hinge's row of
        the inertia and its bias (the torque that holds the object still is
        ``M_ha q'' + bias_h``), N m, kg m^2."""
        mj, sa, d, m = self.mj, self.sa, self.d, self.sa.model
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[sa.qpos_adr], d.qpos[sa.hinge_qpos] = q, theta
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_crb(m, d)
        mj.mj_fullM(m, d, self.M)
        spring = np.zeros(len(sa.dof_adr))
        if sa.spring.any():
            mj.mj_comVel(m, d)
            mj.mj_rne(m, d, 0, self.rne)
            spring = np.where(sa.spring, self.rne[sa.dof_adr], 0.0)
        d.qvel[sa.dof_adr], d.qvel[sa.hinge_dof] = qd, omega
        mj.mj_comVel(m, d)
        mj.mj_rne(m, d, 0, self.rne)
        h = sa.hinge_dof
        return (self.M[self.idx].copy(), self.rne[sa.dof_adr].copy(), spring,
                self.M[h, sa.dof_adr].copy(), float(self.rne[h]))  # fmt: skip


def case_controls(sa: ServoArm, probe: _Probe, case: Case,
                  ff_every: int) -> tuple[np.ndarray, float]:  # fmt: skip
    """(control vectors (K, ncontrol), K = the reference's length (module docstring); the
    largest torque, N m, that holds the object still on the reference before the release)."""
    ref, dt = case.ref, float(sa.model.opt.timestep)
    K = ref.q.shape[0]
    grid = np.unique(np.r_[np.arange(0, K, ff_every), K - 1])
    th, om = case.theta_ff
    pieces = [probe.at(ref.q[j], ref.qd[j], th[j], om[j]) for j in grid]
    M, b, sp, Mh, bh = (np.array([p[i] for p in pieces]) for i in range(5))
    steps = np.arange(K)
    hi = np.clip(np.searchsorted(grid, steps, side="right"), 1, len(grid) - 1)
    lo = hi - 1
    w = (steps - grid[lo]) / np.maximum(grid[hi] - grid[lo], 1)

    def lerp(a):  # linear in time between the grid points, per step
        ww = w.reshape((K,) + (1,) * (a.ndim - 1))
        return a[lo] * (1.0 - ww) + a[hi] * ww

    Mi, bi, si = lerp(M), lerp(b), lerp(sp)
    need = np.einsum("kj,kj->k", lerp(Mh), ref.qdd) + lerp(bh)
    if sa.law is None:
        tau = np.einsum("kij,kj->ki", Mi, ref.qdd) + bi - si
    else:  # a servo: its feed-forward (the exported efforts) or none
        from jaxpivot.sim._replay_control import feed_forward

        tau = feed_forward(sa.robot, sa.law, ref.q, ref.qd, ref.qdd)
        if sa.gravity_compensation:  # the springs: MuJoCo's gravity compensation carries
            si = si - lerp(_arm_spring_gravity(sa, ref.q[grid]))  # the arm's share at q
    u = tau + sa.servo.kp * ref.q + sa.servo.kd * ref.qd
    t = ref.t0 + dt * steps
    locked = t < case.grip.t_release - 0.5 * dt
    hold = float(np.abs(need[locked]).max()) if locked.any() else 0.0
    return sa.controls(u, si, locked), hold


def _arm_spring_gravity(sa: ServoArm, q) -> np.ndarray:
    """The arm's own static gravity torque (Pinocchio, no object) on the spring-carried
    joints at q (K, n), N m, (K, n) (zeros elsewhere)."""
    import pinocchio as pin

    model = sa.robot.pin_model
    data = model.createData()
    g = np.array([pin.computeGeneralizedGravity(model, data, np.asarray(x, float)) for x in q])
    return np.where(sa.spring, g, 0.0)


def _motor_gravity(sa: ServoArm, q: np.ndarray) -> np.ndarray:
    """The arm's motor gravity share at q (..., n), N m (zeros without gravity compensation):
    what MuJoCo's gravity compensation adds to the actuators of the motor joints."""
    if not sa.gravity_compensation:
        return np.zeros_like(q)
    from jaxpivot.timing.torque import motor_gravity

    return motor_gravity(sa.robot, q.reshape(-1, q.shape[-1])).reshape(q.shape)


def servo_for(sa: ServoArm, pin, controller) -> Servo:
    """The diagonal servo of the computed-torque ``controller``'s loop (its acceleration
    gains times the joint inertias, :meth:`Servo.scaled`) at pivot ``pin``'s release pose
    (the object at its theta0)."""
    T = float(pin.trajectory.duration)
    q_r = pin.trajectory.sample(np.array([min(pin.t_release, T)]))[0][0]
    M = _Probe(sa).at(q_r, np.zeros(len(q_r)), pin.theta0, 0.0)[0]
    return Servo.scaled(np.diag(M), controller.kp, controller.kd)


class _Active:
    """The running cases of a block: their per-case counters and arrays."""

    def __init__(self, sa, cases, controls, t_swing_max, dt):
        self.idx = np.arange(len(cases))
        self.models = [sa.sample_model(float(c.params.mu), c.theta,
                                       _grip_levels(c.params, c.grip)[1]) for c in cases]
        self.controls = controls
        self.state = np.array([sa.initial_state(*_start(c), c.theta, c.omega)
                               for c in cases])  # fmt: skip
        self.i_rel = np.array([int(round((c.grip.t_release - c.ref.t0) / dt)) for c in cases])
        self.i_end = np.array([int(math.ceil((c.ref.t_end - c.ref.t0) / dt)) for c in cases])
        self.n_max = self.i_end + int(math.ceil(t_swing_max / dt))
        self.calm = np.zeros(len(cases), int)


def _start(c: Case) -> tuple[np.ndarray, np.ndarray]:
    """The arm's start (q, q̇) of a case: on its reference, less its ``start_error``."""
    if c.start_error is None:
        return c.ref.q[0], c.ref.qd[0]
    return c.ref.q[0] - c.start_error[0], c.ref.qd[0] - c.start_error[1]


def _span_controls(act: _Active, i0: int, span: int, ncontrol: int) -> np.ndarray:
    out = np.empty((len(act.idx), span, ncontrol))
    for r, k in enumerate(act.idx):
        C = act.controls[k]
        j = np.minimum(np.arange(i0, i0 + span), C.shape[0] - 1)
        out[r] = C[j]
    return out


def run_batch(sa: ServoArm, cases: Sequence[Case], *, omega_tol: float = 1e-6,
              t_swing_max: float = 10.0, nthread: int | None = None, ff_every: int = 50,
              span: int = 500, block: int = 64, tail: str = "ode",
              on_done: Callable[[int], None] | None = None) -> BatchResult:  # fmt: skip
    """Replay ``cases`` (module docstring) in blocks of ``block``, ``nthread`` threads
    (default: the CPUs); ``tail`` (:data:`jaxpivot.sim._replay_tail.TAILS`): how the swing on
    the hinge alone runs, for all blocks' hand-overs at once at the end; ``on_done(k)`` is
    called with the number of cases finished. A case is read once, as its block starts
    (``cases`` may build them on demand)."""
    import os

    from mujoco import rollout

    if tail not in TAILS:
        raise InvalidInputError(f"tail must be one of {', '.join(TAILS)}, got {tail!r}")
    mj = mujoco_module()
    N, n = len(cases), len(sa.dof_adr)
    out = BatchResult(np.full(N, np.nan), np.zeros(N), np.zeros(N, bool), np.zeros((N, n)),
                      np.zeros(N, int), np.zeros(N, bool), np.zeros(N, bool))  # fmt: skip
    nthread = max(1, int(nthread or os.cpu_count() or 1))
    probe = _Probe(sa)
    handed: list[Handoff] = []
    dt = float(sa.model.opt.timestep)
    chunk = max(1, round(0.01 / dt))
    with rollout.Rollout(nthread=nthread) as pool:
        datas = [mj.MjData(sa.model) for _ in range(nthread)]
        for b0 in range(0, N, block):
            rows = np.arange(b0, min(b0 + block, N))
            sub = [cases[k] for k in rows]
            built = [case_controls(sa, probe, c, ff_every) for c in sub]
            held = np.array([h <= HOLD_MARGIN * _grip_levels(c.params, c.grip)[0]
                             for c, (_, h) in zip(sub, built, strict=True)])  # fmt: skip
            out.held[rows] = held
            run = rows[held]
            if len(run):
                go = [c for c, h in zip(sub, held, strict=True) if h]
                res, to_hinge = _run_block(sa, pool, datas, go,
                                           [c for (c, _), h in zip(built, held, strict=True) if h],
                                           omega_tol, t_swing_max, span, chunk)  # fmt: skip
                for field, arr in zip(out, res, strict=False):
                    field[run] = arr
                handed += [Handoff(int(run[k]), i, n_max, st, go[k].params,
                                   _grip_levels(go[k].params, go[k].grip)[1])
                           for k, i, n_max, st in to_hinge]  # fmt: skip
            if on_done is not None:
                on_done(len(rows))
        tails = run_tail(sa, handed, omega_tol=omega_tol, chunk=chunk, tail=tail, pool=pool,
                         nthread=nthread, span=span)  # fmt: skip
    rows = np.array([h.row for h in handed], int)
    out.theta_f[rows], out.steps[rows], out.settled[rows] = tails
    out.t_rest[rows] = out.steps[rows] * dt
    out.handed[rows] = True
    return out


def _run_block(sa, pool, datas, cases, ctrl, omega_tol, t_swing_max, span, chunk):
    """The arm phase of one block: ((theta_f, t_rest, settled, torque_ratio, steps) per case,
    the hand-overs to the hinge alone as (case, step, n_max, state))."""
    dt = float(sa.model.opt.timestep)
    span = max(chunk, span // chunk * chunk)
    act = _Active(sa, cases, ctrl, t_swing_max, dt)
    B, n = len(cases), len(sa.dof_adr)
    theta_f, t_rest, steps = np.zeros(B), np.zeros(B), np.zeros(B, int)
    settled, ratio = np.zeros(B, bool), np.zeros((B, n))
    nq, nv = sa.model.nq, sa.model.nv
    kp, kd, nu = sa.servo.kp, sa.servo.kd, sa.model.nu
    to_hinge: list[tuple[int, int, np.ndarray]] = []
    i0 = 0
    while len(act.idx):
        C = _span_controls(act, i0, span, sa.ncontrol)
        st, _ = pool.rollout([act.models[k] for k in act.idx], datas, act.state, C,
                          control_spec=sa.control_spec, nstep=span)  # fmt: skip
        before = np.concatenate([act.state[:, None], st[:, :-1]], 1)
        q = before[..., 1:1 + nq][..., sa.qpos_adr]
        v = before[..., 1 + nq:1 + nq + nv][..., sa.dof_adr]
        demand = C[..., :nu] - kp * q - kd * v + _motor_gravity(sa, q)
        th, om = hinge_state(sa, st)
        stop = np.full(len(act.idx), -1)
        for r, k in enumerate(act.idx):
            stop[r] = _rules(act, r, k, i0, span, chunk, st[r], om[r], omega_tol, sa, to_hinge)
        for r, k in enumerate(act.idx):
            last = span if stop[r] < 0 else stop[r] - i0
            ratio[k] = np.maximum(ratio[k], np.abs(demand[r, :last]).max(0) / sa.limit)
            if stop[r] >= 0:
                steps[k] = stop[r]
                theta_f[k], t_rest[k] = th[r, last - 1], stop[r] * dt
                settled[k] = act.calm[r] >= 2
        keep = stop < 0
        act.idx, act.state, act.calm = act.idx[keep], st[keep, -1], act.calm[keep]
        i0 += span
    res = (theta_f, t_rest, settled, ratio, steps)
    return res, [(k, i, int(act.n_max[k]), st) for k, i, st in to_hinge]


def _rules(act, r, k, i0, span, chunk, st, om, omega_tol, sa, to_hinge) -> int:
    """The per-step engine's rules at the span's 10 ms boundaries for case ``k`` (row r);
    returns the step it stopped at (settled, handed over, or n_max), or -1."""
    i_rel, i_end, n_max = act.i_rel[k], act.i_end[k], act.n_max[k]
    nq = sa.model.nq
    for i in range(i0 + chunk, min(i0 + span, n_max) + 1, chunk):
        if i <= max(i_end, i_rel):
            continue
        act.calm[r] = act.calm[r] + 1 if abs(om[i - i0 - 1]) <= omega_tol else 0
        if act.calm[r] >= 2:
            return i
        vel = st[i - i0 - 1, 1 + nq:1 + nq + sa.model.nv][sa.dof_adr]
        if i > max(i_end + 2 * chunk, i_rel) and np.abs(vel).max() < 1e-5:
            to_hinge.append((int(k), i, st[i - i0 - 1].copy()))
            return i
    return int(n_max) if i0 < n_max <= i0 + span else -1
