"""One solve of the timing law on a grid, and the local refinement and repair around it.

:func:`solve` builds the grid problem of :mod:`jaxpivot.timing.topp` from the limits
(:mod:`jaxpivot.timing.constraints`, :mod:`jaxpivot.timing.torque`), decides feasibility and
solves. Then, each round one re-solve and at most ``refine`` of them, the result is checked
densely (:mod:`jaxpivot.timing.dense`) and **only the intervals whose
excess is above** ``tol`` are repaired: bisected (their overshoot shrinks like O(Δ²)), or, on
the last re-solve and always with ``solver="casadi"`` (its LP is built once per grid size),
the overshooting limits are lowered by their excess at the two ends of those intervals only
(**local tightening**). The first re-solve also splits the intervals where the constant-s̈
discretisation loses time (**refinement for time**, ``accuracy``, passes only:
:func:`jaxpivot.timing.grid_refine.duration_refinement`, at most as many new points as the grid
had), so that one re-solve usually does both.

A re-solve that cannot reach the end speed any more is not applied (the previous solution is
kept and the message says so). The message says what was done.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from jaxpivot.errors import TimingError
from jaxpivot.timing import constraints as cons
from jaxpivot.timing import grid_refine, topp
from jaxpivot.timing import torque as torque_mod
from jaxpivot.timing.dense import DenseCheck, Limits, dense_check, gripper_speed_rate
from jaxpivot.timing.trajectory import TimingStatus


class Failure(NamedTuple):
    """An infeasible request: the reason, the largest achievable end speed (m/s), a sentence."""

    reason: TimingStatus
    max_speed: float
    message: str


class Profile(NamedTuple):
    """The solved ṡ² profile on its (possibly refined) grid and the dense check of it."""

    grid: np.ndarray  # s ∈ [0, 1], (N,)
    b: np.ndarray  # ṡ² on the grid, (N,)
    b_end: float  # ṡ(1)², the requested end
    max_speed: float  # largest end speed the (possibly tightened) limits allow, m/s
    check: DenseCheck
    note: str  # how the profile was repaired ("" if not)


class Setup(NamedTuple):
    """What stays fixed over the repair rounds."""

    robot: object
    spl: object  # JointSpline
    lim: Limits
    names: tuple[str, ...]
    gain: float  # |J_lin(q(1)) q'(1)|, m per unit s
    end_speed: float  # m/s
    solver: str
    torque: torque_mod.CoefficientCache | None  # A, B, g_m on the grid points (torque limits)
    brake: float = 1.0  # share of the acceleration and torque rows' room the braking may use


def _point_rows(st: Setup, grid, fac: dict) -> tuple[cons.PointRows, np.ndarray, np.ndarray]:
    """The point rows (acceleration, torque), the b bound vcap (N,) and q' (N, n) on ``grid``;
    ``fac`` holds the per-point factors (N, k) on each kind of limit."""
    q, dq, ddq = st.spl.derivatives(grid)
    rows = cons.acceleration_rows(dq, ddq, st.lim.amax * fac["acceleration"], st.names,
                                  st.lim.amax)
    vcap = cons.speed_cap(dq, st.lim.vmax * fac["velocity"])
    if st.lim.tau is not None:
        A, B, g_m = st.torque(grid)
        tau = np.maximum(st.lim.tau * fac["torque"], np.abs(g_m) * (1.0 + 1e-9))
        rows = rows.join(torque_mod.torque_rows(A, B, g_m, tau, st.names, st.lim.tau))
    if st.lim.grip is not None:
        rate = gripper_speed_rate(st.robot, q, dq)
        vcap = np.minimum(vcap, cons.speed_cap(rate, st.lim.grip * fac["gripper_speed"]))
    return rows, vcap, dq


def gravity_failure(st: Setup, grid) -> Failure | None:
    """A Failure when gravity alone needs more than a torque limit somewhere on the grid."""
    if st.lim.tau is None:
        return None
    g_m = torque_mod.motor_gravity(st.robot, st.spl(grid))
    i, j, ratio = torque_mod.gravity_excess(g_m, st.lim.tau)
    if ratio <= 1.0:
        return None
    return Failure(TimingStatus.GRAVITY, 0.0, (
        f"the arm cannot be held against gravity at s = {grid[i]:.4g}: joint {st.names[j]} "
        f"needs {abs(g_m[i, j]):.4g} N·m of motor torque at rest, its limit is "
        f"{st.lim.tau[j]:.4g} N·m"))


def _binding_at_end(prob, rows: cons.PointRows, b) -> str:
    """Label of the point row that binds on the last step of the profile ``b``."""
    a = (b[-1] - b[-2]) / (2.0 * prob.delta[-1])
    load = [np.abs(rows.F[k] * a + rows.G[k] * b[k]) / rows.scale for k in (-2, -1)]
    kind, joint = rows.labels[int(np.argmax(np.maximum(*load)))]
    return f"{kind} of joint {joint}"


class _Solved(NamedTuple):
    b: np.ndarray  # ṡ² on the grid, (N,)
    b_end: float
    max_speed: float  # m/s
    prob: topp.GridProblem


def _attempt(st: Setup, grid, fac: dict, note: str) -> _Solved | Failure:
    """One solve on ``grid``, or a Failure."""
    rows, vcap, dq = _point_rows(st, grid, fac)
    c, d, lo, hi = cons.stage_rows(rows, np.diff(grid))
    prob = topp.build_problem(grid, c, d, lo, hi, vcap)
    cap_speed = math.sqrt(vcap[-1]) * st.gain if st.gain > 1e-12 else 0.0
    max_b, b_free = topp.max_end_b(prob)
    max_speed = min(math.sqrt(max_b) * st.gain, cap_speed)
    if st.end_speed > cap_speed * (1.0 + 1e-12):
        return Failure(TimingStatus.END_VELOCITY_CAP, max_speed,
                       _cap_message(st, dq[-1], fac, cap_speed, note))
    b_end = (st.end_speed / st.gain) ** 2 if st.end_speed > 0.0 else 0.0
    if b_end > max_b * (1.0 + 1e-9):
        return Failure(TimingStatus.ACCELERATION, max_speed, (
            f"the acceleration{' and torque' if st.lim.tau is not None else ''} limits{note} "
            f"allow at most {max_speed:.6g} m/s at the end of this path starting from rest "
            f"(binding at the end: {_binding_at_end(prob, rows, b_free)})"))
    b_end = min(b_end, max_b)
    if st.solver == "casadi":
        b, status = topp.solve_lp(prob, b_end)
        if b is None:
            raise TimingError(
                f"HiGHS failed ({status}) on a problem the passes found feasible "
                f"(b_end = {b_end:.6g}, reachable up to {max_b:.6g}); try solver='passes'")
    else:
        # gentler braking: the controllable set of the rows' room scaled by st.brake (rest,
        # lo <= 0 <= hi, stays inside), the speed-up at the full limits
        brake = (topp.build_problem(grid, c, d, st.brake * lo, st.brake * hi, vcap)
                 if st.brake < 1.0 else None)  # fmt: skip
        b = topp.solve_passes(prob, b_end, brake)
    if b is None:
        return Failure(TimingStatus.ACCELERATION, max_speed,
                       "the end speed is at the edge of what the limits allow")
    if not np.all(b[1:-1] > 0.0):
        return Failure(TimingStatus.ACCELERATION, max_speed,
                       "the path cannot be traversed: a grid point admits no motion")
    return _Solved(b, b_end, max_speed, prob)


def _cap_message(st: Setup, dq_end, fac, cap_speed, note) -> str:
    if st.gain <= 1e-12:
        return (f"the gripper does not translate at the end of this path (|J_lin q'(1)| = "
                f"{st.gain:.3g} m per unit s): only end_speed = 0 is possible")
    v_use = st.lim.vmax * fac["velocity"][-1]
    with np.errstate(divide="ignore"):
        joint_cap = np.where(dq_end != 0.0, v_use / np.abs(dq_end), np.inf) * st.gain
    j = int(np.argmin(joint_cap))
    if st.lim.grip is not None and joint_cap[j] > cap_speed * (1.0 + 1e-9):
        return f"the gripper speed limit ({st.lim.grip:.4g} m/s{note}) caps the end speed"
    return (f"the velocity limit of joint {st.names[j]} ({v_use[j]:.4g} rad/s{note}) "
            f"caps the end speed at {cap_speed:.6g} m/s on this path")


def _tighten(fac: dict, check: DenseCheck, tol: float) -> dict:
    """Lower each overshooting limit by its excess at both ends of its bad intervals only."""
    out = {}
    for kind, f in fac.items():
        e = check.excess.get(kind)
        if e is None:
            out[kind] = f
            continue
        shrink = np.where(e > tol, (1.0 + 0.5 * tol) / (1.0 + np.maximum(e, 0.0)), 1.0)
        pts = np.ones_like(f)
        pts[:-1] = np.minimum(pts[:-1], shrink)
        pts[1:] = np.minimum(pts[1:], shrink)
        out[kind] = f * pts
    return out


def solve(st: Setup, grid, *, safety: float, tol: float, dense_factor: int, refine: int,
          accuracy: float | None) -> Profile | Failure:
    """Solve on ``grid``, check densely and repair locally, refining the grid where it costs
    time on the first re-solve (``accuracy``: target relative loss, passes only, at most as
    many new points as ``grid`` has); at most ``refine`` re-solves."""
    fail = gravity_failure(st, grid)
    if fail is not None:
        return fail
    n, N = len(st.names), grid.shape[0]
    fac = {"velocity": np.full((N, n), safety), "acceleration": np.full((N, n), safety),
           "torque": np.ones((N, n)), "gripper_speed": np.ones((N, 1))}
    out = _attempt(st, grid, fac, "")
    if isinstance(out, Failure):
        return out
    max_speed, note, counts = out.max_speed, "", [0, 0, 0]   # split for time, excess; tightened
    timed = accuracy is not None and st.solver == "passes"
    for attempt in range(refine + 1):
        check = dense_check(st.robot, st.spl, grid, out.b, st.lim, int(dense_factor))
        excess = check.interval_excess()
        bad = excess > tol
        parts = (grid_refine.duration_refinement(out.prob, out.b, accuracy, N)
                 if timed and attempt == 0 else np.ones(bad.shape, dtype=int))
        if (not bad.any() and np.all(parts == 1)) or attempt == refine or \
                check.per_column("position").max() > tol:
            break
        if st.solver == "passes" and (attempt < refine - 1 or not bad.any()):
            grid2, fac2 = grid_refine.subdivide(grid, fac, np.maximum(
                parts, grid_refine.overshoot_parts(excess, tol)))
            counts[0] += int(np.sum((parts > 1) & ~bad))
            counts[1] += int(bad.sum())
        else:
            grid2, fac2 = grid, _tighten(fac, check, tol)
            counts[2] += int(bad.sum())
        out2 = _attempt(st, grid2, fac2, "")
        if isinstance(out2, Failure):              # the repaired problem lost b_end: stop
            note = f"; a repair made the end speed unreachable ({out2.message}); not applied"
            break
        grid, fac, out = grid2, fac2, out2
    note = (f"; grid refined for time in {counts[0]} intervals" if counts[0] else "") + (
        _repair_note(*counts[1:], grid.shape[0]) + note)
    return Profile(grid, out.b, out.b_end, max_speed, check, note)


def _repair_note(bisected: int, tightened: int, n_points: int) -> str:
    parts = []
    if bisected:
        parts.append(f"grid refined in {bisected} intervals ({n_points} points)")
    if tightened:
        parts.append(f"limits tightened locally in {tightened} intervals")
    return ("; repaired: " + ", ".join(parts)) if parts else ""
