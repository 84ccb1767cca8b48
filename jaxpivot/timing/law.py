"""Timing law: a minimum-time trajectory along a joint path that ends at a given gripper speed.

This is the last step of the paper's Algorithm 2 ("impose timing law on path from v*", §V-A
eq. 10, §V-C): the arm starts at rest, moves along the planned path as fast as the joint velocity
and acceleration limits allow, and reaches the final configuration with the gripper moving at
``end_speed`` (m/s) along the path tangent, the velocity that launches the pivoting swing.

Method (details in :mod:`jaxpivot.timing.topp` and :mod:`jaxpivot.timing.spline`):

1. The waypoints are interpolated by a C² not-a-knot cubic spline q(s) in a chord-length
   parameter s ∈ [0, 1] (not clamped: clamped ends would force q'(1) = 0).
2. On a grid of ``n_grid`` points that contains the spline knots, b = ṡ² and a = s̈ obey
   linear velocity and acceleration constraints; b_0 = 0 and
   b_end = (end_speed / |J_lin(q(1)) q'(1)|)².
3. Feasibility is decided first, in closed form where one exists: the velocity limits cap the
   end speed at ṡ(1) ≤ min_j v_j / |q'_j(1)| (reason ``"end_velocity_cap"``), and a forward pass
   from rest gives the largest b reachable at s = 1 under all limits, reported as
   ``max_end_speed``; a larger request fails with reason ``"acceleration"``.
4. The minimum-time profile solves the discretised problem. ``solver="passes"`` (default): the
   backward/forward reachability passes (TOPP-RA's algorithm in closed form; 2-5x faster than
   TOPP-RA, same durations to ~1e-6). ``solver="casadi"``: the LP "maximise Σ b" formulated in
   CasADi and solved by HiGHS (built once per grid size); its optimum can be slightly shorter
   (≤ ~1e-4 at n_grid = 500) but it is ~3x slower than TOPP-RA, hence not the default.
5. The trajectory is checked densely (``dense_factor`` points per grid interval): the largest
   relative excess of each limit is in ``violations``; above ``tol`` the result is infeasible
   (reason ``"limits_violated"``). Between grid points the profile can overshoot by O(Δ²)
   (≈ 1e-3 at n_grid = 500, ≈ 1e-2 at 100): when the check fails, the overshooting joints'
   limits are tightened by their measured excess and the problem re-solved (``refine`` times,
   said in ``message``; ``max_end_speed`` then refers to the tightened limits). ``safety`` < 1
   tightens all velocity/acceleration limits the solver sees up front; the check always uses
   the nominal ones.

Infeasible requests do not raise: they return ``feasible=False`` with the reason (a
:class:`~jaxpivot.timing.trajectory.TimingStatus`, a ``str`` enum whose values are the strings
above) and the achievable ``max_end_speed``; :meth:`Trajectory.raise_if_infeasible` raises on
demand.

End of the path: :func:`path_end_velocity` / :func:`path_end_direction` give the velocity per
unit ṡ, and its direction, of the gripper (or of a point fixed to it, e.g. the pivot point) at
s = 1: the direction v̂ of eq. (10).

Example::

    traj = time_path(robot, path, end_speed=0.3)           # path: (N, n) rad
    traj.raise_if_infeasible()
    q, qd, qdd = traj.sample([0.0, traj.duration / 2])    # each (2, n)
    traj.to_json("move.json")
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from jaxpivot.errors import TimingError, TimingInputError
from jaxpivot.timing import topp
from jaxpivot.timing.spline import JointSpline
from jaxpivot.timing.trajectory import TimingStatus, Trajectory, _joint_motion, _s_of_t

__all__ = ["TimingStatus", "Trajectory", "path_end_direction", "path_end_velocity", "time_path"]

REASONS = tuple(r.value for r in TimingStatus)  # the reason strings, in TimingStatus' order
SOLVERS = ("passes", "casadi")


class _Limits(NamedTuple):
    """Joint limits, each (n,): velocity (rad/s), acceleration (rad/s²), position (rad)."""

    vmax: np.ndarray
    amax: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class _PathData(NamedTuple):
    """The spline through the path and what the solver needs of it on the grid."""

    spl: JointSpline
    grid: np.ndarray  # s ∈ [0, 1], (N,), the knots included
    dq: np.ndarray  # q'(s) on the grid, rad per unit s, (N, n)
    ddq: np.ndarray  # q''(s) on the grid, (N, n)
    q_end: np.ndarray  # the last waypoint, rad, (n,)
    gain_vec: np.ndarray  # J_lin(q_end) q'(1): gripper velocity per unit ṡ, m, world (3,)
    gain: float  # |gain_vec|, m per unit s


class _Excess(NamedTuple):
    """Per-joint largest relative excess of each limit on the dense check, each (n,).

    Velocity/acceleration: max |x| / limit − 1; position: overshoot beyond [lower, upper] over
    the joint range. The field names are the keys of ``Trajectory.violations``.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    position: np.ndarray


