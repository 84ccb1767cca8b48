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

Infeasible requests do not raise: they return ``feasible=False`` with the reason and the
achievable ``max_end_speed``; :meth:`Trajectory.raise_if_infeasible` raises on demand.

Example::

    traj = time_path(robot, path, end_speed=0.3)           # path: (N, n) rad
    traj.raise_if_infeasible()
    q, qd, qdd = traj.sample([0.0, traj.duration / 2])    # each (2, n)
    traj.to_json("move.json")
"""

from __future__ import annotations

import math

import numpy as np

from jaxpivot.errors import TimingError, TimingInputError
from jaxpivot.timing import topp
from jaxpivot.timing.spline import JointSpline
from jaxpivot.timing.trajectory import Trajectory, _joint_motion, _s_of_t

REASONS = ("ok", "end_velocity_cap", "acceleration", "limits_violated")
SOLVERS = ("passes", "casadi")


def _limits(value, default, n: int, what: str) -> np.ndarray:
    arr = np.asarray(default if value is None else value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise TimingInputError(f"{what} must have shape ({n},) (one per joint); got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise TimingInputError(f"{what} must be finite and > 0 for every joint; got {arr.tolist()}")
    return arr


def _dense_check(spl, grid, b, vmax, amax, lower, upper, factor: int) -> dict[str, np.ndarray]:
    """Per-joint largest relative excess of each limit on ``factor`` sub-steps per interval.

    Velocity/acceleration: max |x| / limit − 1; position: overshoot / joint range. Each (n,).
    """
    delta = np.diff(grid)[:, None]
    a = np.diff(b) / (2.0 * delta[:, 0])
    u = np.linspace(0.0, 1.0, factor + 1)[None, :]
    s = (grid[:-1, None] + delta * u).reshape(-1)
    bb = (b[:-1, None] + 2.0 * a[:, None] * delta * u).reshape(-1)
    aa = np.repeat(a, factor + 1)
    q, qd, qdd = _joint_motion(spl, s, np.sqrt(np.maximum(bb, 0.0)), aa)
    rng = np.where(np.isfinite(upper - lower), upper - lower, 1.0)
    return {"velocity": np.max(np.abs(qd) / vmax, axis=0) - 1.0,
            "acceleration": np.max(np.abs(qdd) / amax, axis=0) - 1.0,
            "position": np.maximum(np.max(q - upper, axis=0), np.max(lower - q, axis=0)) / rng}


def path_end_direction(robot, path) -> np.ndarray:
    """Unit direction (3,), world frame, of the gripper velocity at the end of ``path``.

    It is the direction the timing law's end velocity takes (J_lin(q(1)) q'(1) normalised);
    use it for v̂ in the paper's eq. (10). Raises if the gripper does not translate at the end.
    """
    spl = JointSpline.from_waypoints(path)
    q1, dq1, _ = spl.derivatives(np.array([1.0]))
    v = np.asarray(robot.jacobian(q1[0]))[:3] @ dq1[0]
    norm = float(np.linalg.norm(v))
    if norm <= 1e-12:
        raise TimingInputError("the gripper does not translate at the end of this path "
                               f"(|J_lin q'(1)| = {norm:.3g} m per unit s)")
    return v / norm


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
        A :class:`Trajectory`; ``feasible=False`` (with ``reason``) instead of raising when the
        limits cannot deliver ``end_speed``.

    Raises:
        TimingInputError: NaN/negative ``end_speed``, malformed path or limits, bad options.
        TimingError: only with ``solver="casadi"``, if HiGHS fails on a problem that the passes
            found feasible (a numerical failure, not an infeasible request).
    """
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
    n = int(robot.nq)
    q_path = np.asarray(path, dtype=float)
    if q_path.ndim != 2 or q_path.shape[1] != n:
        raise TimingInputError(f"path must have shape (N, {n}) for this robot; got {q_path.shape}")
    vmax = _limits(vel_limits, robot.velocity_limits, n, "vel_limits")
    amax = _limits(acc_limits, robot.acceleration_limits, n, "acc_limits")
    lower = np.asarray(robot.lower, dtype=float)
    upper = np.asarray(robot.upper, dtype=float)
    names = tuple(robot.joint_names)
    n_grid = int(n_grid)

    spl = JointSpline.from_waypoints(q_path)
    grid = topp.make_grid(spl.knots, n_grid)
    _, dq, ddq = spl.derivatives(grid)
    q_end = spl.waypoints[-1]
    gain_vec = np.asarray(robot.jacobian(q_end), dtype=float)[:3] @ dq[-1]   # m per unit s
    gain = float(np.linalg.norm(gain_vec))

    def no_trajectory(reason, max_speed, message):
        empty = np.zeros((0, n))
        return Trajectory(names, np.zeros(0), empty, empty, empty, float("nan"),
                          np.full(3, np.nan), end_speed, False, reason, max_speed,
                          {k: float("nan") for k in ("velocity", "acceleration", "position")},
                          message, solver, n_grid, spl, None, None)

    v_use, a_use = safety * vmax, safety * amax
    note = ""
    for attempt in range(refine + 1):
        prob = topp.build_grid_problem(grid, dq, ddq, v_use, a_use)
        # (1) closed-form end-speed cap from the velocity limits at s = 1
        with np.errstate(divide="ignore"):
            ratio = np.where(dq[-1] != 0.0, v_use / np.abs(dq[-1]), np.inf)
        j_cap = int(np.argmin(ratio))
        cap_speed = float(ratio[j_cap]) * gain if gain > 1e-12 else 0.0
        max_b, b_free = topp.max_end_b(prob)
        max_speed = min(math.sqrt(max_b) * gain, cap_speed)
        if end_speed > cap_speed * (1.0 + 1e-12):
            return no_trajectory("end_velocity_cap", max_speed, (
                f"the velocity limit of joint {names[j_cap]} ({v_use[j_cap]:.4g} rad/s{note}) "
                f"caps the end speed at {cap_speed:.6g} m/s on this path" if gain > 1e-12 else
                f"the gripper does not translate at the end of this path (|J_lin q'(1)| = "
                f"{gain:.3g} m per unit s): only end_speed = 0 is possible"))
        # (2) reachability under the acceleration limits (forward pass from rest)
        b_end = (end_speed / gain) ** 2 if end_speed > 0.0 else 0.0
        if b_end > max_b * (1.0 + 1e-9):
            # the joint whose acceleration limit binds on the last step of the fastest profile
            a_last = (b_free[-1] - b_free[-2]) / (2.0 * prob.delta[-1])
            load = np.maximum(np.abs(dq[-2] * a_last + ddq[-2] * b_free[-2]),
                              np.abs(dq[-1] * a_last + ddq[-1] * b_free[-1])) / a_use
            j = int(np.argmax(load))
            return no_trajectory("acceleration", max_speed, (
                f"the acceleration limits{note} allow at most {max_speed:.6g} m/s at the end "
                f"of this path starting from rest (binding at the end: joint {names[j]}, "
                f"{a_use[j]:.4g} rad/s^2)"))
        b_end = min(b_end, max_b)
        # (3) the minimum-time profile
        if solver == "casadi":
            b, status = topp.solve_lp(prob, b_end)
            if b is None:
                raise TimingError(
                    f"HiGHS failed ({status}) on a problem the passes found feasible "
                    f"(b_end = {b_end:.6g}, reachable up to {max_b:.6g}); try solver='passes'")
        else:
            b = topp.solve_passes(prob, b_end)
            if b is None:
                return no_trajectory("acceleration", max_speed,
                                     "the end speed is at the edge of what the limits allow")
        if not np.all(b[1:-1] > 0.0):
            return no_trajectory("acceleration", max_speed,
                                 "the path cannot be traversed: a grid point admits no motion")
        # (4) dense check against the nominal limits; tighten what overshoots and retry
        excess = _dense_check(spl, grid, b, vmax, amax, lower, upper, int(dense_factor))
        worst = max(excess, key=lambda k: excess[k].max())
        if excess[worst].max() <= tol or excess["position"].max() > tol or attempt == refine:
            break
        v_use = v_use * np.minimum(1.0, (1.0 + 0.5 * tol) / (1.0 + excess["velocity"]))
        a_use = a_use * np.minimum(1.0, (1.0 + 0.5 * tol) / (1.0 + excess["acceleration"]))
        note = (f"; tightened by up to {100 * (1 - min(v_use / vmax)):.3g} % (velocity), "
                f"{100 * (1 - min(a_use / amax)):.3g} % (acceleration) for the dense check")

    duration = float(topp.traversal_times(b, prob.delta)[-1])
    t = np.arange(0.0, duration, dt)
    t = np.append(t[t < duration - 1e-9 * dt], duration)
    s, sd, sdd = _s_of_t(grid, b, t)
    q, qd, qdd = _joint_motion(spl, s, sd, sdd)
    q[-1], qd[-1] = q_end, dq[-1] * math.sqrt(b_end)
    end_velocity = gain_vec * math.sqrt(b_end)
    violations = {k: max(0.0, float(v.max())) for k, v in excess.items()}
    joint = names[int(np.argmax(excess[worst]))]
    feasible = violations[worst] <= tol
    if feasible:
        reason = "ok"
        message = f"largest dense-check excess {violations[worst]:.2e} ({worst}, joint {joint})"
    elif worst == "position":
        reason = "limits_violated"
        message = (f"the spline leaves the joint limits of {joint} by "
                   f"{100 * violations[worst]:.3g} % of its range")
    else:
        reason = "limits_violated"
        message = (f"the {worst} limit of joint {joint} is exceeded by "
                   f"{100 * violations[worst]:.3g} % between grid points (tolerance "
                   f"{100 * tol:.3g} %); increase n_grid or lower safety")
    for arr in (t, q, qd, qdd, end_velocity, b, grid):
        arr.setflags(write=False)
    return Trajectory(names, t, q, qd, qdd, duration, end_velocity, end_speed, feasible, reason,
                      max_speed, violations, message + note, solver, n_grid, spl, grid, b)
