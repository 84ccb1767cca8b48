"""Timing law: a minimum-time trajectory along a joint path that ends at a given gripper speed.

This is the last step of the paper's Algorithm 2 ("impose timing law on path from v*", §V-A
eq. 10, §V-C): the arm starts at rest, moves along the planned path as fast as the joint limits
allow, and reaches the final configuration with the gripper moving at ``end_speed`` (m/s) along
the path tangent, the velocity that launches the pivoting swing (``end_speed = 0``: rest to rest).

Method (details in the modules named):

1. The waypoints are interpolated by a C² not-a-knot cubic spline q(s) in a chord-length
   parameter s ∈ [0, 1] (:mod:`~jaxpivot.timing.spline`; not clamped: clamped ends would force
   q'(1) = 0).
2. On a grid of ``n_grid`` points that contains the spline knots, b = ṡ² and a = s̈ obey linear
   constraints (:mod:`~jaxpivot.timing.constraints`): joint velocity and acceleration limits, and
   optionally motor torque limits (``torque_limits``; τ = A(s) s̈ + B(s) ṡ² + g(s) by RNEA,
   :mod:`~jaxpivot.timing.torque`) and a gripper speed limit (``gripper_speed_limit``, m/s);
   b_0 = 0 and b_end = (end_speed / |J_lin(q(1)) q'(1)|)².
3. Feasibility is decided first, in closed form where one exists: the velocity (and gripper
   speed) limits cap the end speed (reason ``"end_velocity_cap"``); a forward pass from rest
   gives the largest b reachable at s = 1 under all limits, reported as ``max_end_speed``; a
   larger request fails with reason ``"acceleration"``. With torque limits, a path on which
   gravity alone needs more than a joint's limit fails with reason ``"gravity"``.
4. The minimum-time profile solves the discretised problem (:mod:`~jaxpivot.timing.topp`).
   ``solver="passes"`` (default): the backward/forward reachability passes (TOPP-RA's algorithm
   in closed form, faster than TOPP-RA, same durations to ~1e-6). ``solver="casadi"``: the LP
   "maximise Σ b" formulated in CasADi and solved by HiGHS (built once per problem size); its
   optimum can be slightly shorter (≤ ~1e-4 at n_grid = 500) but it is slower.
5. Dense check, local refinement and repair (:mod:`~jaxpivot.timing.repair`; at most
   ``refine`` re-solves, 0: a single solve). The trajectory is checked densely
   (``dense_factor`` points per interval, :mod:`~jaxpivot.timing.dense`): the largest relative
   excess of each limit is in ``violations``; above ``tol`` the result is infeasible (reason
   ``"limits_violated"``). Only the intervals that overshoot are repaired: split (the overshoot
   shrinks like O(Δ²)), or on the last re-solve (and always with the LP) their overshooting
   limits are lowered by the excess at their ends. With s̈ constant per interval a profile is
   also slower than the continuous optimum by O(Δ) where the optimal s̈ varies inside an
   interval: the first re-solve splits, too, the intervals where an estimate says time is lost
   (``accuracy``: the target relative loss; at most ``n_grid`` new points, passes only,
   :mod:`~jaxpivot.timing.grid_refine`). The message says what was done. ``safety`` < 1
   tightens the velocity/acceleration limits the solver sees; the check always uses the
   nominal ones.

The duration converges like O(1/n_grid) without the refinement for time; with it, at
n_grid = 500 it was within 0.04–0.13 % of the continuous optimum on short planner paths and
0.2–0.3 % on sharp ones, but 0.5–0.7 % on long curvy 40-waypoint paths, where the loss is spread
over the whole path (benchmarks/RESULTS.md).

Infeasible requests do not raise: they return ``feasible=False`` with the reason (a
:class:`~jaxpivot.timing.trajectory.TimingStatus`, a ``str`` enum whose values are the strings
above) and the achievable ``max_end_speed``; :meth:`Trajectory.raise_if_infeasible` raises on
demand.

End of the path: :func:`path_end_velocity` / :func:`path_end_direction` give the velocity per
unit ṡ, and its direction, of the gripper (or of a point fixed to it, e.g. the pivot point) at
s = 1: the direction v̂ of eq. (10). :func:`~jaxpivot.timing.torque.trajectory_torques` gives the
motor torques along a trajectory.

Example::

    traj = time_path(robot, path, end_speed=0.3)           # path: (N, n) rad
    traj.raise_if_infeasible()
    q, qd, qdd = traj.sample([0.0, traj.duration / 2])    # each (2, n)
    stop = time_path(robot, path, 0.0, torque_limits="urdf", n_grid=300)
    traj.to_json("move.json")
"""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.errors import TimingInputError
from jaxpivot.timing import repair, topp
from jaxpivot.timing import torque as torque_mod
from jaxpivot.timing.dense import Limits
from jaxpivot.timing.spline import JointSpline
from jaxpivot.timing.trajectory import TimingStatus, Trajectory, _joint_motion, _s_of_t