class _Failure(NamedTuple):
    """An infeasible request: the reason, the largest achievable end speed (m/s), a sentence."""

    reason: TimingStatus
    max_speed: float
    message: str


class _Profile(NamedTuple):
    """The solved ṡ² profile b on the grid and the dense check of it."""

    b: np.ndarray  # ṡ² on the grid, (N,)
    b_end: float  # ṡ(1)², the requested end
    max_speed: float  # largest end speed the (possibly tightened) limits allow, m/s
    prob: topp.GridProblem
    excess: _Excess
    note: str  # how the limits were tightened ("" if not)


def _limits(value, default, n: int, what: str) -> np.ndarray:
    arr = np.asarray(default if value is None else value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise TimingInputError(f"{what} must have shape ({n},) (one per joint); got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise TimingInputError(f"{what} must be finite and > 0 for every joint; got {arr.tolist()}")
    return arr


def _dense_check(spl, grid, b, lim: _Limits, factor: int) -> _Excess:
    """Per-joint largest relative excess of each limit on ``factor`` sub-steps per interval."""
    delta = np.diff(grid)[:, None]
    a = np.diff(b) / (2.0 * delta[:, 0])
    u = np.linspace(0.0, 1.0, factor + 1)[None, :]
    s = (grid[:-1, None] + delta * u).reshape(-1)
    bb = (b[:-1, None] + 2.0 * a[:, None] * delta * u).reshape(-1)
    aa = np.repeat(a, factor + 1)
    q, qd, qdd = _joint_motion(spl, s, np.sqrt(np.maximum(bb, 0.0)), aa)
    lower, upper = lim.lower, lim.upper
    rng = np.where(np.isfinite(upper - lower), upper - lower, 1.0)
    return _Excess(velocity=np.max(np.abs(qd) / lim.vmax, axis=0) - 1.0,
                   acceleration=np.max(np.abs(qdd) / lim.amax, axis=0) - 1.0,
                   position=np.maximum(np.max(q - upper, axis=0),
                                       np.max(lower - q, axis=0)) / rng)


def _linear_velocity(robot, q, dq, point=None) -> np.ndarray:
    """J_lin(q) dq (3,), world frame: of the gripper frame's origin, or of ``point`` (m, (3,)
    in the gripper frame) where given."""
    J = robot.jacobian(q) if point is None else robot.jacobian(q, point=point)
    return np.asarray(J, dtype=float)[:3] @ dq


def path_end_velocity(robot, path, *, point=None) -> np.ndarray:
    """Velocity (3,), world frame, m per unit s, at the end of the spline q(s) through ``path``.

    J_lin(q(1)) q'(1), with the chord-length not-a-knot spline of the timing law (``path``:
    joint waypoints (N, n), rad); of the gripper frame's origin, or of ``point`` (m, (3,),
    gripper frame, e.g. ``robot.pivot_point``). Times ṡ(1) (1/s) it is the velocity in m/s.
    """
    spl = JointSpline.from_waypoints(path)
    q1, dq1, _ = spl.derivatives(np.array([1.0]))
    return _linear_velocity(robot, q1[0], dq1[0], point)


def path_end_direction(robot, path, *, point=None) -> np.ndarray:
    """Unit direction (3,), world frame, of the gripper velocity at the end of ``path``.

    It is the direction the timing law's end velocity takes (J_lin(q(1)) q'(1) normalised; see
    :func:`path_end_velocity`, also for ``point``); use it for v̂ in the paper's eq. (10).
    Raises TimingInputError if the gripper (or ``point``) does not translate at the end.
    """
    v = path_end_velocity(robot, path, point=point)
    norm = float(np.linalg.norm(v))
    if norm <= 1e-12:
        raise TimingInputError("the gripper does not translate at the end of this path "
                               f"(|J_lin q'(1)| = {norm:.3g} m per unit s)")
    return v / norm


def _check_options(end_speed, solver, n_grid, tol, safety, dt, dense_factor, refine) -> float:
    """Validate time_path's scalar options; returns end_speed as a float (m/s)."""
    end_speed = float(end_speed)
    if not math.isfinite(end_speed) or end_speed < 0.0:
        raise TimingInputError(f"end_speed must be a finite speed >= 0 m/s; got {end_speed!r}")
    if solver not in SOLVERS:
        raise TimingInputError(f"solver must be one of {SOLVERS}; got {solver!r}")
    if int(n_grid) != n_grid or n_grid < 3:
        raise TimingInputError(f"n_grid must be an integer >= 3; got {n_grid!r}")
    for name, val, ok in (("tol", tol, tol >= 0), ("safety", safety, 0 < safety <= 1),
                          ("dt", dt, dt > 0), ("dense_factor", dense_factor, dense_factor >= 1),
                          ("refine", refine, refine >= 0)):
        if not (math.isfinite(val) and ok):
            raise TimingInputError(f"invalid {name}={val!r}")
    return end_speed


def _robot_limits(robot, path, vel_limits, acc_limits) -> tuple[np.ndarray, _Limits]:
    """The path as (N, n) floats and the joint limits (overrides applied), validated."""
    n = int(robot.nq)
    q_path = np.asarray(path, dtype=float)
    if q_path.ndim != 2 or q_path.shape[1] != n:
        raise TimingInputError(f"path must have shape (N, {n}) for this robot; got {q_path.shape}")
    vmax = _limits(vel_limits, robot.velocity_limits, n, "vel_limits")
    amax = _limits(acc_limits, robot.acceleration_limits, n, "acc_limits")
    lower = np.asarray(robot.lower, dtype=float)
    upper = np.asarray(robot.upper, dtype=float)
    return q_path, _Limits(vmax, amax, lower, upper)


def _path_data(robot, q_path, n_grid: int) -> _PathData:
    spl = JointSpline.from_waypoints(q_path)
    grid = topp.make_grid(spl.knots, n_grid)
    _, dq, ddq = spl.derivatives(grid)
    q_end = spl.waypoints[-1]
    gain_vec = _linear_velocity(robot, q_end, dq[-1])   # m per unit s
    return _PathData(spl, grid, dq, ddq, q_end, gain_vec, float(np.linalg.norm(gain_vec)))


def _cap_failure(names, j_cap, v_use, cap_speed, gain, max_speed, note) -> _Failure:
    """The velocity limits at s = 1 cap the end speed below the request."""
    if gain > 1e-12:
        msg = (f"the velocity limit of joint {names[j_cap]} ({v_use[j_cap]:.4g} rad/s{note}) "
               f"caps the end speed at {cap_speed:.6g} m/s on this path")
    else:
        msg = (f"the gripper does not translate at the end of this path (|J_lin q'(1)| = "
               f"{gain:.3g} m per unit s): only end_speed = 0 is possible")
    return _Failure(TimingStatus.END_VELOCITY_CAP, max_speed, msg)


def _acceleration_failure(pd: _PathData, prob, b_free, names, a_use, max_speed, note):
    """The end speed is not reachable from rest: name the joint whose acceleration limit binds
    on the last step of the fastest profile ``b_free``."""
    dq, ddq = pd.dq, pd.ddq
    a_last = (b_free[-1] - b_free[-2]) / (2.0 * prob.delta[-1])
    load = np.maximum(np.abs(dq[-2] * a_last + ddq[-2] * b_free[-2]),
                      np.abs(dq[-1] * a_last + ddq[-1] * b_free[-1])) / a_use
    j = int(np.argmax(load))
    return _Failure(TimingStatus.ACCELERATION, max_speed, (
        f"the acceleration limits{note} allow at most {max_speed:.6g} m/s at the end "
        f"of this path starting from rest (binding at the end: joint {names[j]}, "
        f"{a_use[j]:.4g} rad/s^2)"))


def _profile(prob, b_end: float, max_b: float, solver: str):
    """The minimum-time ṡ² profile (N,) ending at b_end, or None (the passes found none)."""
    if solver == "casadi":
        b, status = topp.solve_lp(prob, b_end)
        if b is None:
            raise TimingError(
                f"HiGHS failed ({status}) on a problem the passes found feasible "
                f"(b_end = {b_end:.6g}, reachable up to {max_b:.6g}); try solver='passes'")
        return b
    return topp.solve_passes(prob, b_end)


def _attempt(pd: _PathData, names, v_use, a_use, end_speed, solver, note):
    """One solve under the limits v_use, a_use (n,): (b, b_end, max_speed, prob) or _Failure."""
    prob = topp.build_grid_problem(pd.grid, pd.dq, pd.ddq, v_use, a_use)
    # (1) closed-form end-speed cap from the velocity limits at s = 1
    with np.errstate(divide="ignore"):
        ratio = np.where(pd.dq[-1] != 0.0, v_use / np.abs(pd.dq[-1]), np.inf)
    j_cap = int(np.argmin(ratio))
    cap_speed = float(ratio[j_cap]) * pd.gain if pd.gain > 1e-12 else 0.0
    max_b, b_free = topp.max_end_b(prob)
    max_speed = min(math.sqrt(max_b) * pd.gain, cap_speed)
    if end_speed > cap_speed * (1.0 + 1e-12):
        return _cap_failure(names, j_cap, v_use, cap_speed, pd.gain, max_speed, note)
    # (2) reachability under the acceleration limits (forward pass from rest)
    b_end = (end_speed / pd.gain) ** 2 if end_speed > 0.0 else 0.0
    if b_end > max_b * (1.0 + 1e-9):
        return _acceleration_failure(pd, prob, b_free, names, a_use, max_speed, note)
    b_end = min(b_end, max_b)
    # (3) the minimum-time profile
    b = _profile(prob, b_end, max_b, solver)
    if b is None:
        return _Failure(TimingStatus.ACCELERATION, max_speed,
                        "the end speed is at the edge of what the limits allow")
    if not np.all(b[1:-1] > 0.0):
        return _Failure(TimingStatus.ACCELERATION, max_speed,
                        "the path cannot be traversed: a grid point admits no motion")
    return b, b_end, max_speed, prob


def _worst(excess: _Excess) -> str:
    """Name of the limit with the largest excess (the first of equals, in field order)."""
    return max(excess._fields, key=lambda k: getattr(excess, k).max())


def _solve(pd: _PathData, lim: _Limits, names, end_speed, *, safety, solver, tol, dense_factor,
           refine) -> _Profile | _Failure:
    """Solve, check densely against the nominal limits, tighten what overshoots and retry."""
    v_use, a_use = safety * lim.vmax, safety * lim.amax
    note = ""
    for attempt in range(refine + 1):
        out = _attempt(pd, names, v_use, a_use, end_speed, solver, note)
        if isinstance(out, _Failure):
            return out
        b, b_end, max_speed, prob = out
        # (4) dense check against the nominal limits; tighten what overshoots and retry
        excess = _dense_check(pd.spl, pd.grid, b, lim, int(dense_factor))
        worst = _worst(excess)
        if getattr(excess, worst).max() <= tol or excess.position.max() > tol or attempt == refine:
            break
        v_use = v_use * np.minimum(1.0, (1.0 + 0.5 * tol) / (1.0 + excess.velocity))
        a_use = a_use * np.minimum(1.0, (1.0 + 0.5 * tol) / (1.0 + excess.acceleration))
        note = (f"; tightened by up to {100 * (1 - min(v_use / lim.vmax)):.3g} % (velocity), "
                f"{100 * (1 - min(a_use / lim.amax)):.3g} % (acceleration) for the dense check")
    return _Profile(b, b_end, max_speed, prob, excess, note)


def _verdict(excess: _Excess, names, tol) -> tuple[bool, TimingStatus, str, dict[str, float]]:
    """(feasible, reason, message, violations) from the dense check."""
    worst = _worst(excess)
    violations = {k: max(0.0, float(v.max())) for k, v in excess._asdict().items()}
    joint = names[int(np.argmax(getattr(excess, worst)))]
    if violations[worst] <= tol:
        return True, TimingStatus.OK, (f"largest dense-check excess {violations[worst]:.2e} "
                                       f"({worst}, joint {joint})"), violations
    if worst == "position":
        message = (f"the spline leaves the joint limits of {joint} by "
                   f"{100 * violations[worst]:.3g} % of its range")
    else:
        message = (f"the {worst} limit of joint {joint} is exceeded by "
                   f"{100 * violations[worst]:.3g} % between grid points (tolerance "
                   f"{100 * tol:.3g} %); increase n_grid or lower safety")
    return False, TimingStatus.LIMITS_VIOLATED, message, violations


def _no_trajectory(pd: _PathData, names, end_speed, solver, n_grid, fail: _Failure):
    empty = np.zeros((0, pd.dq.shape[1]))
    nan = float("nan")
    return Trajectory(names, np.zeros(0), empty, empty, empty, nan, np.full(3, nan), end_speed,
                      False, fail.reason, fail.max_speed, dict.fromkeys(_Excess._fields, nan),
                      fail.message, solver, n_grid, pd.spl, None, None)


def _sampled(pd: _PathData, names, prof: _Profile, end_speed, *, tol, dt, solver, n_grid):
    """The Trajectory of a solved profile, sampled every ``dt`` s (the final time included)."""
    b = prof.b
    duration = float(topp.traversal_times(b, prof.prob.delta)[-1])
    t = np.arange(0.0, duration, dt)
    t = np.append(t[t < duration - 1e-9 * dt], duration)
    s, sd, sdd = _s_of_t(pd.grid, b, t)
    q, qd, qdd = _joint_motion(pd.spl, s, sd, sdd)
    q[-1], qd[-1] = pd.q_end, pd.dq[-1] * math.sqrt(prof.b_end)
    end_velocity = pd.gain_vec * math.sqrt(prof.b_end)
    feasible, reason, message, violations = _verdict(prof.excess, names, tol)
    for arr in (t, q, qd, qdd, end_velocity, b, pd.grid):
        arr.setflags(write=False)
    return Trajectory(names, t, q, qd, qdd, duration, end_velocity, end_speed, feasible, reason,
                      prof.max_speed, violations, message + prof.note, solver, n_grid, pd.spl,
                      pd.grid, b)


def time_path(robot, path, end_speed: float, *, vel_limits=None, acc_limits=None,
              n_grid: int = 500, tol: float = 0.01, safety: float = 1.0,
              solver: str = "passes", dt: float = 0.01, dense_factor: int = 10,
              refine: int = 2) -> Trajectory:
    """Minimum-time trajectory along ``path`` from rest to gripper speed ``end_speed``.

    Args:
        robot: provides ``joint_names``, ``nq``, ``lower``/``upper`` (rad, (n,)),
            ``velocity_limits`` (rad/s), ``acceleration_limits`` (rad/s²) and ``jacobian(q)``
            ((6, n), LOCAL_WORLD_ALIGNED, linear rows first).
        path: joint waypoints, rad, (N, n), N ≥ 2 (repeated waypoints are dropped).
        end_speed: gripper linear speed at the end along the path tangent, m/s, ≥ 0.
        vel_limits, acc_limits: per-joint overrides (rad/s, rad/s²; scalar or (n,)).
        n_grid: grid points on s ∈ [0, 1] (≥ 3), spline knots included
            (:func:`jaxpivot.timing.topp.make_grid`). Durations converge roughly like O(1/n_grid).
        tol: relative limit excess tolerated by the dense check (0.01 = 1 %).
        safety: factor in (0, 1] applied to the velocity/acceleration limits the solver uses.
        solver: ``"passes"`` (reachability passes, default) or ``"casadi"`` (HiGHS LP).
        dt: spacing of the stored samples ``t``, s (the final time is always included).
        dense_factor: dense-check points per grid interval.
        refine: how many times to re-solve with the overshooting joints' limits tightened (by
            their measured excess) when the dense check fails; 0 disables it.

    Returns:
        A :class:`Trajectory`; ``feasible=False`` (with ``reason``, a :class:`TimingStatus`)
        instead of raising when the limits cannot deliver ``end_speed``.

    Raises:
        TimingInputError: NaN/negative ``end_speed``, malformed path or limits, bad options.
        TimingError: only with ``solver="casadi"``, if HiGHS fails on a problem that the passes
            found feasible (a numerical failure, not an infeasible request).
    """
    end_speed = _check_options(end_speed, solver, n_grid, tol, safety, dt, dense_factor, refine)
    q_path, lim = _robot_limits(robot, path, vel_limits, acc_limits)
    names, n_grid = tuple(robot.joint_names), int(n_grid)
    pd = _path_data(robot, q_path, n_grid)
    prof = _solve(pd, lim, names, end_speed, safety=safety, solver=solver, tol=tol,
                  dense_factor=dense_factor, refine=refine)
    if isinstance(prof, _Failure):
        return _no_trajectory(pd, names, end_speed, solver, n_grid, prof)
    return _sampled(pd, names, prof, end_speed, tol=tol, dt=dt, solver=solver, n_grid=n_grid)
