"""Motor torques along a path and along a timed trajectory (Pinocchio's RNEA, batched).

The bounded quantity is the **motor torque** (what ``robot.effort_limits`` bound, N·m)::

    τ_m(q, q̇, q̈) = rnea(q, q̇, q̈) − S g(q)

where g(q) = rnea(q, 0, 0) is the gravity torque and S the diagonal 0/1 mask of the joints whose
static gravity load a spring carries (``robot.spring_mask``, Baxter's s1). Along a path q(s)
with q̇ = q' ṡ and q̈ = q' s̈ + q'' ṡ², and because the Coriolis term is quadratic in the
velocity, it is exactly linear in (a, b) = (s̈, ṡ²)::

    τ_m = A(s) a + B(s) b + g_m(s),   A = rnea(q, 0, q') − g = M q',
                                      B = rnea(q, q', q'') − g,   g_m = (I − S) g.

:func:`torque_rows` gives these as point rows of :mod:`jaxpivot.timing.constraints`;
:func:`trajectory_torques` evaluates τ_m along a :class:`~jaxpivot.timing.trajectory.Trajectory`
(what a controller would have to supply) and its ratio to the effort limits.

Robots with a Pinocchio model (``robot.pin_model``) are evaluated in one batched call
(``pinocchio.rneaInParallel``, one thread); any other robot object needs ``inverse_dynamics``
(and ``spring_mask`` if it has springs) and is evaluated point by point.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxpivot.errors import TimingInputError
from jaxpivot.kernels.threads import thread_count
from jaxpivot.timing.constraints import PointRows

_POOLS: dict[int, tuple] = {}   # id(model) -> (model, ModelPool, threads): one per model


class TorqueProfile(NamedTuple):
    """Motor torques along a trajectory.

    Attributes:
        t: times, s, (M,).
        tau: motor torques τ_m, N·m, (M, n).
        ratio: |τ_m| / effort limit, (M, n) (NaN where the robot has no effort limits).
    """

    t: np.ndarray
    tau: np.ndarray
    ratio: np.ndarray

    @property
    def max_ratio(self) -> float:
        """Largest |τ_m| / effort limit over the trajectory and the joints."""
        return float(np.nanmax(self.ratio)) if self.ratio.size else float("nan")


def _rnea(robot, q, qd, qdd) -> np.ndarray:
    """rnea at M points: q, qd, qdd (M, n) → τ (M, n), N·m."""
    model = getattr(robot, "pin_model", None)
    if model is None:
        return np.array([robot.inverse_dynamics(*x) for x in zip(q, qd, qdd, strict=True)])
    import pinocchio as pin

    n = thread_count()  # each column is computed alone: the same torques on any count
    entry = _POOLS.get(id(model))
    if entry is None or entry[0] is not model or entry[2] != n:
        entry = _POOLS[id(model)] = (model, pin.ModelPool(model, n), n)
    cols = [np.asfortranarray(np.asarray(x, dtype=float).T) for x in (q, qd, qdd)]
    return np.asarray(pin.rneaInParallel(n, entry[1], *cols)).T


def _spring(robot, n: int) -> np.ndarray:
    return np.asarray(getattr(robot, "spring_mask", np.zeros(n, dtype=bool)), dtype=bool)


def motor_torques(robot, q, qd, qdd) -> np.ndarray:
    """τ_m (M, n), N·m, at M states (q rad, qd rad/s, qdd rad/s², each (M, n))."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    tau = _rnea(robot, q, qd, qdd)
    spring = _spring(robot, q.shape[1])
    if spring.any():
        zero = np.zeros_like(q)
        tau = tau - np.where(spring, _rnea(robot, q, zero, zero), 0.0)
    return tau


def motor_gravity(robot, q) -> np.ndarray:
    """g_m = (I − S) g(q) (M, n), N·m: what the motors supply to hold q (M, n) still."""
    q = np.asarray(q, dtype=float)
    zero = np.zeros_like(q)
    return np.where(_spring(robot, q.shape[1]), 0.0, _rnea(robot, q, zero, zero))