__all__ = ["TimingStatus", "Trajectory", "path_end_direction", "path_end_velocity", "time_path"]

REASONS = tuple(r.value for r in TimingStatus)  # the reason strings, in TimingStatus' order
SOLVERS = ("passes", "casadi")
_KINDS = ("velocity", "acceleration", "position")   # always in violations (torque etc. if used)

MAX_GRID = 20_000  # grid points at most: 0.3 s a timing at 10k, the duration already within
# ~1e-4 of the optimum at 500 (it converges like 1 / n_grid; see the module docstring)


def _limits(value, default, n: int, what: str) -> np.ndarray:
    arr = np.asarray(default if value is None else value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise TimingInputError(f"{what} must have shape ({n},) (one per joint); got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise TimingInputError(f"{what} must be finite and > 0 for every joint; got {arr.tolist()}")
    return arr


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


def _check_options(end_speed, solver, n_grid, tol, safety, dt, dense_factor, refine,
                   gripper_speed_limit, accuracy) -> float:
    """Validate time_path's scalar options; returns end_speed as a float (m/s)."""
    end_speed = float(end_speed)
    if not math.isfinite(end_speed) or end_speed < 0.0:
        raise TimingInputError(f"end_speed must be a finite speed >= 0 m/s; got {end_speed!r}")
    if solver not in SOLVERS:
        raise TimingInputError(f"solver must be one of {SOLVERS}; got {solver!r}")
    if isinstance(n_grid, bool) or int(n_grid) != n_grid or not 3 <= n_grid <= MAX_GRID:
        raise TimingInputError(f"n_grid must be an integer in [3, {MAX_GRID}]; got {n_grid!r}")
    grip = 1.0 if gripper_speed_limit is None else gripper_speed_limit
    acc = 1.0 if accuracy is None else accuracy
    for name, val, ok in (("tol", tol, tol >= 0), ("safety", safety, 0 < safety <= 1),
                          ("dt", dt, dt > 0), ("dense_factor", dense_factor, dense_factor >= 1),
                          ("refine", refine, refine >= 0),
                          ("accuracy", acc, acc > 0),
                          ("gripper_speed_limit", grip, grip > 0)):
        if not (math.isfinite(val) and ok):
            raise TimingInputError(f"invalid {name}={val!r}")
    return end_speed


def _check_brake(brake_share, end_speed: float, solver: str) -> float:
    """``brake_share`` as a float in (0, 1]; below 1 only rest to rest with the passes."""
    try:
        k = float(brake_share)
    except (TypeError, ValueError):
        k = math.nan
    if not (math.isfinite(k) and 0.0 < k <= 1.0):
        raise TimingInputError(f"brake_share must be a number in (0, 1] (a share of the limits' "
                               f"room the braking may use); got {brake_share!r}")  # fmt: skip
    if k < 1.0 and (end_speed > 0.0 or solver != "passes"):
        raise TimingInputError("brake_share < 1 needs a rest-to-rest timing (end_speed = 0) "
                               f"with solver='passes'; got end_speed={end_speed!r}, "
                               f"solver={solver!r}")  # fmt: skip
    return k


def _robot_limits(robot, path, vel_limits, acc_limits, torque_limits, grip) -> tuple:
    """The path as (N, n) floats and the limits (overrides applied), validated."""
    n = int(robot.nq)
    q_path = np.asarray(path, dtype=float)
    if q_path.ndim != 2 or q_path.shape[1] != n:
        raise TimingInputError(f"path must have shape (N, {n}) for this robot; got {q_path.shape}")
    vmax = _limits(vel_limits, robot.velocity_limits, n, "vel_limits")
    amax = _limits(acc_limits, robot.acceleration_limits, n, "acc_limits")
    lower = np.asarray(robot.lower, dtype=float)
    upper = np.asarray(robot.upper, dtype=float)
    tau = torque_mod.resolve_limits(robot, torque_limits)
    return q_path, Limits(vmax, amax, lower, upper, tau, None if grip is None else float(grip))


def _verdict(prof: repair.Profile, names, tol) -> tuple[bool, TimingStatus, str, dict]:
    """(feasible, reason, message, violations) from the dense check."""
    kind, value, col = prof.check.worst()
    violations = prof.check.violations()
    joint = "gripper" if kind == "gripper_speed" else names[col]
    if value <= tol:
        return True, TimingStatus.OK, (f"largest dense-check excess {max(value, 0.0):.2e} "
                                       f"({kind}, {joint}; ratio to its limit "
                                       f"{1.0 + value:.4f})"), violations
    if kind == "position":
        message = (f"the spline leaves the joint limits of {joint} by "
                   f"{100 * value:.3g} % of its range")
    else:
        message = (f"the {kind} limit of {joint} is exceeded by {100 * value:.3g} % between "
                   f"grid points (tolerance {100 * tol:.3g} %); increase n_grid or refine, "
                   "or lower safety")
    return False, TimingStatus.LIMITS_VIOLATED, message, violations


def _no_trajectory(spl, names, end_speed, solver, n_grid, lim: Limits, fail: repair.Failure):
    empty = np.zeros((0, spl.dof))
    nan = float("nan")
    kinds = _KINDS + (("torque",) if lim.tau is not None else ()) + (
        ("gripper_speed",) if lim.grip is not None else ())
    return Trajectory(names, np.zeros(0), empty, empty, empty, nan, np.full(3, nan), end_speed,
                      False, fail.reason, fail.max_speed, dict.fromkeys(kinds, nan),
                      fail.message, solver, n_grid, spl, None, None)


def _sampled(spl, gain_vec, names, prof: repair.Profile, end_speed, *, tol, dt, solver):
    """The Trajectory of a solved profile, sampled every ``dt`` s (the final time included)."""
    b, grid = prof.b, prof.grid
    duration = float(topp.traversal_times(b, np.diff(grid))[-1])
    t = np.arange(0.0, duration, dt)
    t = np.append(t[t < duration - 1e-9 * dt], duration)
    s, sd, sdd = _s_of_t(grid, b, t)
    q, qd, qdd = _joint_motion(spl, s, sd, sdd)
    _, dq1, _ = spl.derivatives(np.array([1.0]))
    q[-1], qd[-1] = spl.waypoints[-1], dq1[0] * math.sqrt(prof.b_end)
    end_velocity = gain_vec * math.sqrt(prof.b_end)
    feasible, reason, message, violations = _verdict(prof, names, tol)
    for arr in (t, q, qd, qdd, end_velocity, b, grid):
        arr.setflags(write=False)
    return Trajectory(names, t, q, qd, qdd, duration, end_velocity, end_speed, feasible, reason,
                      prof.max_speed, violations, message + prof.note, solver, grid.shape[0],
                      spl, grid, b)


def time_path(robot, path, end_speed: float, *, vel_limits=None, acc_limits=None,
              torque_limits=None, gripper_speed_limit: float | None = None,
              n_grid: int = 500, tol: float = 0.01, safety: float = 1.0,
              solver: str = "passes", dt: float = 0.01, dense_factor: int = 10,
              refine: int = 3, accuracy: float | None = 0.003,
              brake_share: float = 1.0) -> Trajectory:
    """Minimum-time trajectory along ``path`` from rest to gripper speed ``end_speed``.

    Args:
        robot: provides ``joint_names``, ``nq``, ``lower``/``upper`` (rad, (n,)),
            ``velocity_limits`` (rad/s), ``acceleration_limits`` (rad/s²) and ``jacobian(q)``
            ((6, n), LOCAL_WORLD_ALIGNED, linear rows first); for torque limits also
            ``pin_model`` or ``inverse_dynamics``, ``spring_mask`` and ``effort_limits``.
        path: joint waypoints, rad, (N, n), N ≥ 2 (repeated waypoints are dropped).
        end_speed: gripper linear speed at the end along the path tangent, m/s, ≥ 0.
        vel_limits, acc_limits: per-joint overrides (rad/s, rad/s²; scalar or (n,)).
        torque_limits: None (off), ``"urdf"`` (``robot.effort_limits``) or N·m (scalar or
            (n,)): bound on the motor torque (RNEA minus the spring-carried gravity of
            ``robot.gravity_compensated`` joints, :mod:`jaxpivot.timing.torque`).
        gripper_speed_limit: bound on the gripper frame origin's speed |J_lin q̇|, m/s (None:
            off).
        n_grid: initial grid points on s ∈ [0, 1] (≥ 3), spline knots included
            (:func:`jaxpivot.timing.topp.make_grid`); the repair may add points.
        tol: relative limit excess tolerated by the dense check (0.01 = 1 %).
        safety: factor in (0, 1] applied to the velocity/acceleration limits the solver uses.
        solver: ``"passes"`` (reachability passes, default) or ``"casadi"`` (HiGHS LP).
        dt: spacing of the stored samples ``t``, s (the final time is always included).
        dense_factor: dense-check points per grid interval.
        refine: at most this many local repairs (re-solves) when the dense check fails (see
            :mod:`jaxpivot.timing.repair`); 0 disables them.
        accuracy: target relative duration loss to the discretisation: on the first re-solve
            the intervals where an estimate says time is lost are split, adding at most
            ``n_grid`` points (:mod:`jaxpivot.timing.grid_refine`; ``solver="passes"`` only);
            None disables it.
        brake_share: in (0, 1]: the braking uses at most this share of the acceleration and
            torque limits' room (measured from holding still: the motor torque stays within
            g_m + k (±τ − g_m)), the speed-up the full limits: a gentler, longer braking to
            rest (rest to rest, ``end_speed = 0``, and ``solver="passes"`` only; 1: the time
            optimum's braking).

    Returns:
        A :class:`Trajectory`; ``feasible=False`` (with ``reason``, a :class:`TimingStatus`)
        instead of raising when the limits cannot deliver ``end_speed``.

    Raises:
        TimingInputError: NaN/negative ``end_speed``, malformed path or limits, bad options.
        TimingError: only with ``solver="casadi"``, if HiGHS fails on a problem that the passes
            found feasible (a numerical failure, not an infeasible request).
    """
    end_speed = _check_options(end_speed, solver, n_grid, tol, safety, dt, dense_factor, refine,
                               gripper_speed_limit, accuracy)
    brake = _check_brake(brake_share, end_speed, solver)
    q_path, lim = _robot_limits(robot, path, vel_limits, acc_limits, torque_limits,
                                gripper_speed_limit)
    names, n_grid = tuple(robot.joint_names), int(n_grid)
    spl = JointSpline.from_waypoints(q_path)
    _, dq1, _ = spl.derivatives(np.array([1.0]))
    gain_vec = _linear_velocity(robot, spl.waypoints[-1], dq1[0])   # m per unit s
    cache = torque_mod.CoefficientCache(robot, spl) if lim.tau is not None else None
    st = repair.Setup(robot, spl, lim, names, float(np.linalg.norm(gain_vec)), end_speed, solver,
                      cache, brake)
    prof = repair.solve(st, topp.make_grid(spl.knots, n_grid), safety=safety, tol=tol,
                        dense_factor=int(dense_factor), refine=int(refine),
                        accuracy=accuracy)
    if isinstance(prof, repair.Failure):
        return _no_trajectory(spl, names, end_speed, solver, n_grid, lim, prof)
    return _sampled(spl, gain_vec, names, prof, end_speed, tol=tol, dt=dt, solver=solver)
