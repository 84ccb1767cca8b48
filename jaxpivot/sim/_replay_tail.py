"""The batched replay's tail: the swing on the hinge alone once the arm is at rest.

:mod:`jaxpivot.sim._replay_batch` hands a case over (the per-step engine's rule: the reference
at rest for 20 ms, the release past, every arm joint slower than 1e-5 rad/s) with the servo
arm's full state; from there the case is the object on its hinge in the plane's gravity field
at that pose (:func:`jaxpivot.sim.mujoco_model.build_hinge_model`), run until the replay's
stopping rule fires (``|theta'| <= omega_tol`` at two 10 ms checks in a row) or the case's
horizon. Two ways (:data:`TAILS`):

* ``"ode"`` (default): that hinge's equation integrated in numpy for all handed cases at once
  (:mod:`jaxpivot.sim._hinge_ode`: RK4 at 1 ms, stops located, exact Coulomb switching);
* ``"mujoco"``: MuJoCo's hinge model, RK4 at the replay's dt (1e-4 s), in ``mujoco.rollout``,
  as the per-step engine runs it (costly where the object creeps for seconds).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from jaxpivot.arm.transmission import gravity_in_plane
from jaxpivot.sim import _hinge_ode
from jaxpivot.sim.mujoco_model import build_hinge_model, mujoco_module

TAILS = ("ode", "mujoco")
"""How the batched replay runs the swing on the hinge alone (module docstring)."""


class Handoff(NamedTuple):
    """A case handed over to the hinge alone: ``row`` its index in the batch, ``step`` the
    MuJoCo steps from its t0 at the hand-over, ``n_max`` its horizon (steps), ``state`` the
    servo arm's full physics state then, ``params`` the true object, ``level`` the release
    grip's friction level (N m)."""

    row: int
    step: int
    n_max: int
    state: np.ndarray
    params: object
    level: float


class TailOut(NamedTuple):
    """Per hand-over (M,): theta_f rad, steps from the case's t0, settled."""

    theta_f: np.ndarray
    steps: np.ndarray
    settled: np.ndarray


def hinge_state(sa, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(theta, theta') from the servo arm's full physics states (..., nstate)."""
    nq = sa.model.nq
    q = states[..., 1:1 + nq]
    v = states[..., 1 + nq:1 + nq + sa.model.nv]
    return q[..., sa.hinge_qpos], v[..., sa.hinge_dof]


def _plane_gravity(sa, data, state) -> tuple[float, float]:
    """(g_p m/s^2, alpha rad) of the plane at the servo arm's full physics ``state`` (eq. 1)."""
    mj = mujoco_module()
    data.qpos[:] = state[1:1 + sa.model.nq]
    mj.mj_kinematics(sa.model, data)
    R = data.xmat[sa.link_body].reshape(3, 3) @ sa.plane_in_link[:3, :3]
    return gravity_in_plane(R, sa.model.opt.gravity)


def run_tail(sa, handed: Sequence[Handoff], *, omega_tol: float, chunk: int, tail: str = "ode",
             pool=None, nthread: int = 1, span: int = 500) -> TailOut:  # fmt: skip
    """The hand-overs ``handed`` run to their stop (module docstring; ``tail`` "mujoco", else
    the hinge's equation); ``pool``: a
    ``mujoco.rollout.Rollout`` of ``nthread`` threads (``tail="mujoco"`` only), ``span``
    steps per rollout call."""
    M = len(handed)
    if not M:
        return TailOut(np.zeros(0), np.zeros(0, int), np.zeros(0, bool))
    probe = mujoco_module().MjData(sa.model)
    grav = np.array([_plane_gravity(sa, probe, h.state) for h in handed]).reshape(M, 2)
    theta, omega = hinge_state(sa, np.array([h.state for h in handed]))
    start = np.array([h.step for h in handed])
    budget = np.array([h.n_max for h in handed]) - start
    if tail == "mujoco":
        return _mujoco_tail(sa, handed, grav, theta, omega, budget, omega_tol, chunk, pool,
                            nthread, span)  # fmt: skip
    lanes = _hinge_ode.HingeLanes.of([h.params for h in handed], grav[:, 0], grav[:, 1],
                                     [h.level for h in handed])  # fmt: skip
    res = _hinge_ode.settle(lanes, theta, omega, budget, dt=float(sa.model.opt.timestep),
                            chunk=chunk, omega_tol=omega_tol)  # fmt: skip
    return TailOut(res.theta_f, start + res.steps, res.settled)


def _mujoco_tail(sa, handed, grav, theta, omega, budget, omega_tol, chunk, pool, nthread,
                 span) -> TailOut:  # fmt: skip
    """The hand-overs on MuJoCo's hinge model, RK4 at dt, in ``pool`` (``mujoco.rollout``)."""
    mj = mujoco_module()
    dt = float(sa.model.opt.timestep)
    base, _ = build_hinge_model(handed[0].params, 9.81, 0.0, dt=dt)
    spec = mj.mjtState.mjSTATE_FULLPHYSICS
    models, states = [], []
    for h, (g_p, alpha), th, om in zip(handed, grav, theta, omega, strict=True):
        m = copy.copy(base)
        beta = math.pi - float(alpha)
        m.opt.gravity[:] = (g_p * math.cos(beta), g_p * math.sin(beta), 0.0)
        m.dof_damping[0] = float(h.params.mu)
        m.dof_frictionloss[0] = float(h.level)
        d = mj.MjData(m)
        d.qpos[0], d.qvel[0] = th, om
        s = np.zeros(mj.mj_stateSize(m, spec))
        mj.mj_getState(m, d, s, spec)
        models.append(m)
        states.append(s)
    datas = [mj.MjData(base) for _ in range(nthread)]
    M = len(handed)
    out = TailOut(theta.copy(), np.zeros(M, int), np.zeros(M, bool))
    idx = np.flatnonzero(budget > 0)  # a hand-over at the horizon itself: not settled
    out.steps[budget <= 0] = [h.step for h, b in zip(handed, budget, strict=True) if b <= 0]
    state = np.array(states)[idx]
    done_at, calm = np.zeros(M, int), np.zeros(M, int)
    while len(idx):
        st, _ = pool.rollout([models[j] for j in idx], datas, state, None, nstep=span)
        done = np.zeros(len(idx), bool)
        for r, j in enumerate(idx):
            i0, n_max = done_at[j], budget[j]
            for i in range(i0 + chunk, min(i0 + span, n_max) + 1, chunk):
                calm[j] = calm[j] + 1 if abs(st[r, i - i0 - 1, 2]) <= omega_tol else 0
                if calm[j] >= 2:
                    break
            else:
                i = n_max if i0 < n_max <= i0 + span else -1
            if i >= 0:
                out.theta_f[j], out.steps[j] = st[r, i - i0 - 1, 1], handed[j].step + i
                out.settled[j], done[r] = calm[j] >= 2, True
        done_at[idx] += span
        idx, state = idx[~done], st[~done, -1]
    return out