def path_coefficients(robot, q, dq, ddq) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A = M q', B = rnea(q, q', q'') − g, g_m = (I − S) g at path points; each (M, n).

    ``q`` (rad), ``dq`` = q'(s), ``ddq`` = q''(s), each (M, n); then
    τ_m = A s̈ + B ṡ² + g_m (N·m).
    """
    q = np.asarray(q, dtype=float)
    zero = np.zeros_like(q)
    g = _rnea(robot, q, zero, zero)
    A = _rnea(robot, q, zero, dq) - g
    B = _rnea(robot, q, dq, ddq) - g
    return A, B, np.where(_spring(robot, q.shape[1]), 0.0, g)


class CoefficientCache:
    """A, B, g_m of :func:`path_coefficients` along one spline, remembered per grid point: a
    refined grid only evaluates its new points (the repair keeps the old ones)."""

    def __init__(self, robot, spl):
        self.robot, self.spl = robot, spl
        self.s = np.zeros(0)
        self.values = tuple(np.zeros((0, spl.dof)) for _ in range(3))

    def __call__(self, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, g_m), each (N, n), at the path points s = ``grid`` (N,)."""
        pos = np.clip(np.searchsorted(self.s, grid), 0, max(self.s.shape[0] - 1, 0))
        known = (self.s.shape[0] > 0) & (self.s[pos] == grid) if self.s.size else \
            np.zeros(grid.shape, dtype=bool)
        out = [np.empty((grid.shape[0], self.spl.dof)) for _ in range(3)]
        if (~known).any():
            new = path_coefficients(self.robot, *self.spl.derivatives(grid[~known]))
            for o, v in zip(out, new, strict=True):
                o[~known] = v
        for o, v in zip(out, self.values, strict=True):
            o[known] = v[pos[known]]
        self.s, self.values = grid.copy(), tuple(out)
        return self.values


def resolve_limits(robot, torque_limits) -> np.ndarray | None:
    """The effort limits to use (n,), N·m: None (off), ``"urdf"`` (``robot.effort_limits``),
    a scalar or an (n,) array, each > 0 and finite."""
    if torque_limits is None:
        return None
    n = int(robot.nq)
    if isinstance(torque_limits, str):
        if torque_limits != "urdf":
            raise TimingInputError(f"torque_limits must be None, 'urdf' or N·m values; "
                                   f"got {torque_limits!r}")
        value = getattr(robot, "effort_limits", None)
        if value is None:
            raise TimingInputError("torque_limits='urdf' needs robot.effort_limits")
    else:
        value = torque_limits
    arr = np.asarray(value, dtype=float)
    arr = np.full(n, float(arr)) if arr.ndim == 0 else arr
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise TimingInputError(f"torque_limits must be finite and > 0 N·m, shape ({n},); "
                               f"got {np.asarray(value).tolist()!r}")
    return arr


def torque_rows(A, B, g_m, tau_max, names, nominal) -> PointRows:
    """Point rows −τ − g_m ≤ A a + B b ≤ τ − g_m (each (N, n); τ (N, n) or (n,), N·m);
    requires |g_m| ≤ τ. ``nominal`` (n,): the untightened limits, the columns' scale."""
    tau = np.broadcast_to(np.asarray(tau_max, dtype=float), g_m.shape)
    return PointRows(A, B, -tau - g_m, tau - g_m, tuple(("torque", j) for j in names),
                     np.asarray(nominal, dtype=float))


def gravity_excess(g_m, tau_max) -> tuple[int, int, float]:
    """Where gravity alone needs the most of a limit: (grid index, joint index, |g_m| / τ)."""
    ratio = np.abs(g_m) / tau_max
    i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return int(i), int(j), float(ratio[i, j])


def trajectory_torques(robot, traj, t=None, *, dense: int = 2000) -> TorqueProfile:
    """Motor torques along ``traj`` at times ``t`` (s, (M,)), or at ``dense`` evenly spaced
    times when ``t`` is None; the ratio is to ``robot.effort_limits`` (NaN if it has none)."""
    if t is None:
        t = np.linspace(0.0, traj.duration, int(dense))
    t = np.atleast_1d(np.asarray(t, dtype=float))
    q, qd, qdd = traj.sample(t)
    tau = motor_torques(robot, q, qd, qdd)
    limits = getattr(robot, "effort_limits", None)
    ratio = (np.abs(tau) / np.asarray(limits, dtype=float) if limits is not None
             else np.full_like(tau, np.nan))
    return TorqueProfile(t, tau, ratio)


def feedforward_efforts(robot, traj) -> np.ndarray:
    """The feed-forward motor torques at ``traj``'s stored points, N·m, (M, n).

    τ_ff = rnea(q, q̇, q̈) − S g(q) at each point (t, q, qd, qdd) of the trajectory: the torque
    the motors must add for the arm to follow it exactly (the springs of
    ``robot.gravity_compensated`` carry their joints' static gravity load, as in the timing
    law). What the trajectory files and the ROS bag export as efforts.
    """
    if traj.t.size == 0:
        return np.zeros((0, len(traj.joint_names)))
    return motor_torques(robot, traj.q, traj.qd, traj.qdd)


def with_efforts(robot, traj):
    """``traj`` with its ``effort`` set to :func:`feedforward_efforts` (a new Trajectory)."""
    import dataclasses

    tau = np.ascontiguousarray(feedforward_efforts(robot, traj))
    tau.setflags(write=False)
    return dataclasses.replace(traj, effort=tau)
