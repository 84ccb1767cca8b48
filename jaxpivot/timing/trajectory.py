"""A timed joint trajectory (:class:`Trajectory`) and its files: JointTrajectory-like JSON and CSV.

JSON (``format: "jaxpivot.trajectory/1"``), modelled on ROS ``trajectory_msgs/JointTrajectory``::

    {"format": "jaxpivot.trajectory/1",
     "joint_names": [...],
     "points": [{"positions": [...], "velocities": [...], "accelerations": [...],
                 "effort": [...],                         # N·m (only when efforts are set)
                 "time_from_start": 0.01}, ...],          # rad, rad/s, rad/s², seconds
     "final_velocity_nonzero": true,
     "note": "The final velocity is NOT zero ...",
     "end_speed": 0.3, "end_velocity": [vx, vy, vz],       # m/s, world frame
     "duration": ..., "feasible": ..., "reason": ..., "max_end_speed": ..., "violations": {...},
     "message": ..., "solver": ..., "n_grid": ...,
     "path": {"knots": [...], "waypoints": [[...], ...]}, "s_grid": [...], "b": [...]}

The last point carries the non-zero final velocity. Most trajectory controllers assume a
trajectory ends at rest (and may decelerate, or reject it): ``final_velocity_nonzero`` and
``note`` say so. ``path``/``s_grid``/``b`` (the spline and the ṡ² profile) make reading back exact.
Non-finite numbers are written as ``null``.

Efforts: a trajectory whose ``effort`` is set (:func:`jaxpivot.timing.torque.with_efforts`: the
feed-forward motor torques τ_ff = rnea(q, q̇, q̈) − S g(q), N·m, springs taken off) carries them
at every point, ``"effort"`` in the JSON (as ``JointTrajectoryPoint.effort``) with
``"effort_unit": "N m"``, and columns ``effort_<joint>…`` after the accelerations in the CSV.

CSV: ``#`` comment lines first (one states the final velocity, one holds the metadata as JSON),
then the header ``t,q_<joint>…,qd_<joint>…,qdd_<joint>…[,effort_<joint>…]`` and one row per
sample (17 digits).
"""

from __future__ import annotations

import enum
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from jaxpivot.errors import InfeasibleTrajectoryError, TimingInputError
from jaxpivot.timing import topp
from jaxpivot.timing.spline import JointSpline

FORMAT = "jaxpivot.trajectory/1"
EFFORT_NOTE = ("effort: feed-forward motor torques, N m, rnea(q, qd, qdd) minus the static "
               "gravity torque of the spring-carried joints (the robot file's "
               "gravity_compensated): add them to the controller's feedback torque (less "
               "the gravity torque where the arm's firmware compensates gravity itself).")


class TimingStatus(enum.StrEnum):
    """Outcome of the timing law (``Trajectory.reason``).

    A ``str`` enum: each member equals its value (``TimingStatus.OK == "ok"``), and the value
    is what the JSON and CSV files hold.
    """

    OK = "ok"
    """Feasible: every limit holds within ``tol`` on the dense check."""
    END_VELOCITY_CAP = "end_velocity_cap"
    """A joint velocity limit at the end caps the end speed below the request (or the gripper
    does not translate at the end of the path)."""
    ACCELERATION = "acceleration"
    """The acceleration (and torque) limits cannot reach the end speed from rest (or the path
    admits no motion at some grid point)."""
    LIMITS_VIOLATED = "limits_violated"
    """A limit is exceeded between grid points by more than ``tol``, or the spline leaves the
    joint range."""
    GRAVITY = "gravity"
    """With torque limits: gravity alone needs more motor torque than a joint's limit somewhere
    on the path, so the arm cannot even be held there."""


def _status(value, path) -> TimingStatus:
    try:
        return TimingStatus(value)
    except ValueError:
        allowed = ", ".join(repr(r.value) for r in TimingStatus)
        raise TimingInputError(f"{path}: unknown reason {value!r}; allowed {allowed}") from None


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed joint trajectory (world frame for Cartesian quantities, SI units).

    Attributes:
        joint_names: names of the n joints.
        t: sample times, s, (M,), from 0 to ``duration`` (empty when there is no trajectory).
        q, qd, qdd: joint positions (rad), velocities (rad/s), accelerations (rad/s²), (M, n).
        duration: s (NaN when there is no trajectory).
        end_velocity: gripper linear velocity at the end, m/s, (3,), world frame.
        end_speed: requested gripper speed at the end, m/s.
        feasible: whether the trajectory respects every limit (within ``tol``).
        reason: a :class:`TimingStatus` (a ``str``: ``"ok"``, ``"end_velocity_cap"``,
            ``"acceleration"``, ``"limits_violated"`` or ``"gravity"``).
        max_end_speed: largest end speed the limits allow on this path, m/s.
        violations: largest relative excess found by the dense check, per limit
            (``"velocity"``, ``"acceleration"``, and when limited ``"torque"`` (motor torque)
            and ``"gripper_speed"``: max |x|/limit − 1; ``"position"``: overshoot beyond
            [lower, upper] over the joint range), clipped at 0; NaN when not checked.
        message: a sentence saying which limit binds, with numbers.
        solver: ``"passes"`` or ``"casadi"`` (``""`` when loaded from CSV).
        n_grid: grid size the profile was computed on (after any local refinement).
        path: the joint spline q(s), or None (loaded from CSV).
        s_grid: the grid on s ∈ [0, 1], (n_grid,), or None.
        b: ṡ² on ``s_grid``, (n_grid,), or None; s̈ is constant between grid points. With
            ``path`` it defines the exact trajectory that :meth:`sample` evaluates.
        effort: feed-forward motor torques at the samples, N·m, (M, n), or None (not
            computed; :func:`jaxpivot.timing.torque.with_efforts` sets them).
    """

    joint_names: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    duration: float
    end_velocity: np.ndarray
    end_speed: float
    feasible: bool
    reason: TimingStatus
    max_end_speed: float
    violations: dict[str, float] = field(default_factory=dict)
    message: str = ""
    solver: str = ""
    n_grid: int = 0
    path: JointSpline | None = None
    s_grid: np.ndarray | None = None
    b: np.ndarray | None = None
    effort: np.ndarray | None = None

    @property
    def final_velocity_nonzero(self) -> bool:
        """True when the trajectory ends with the gripper moving (most controllers assume rest)."""
        return bool(np.any(self.end_velocity != 0.0))

    def raise_if_infeasible(self) -> Trajectory:
        """Return ``self`` if feasible, else raise :class:`InfeasibleTrajectoryError`."""
        if not self.feasible:
            raise InfeasibleTrajectoryError(
                f"trajectory infeasible ({self.reason}): {self.message} "
                f"(requested end speed {self.end_speed:.6g} m/s, achievable at most "
                f"{self.max_end_speed:.6g} m/s)")
        return self

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q (rad), qd (rad/s), qdd (rad/s²) at times ``t`` (s, scalar or (M,)); each (M, n).

        Exact along the spline and s-profile; for a trajectory read from CSV, quintic Hermite
        interpolation of the stored samples. Times must lie in [0, duration].
        """
        if self.t.size == 0:
            raise InfeasibleTrajectoryError(
                f"no trajectory to sample (reason {self.reason}): {self.message}")
        tt = np.atleast_1d(np.asarray(t, dtype=float)).reshape(-1)
        eps = 1e-9 * max(1.0, self.duration)
        if not np.all(np.isfinite(tt)) or tt.min() < -eps or tt.max() > self.duration + eps:
            raise TimingInputError(
                f"sample times must lie in [0, {self.duration:.6g}] s; got range "
                f"[{tt.min():.6g}, {tt.max():.6g}]")
        tt = np.clip(tt, 0.0, self.duration)
        if self.path is None or self.b is None or self.s_grid is None:
            return hermite5(tt, self.t, self.q, self.qd, self.qdd)
        s, sd, sdd = _s_of_t(self.s_grid, self.b, tt)
        return _joint_motion(self.path, s, sd, sdd)

    def to_json(self, path) -> None:
        """Write a JointTrajectory-like JSON file (see :mod:`jaxpivot.timing.trajectory`)."""
        write_json(self, path)

    def to_csv(self, path) -> None:
        """Write a CSV file: header t, q_*, qd_*, qdd_* (and effort_* when set); comment lines
        state the final velocity."""
        write_csv(self, path)

    @classmethod
    def from_json(cls, path) -> Trajectory:
        """Read a file written by :meth:`to_json` (exact: the spline and profile are stored)."""
        return read_json(path)

    @classmethod
    def from_csv(cls, path) -> Trajectory:
        """Read a file written by :meth:`to_csv` (samples and metadata)."""
        return read_csv(path)


def _s_of_t(grid: np.ndarray, b: np.ndarray, t: np.ndarray):
    """Path parameter s, ṡ, s̈ at times t for the piecewise-constant-s̈ profile b on ``grid``."""
    N = b.shape[0]
    delta = np.diff(grid)
    times = topp.traversal_times(b, delta)
    a = np.diff(b) / (2.0 * delta)
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, N - 2)
    tau = np.clip(t - times[i], 0.0, times[i + 1] - times[i])
    sd0 = np.sqrt(b[i])
    s = np.clip(grid[i] + sd0 * tau + 0.5 * a[i] * tau**2, grid[i], grid[i + 1])
    sd = np.maximum(sd0 + a[i] * tau, 0.0)
    return s, sd, a[i]


def _joint_motion(spl: JointSpline, s, sd, sdd):
    """q, qd = q' ṡ, qdd = q' s̈ + q'' ṡ² at path parameters s with ṡ, s̈ (all (M,))."""
    q, dq, ddq = spl.derivatives(s)
    return q, dq * sd[:, None], dq * sdd[:, None] + ddq * (sd**2)[:, None]

_META = ("duration", "end_speed", "end_velocity", "feasible", "reason", "max_end_speed",
         "violations", "message", "solver", "n_grid")


def _clean(x):
    """JSON-safe value: numpy → Python, NaN/inf → None."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, np.ndarray | list | tuple):
        return [_clean(v) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def _unclean(x):
    return float("nan") if x is None else x


def _note(traj) -> str:
    if traj.final_velocity_nonzero:
        return (f"The final velocity is NOT zero: the gripper moves at {traj.end_speed:.6g} m/s "
                "when the trajectory ends (it launches the pivoting swing). Most controllers "
                "assume a trajectory ends at rest; send it to one that accepts a moving end.")
    return "The trajectory ends at rest."


def _meta(traj) -> dict:
    d = {k: getattr(traj, k) for k in _META}
    d["reason"] = str(traj.reason)  # the plain string (a TimingStatus member's value) in files
    d["final_velocity_nonzero"] = traj.final_velocity_nonzero
    return d


def _point(traj, k: int) -> dict:
    """Point k of the JSON: positions, velocities, accelerations (and effort), time."""
    p = {"positions": traj.q[k], "velocities": traj.qd[k], "accelerations": traj.qdd[k]}
    if traj.effort is not None:
        p["effort"] = traj.effort[k]
    p["time_from_start"] = traj.t[k]
    return p


def write_json(traj, path) -> None:
    """Write ``traj`` (a :class:`~jaxpivot.timing.law.Trajectory`) as JSON to ``path``."""
    doc = {"format": FORMAT, "joint_names": list(traj.joint_names),
           "points": [_point(traj, k) for k in range(traj.t.shape[0])],
           "final_velocity_nonzero": traj.final_velocity_nonzero, "note": _note(traj)}
    if traj.effort is not None:
        doc["effort_unit"] = "N m"
        doc["effort_note"] = EFFORT_NOTE
    doc.update(_meta(traj))
    if traj.path is not None:
        doc["path"] = {"knots": traj.path.knots, "waypoints": traj.path.waypoints}
    if traj.b is not None and traj.s_grid is not None:
        doc["s_grid"], doc["b"] = traj.s_grid, traj.b
    Path(path).write_text(json.dumps(_clean(doc), indent=1, allow_nan=False))


def _build(names, t, q, qd, qdd, meta, spline=None, grid=None, b=None, path="", effort=None):
    arrays = [np.asarray(x, dtype=float) for x in (t, q, qd, qdd)]
    n = len(names)
    t, q, qd, qdd = arrays[0].reshape(-1), *(x.reshape(-1, n) for x in arrays[1:])
    ev = np.array([_unclean(v) for v in meta["end_velocity"]], dtype=float)
    viol = {k: _unclean(v) for k, v in meta["violations"].items()}
    if effort is not None:
        effort = np.asarray(effort, dtype=float).reshape(-1, n)
        effort.setflags(write=False)
    for arr in (t, q, qd, qdd, ev):
        arr.setflags(write=False)
    return Trajectory(tuple(names), t, q, qd, qdd, _unclean(meta["duration"]), ev,
                      float(meta["end_speed"]), bool(meta["feasible"]),
                      _status(meta["reason"], path),
                      _unclean(meta["max_end_speed"]), viol, str(meta["message"]),
                      str(meta["solver"]), int(meta["n_grid"]), spline, grid, b, effort)


def read_json(path):
    """Read a trajectory written by :func:`write_json`."""
    doc = json.loads(Path(path).read_text())
    if doc.get("format") != FORMAT:
        raise TimingInputError(f"{path}: not a {FORMAT} file (format={doc.get('format')!r})")
    names = doc["joint_names"]
    pts = doc["points"]
    n = len(names)
    cols = [np.array([p[k] for p in pts], dtype=float).reshape(len(pts), n)
            for k in ("positions", "velocities", "accelerations")]
    t = np.array([p["time_from_start"] for p in pts], dtype=float)
    spline = JointSpline.from_waypoints(doc["path"]["waypoints"]) if "path" in doc else None
    grid = b = None
    if "b" in doc:
        grid, b = np.array(doc["s_grid"], dtype=float), np.array(doc["b"], dtype=float)
        grid.setflags(write=False)
        b.setflags(write=False)
    effort = (np.array([p["effort"] for p in pts], dtype=float).reshape(len(pts), n)
              if "effort_unit" in doc else None)
    return _build(names, t, *cols, doc, spline, grid, b, path, effort)


def write_csv(traj, path) -> None:
    """Write ``traj`` as CSV (comment lines, header, one row per sample) to ``path``."""
    names = traj.joint_names
    parts = ("q", "qd", "qdd") + (("effort",) if traj.effort is not None else ())
    header = ["t"] + [f"{p}_{j}" for p in parts for j in names]
    ev = ", ".join(f"{v:.6g}" for v in traj.end_velocity)
    units = "s, rad, rad/s, rad/s^2" + (", N m (effort)" if traj.effort is not None else "")
    lines = [f"# jaxpivot trajectory ({FORMAT}); units: {units}",
             f"# final_velocity_nonzero: {str(traj.final_velocity_nonzero).lower()}; "
             f"end_speed: {traj.end_speed:.6g} m/s; end_velocity (world): [{ev}] m/s. "
             + _note(traj),
             "# meta: " + json.dumps(_clean(_meta(traj)), allow_nan=False)]
    if traj.effort is not None:
        lines.append("# " + EFFORT_NOTE)
    lines.append(",".join(header))
    cols = [traj.t, traj.q, traj.qd, traj.qdd] + ([traj.effort] if traj.effort is not None else [])
    data = np.column_stack(cols) if traj.t.size else []
    lines += [",".join(f"{v:.17g}" for v in row) for row in data]
    Path(path).write_text("\n".join(lines) + "\n")


def read_csv(path):
    """Read a trajectory written by :func:`write_csv` (samples only: no spline/profile)."""
    meta = None
    rows = []
    header = None
    for line in Path(path).read_text().splitlines():
        if line.startswith("# meta: "):
            meta = json.loads(line[len("# meta: "):])
        elif line.startswith("#") or not line.strip():
            continue
        elif header is None:
            header = line.split(",")
        else:
            rows.append([float(v) for v in line.split(",")])
    if meta is None or header is None or header[0] != "t":
        raise TimingInputError(f"{path}: not a jaxpivot trajectory CSV (no meta line or header)")
    names = [h[2:] for h in header[1:] if h.startswith("q_")]
    n = len(names)
    width = 1 + 3 * n + (n if f"effort_{names[0]}" in header else 0) if n else 1
    if len(header) != width:
        raise TimingInputError(f"{path}: header has {len(header)} columns, expected {width}")
    data = np.array(rows, dtype=float).reshape(len(rows), width)
    effort = data[:, 1 + 3 * n:] if width > 1 + 3 * n else None
    return _build(names, data[:, 0], data[:, 1:1 + n], data[:, 1 + n:1 + 2 * n],
                  data[:, 1 + 2 * n:1 + 3 * n], meta, path=path, effort=effort)


def hermite5(tq, t, q, qd, qdd):
    """Quintic Hermite interpolation of samples (t (M,), q/qd/qdd (M, n)) at times tq (K,).

    Matches position, velocity and acceleration at every sample; returns q, qd, qdd (K, n).
    """
    i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.shape[0] - 2)
    h = (t[i + 1] - t[i])[:, None]
    u = ((tq - t[i])[:, None]) / h
    p0, v0, a0 = q[i], qd[i] * h, qdd[i] * h**2          # scaled to the unit interval
    p1, v1, a1 = q[i + 1], qd[i + 1] * h, qdd[i + 1] * h**2
    # power-form coefficients on u ∈ [0, 1]
    c3 = 10 * (p1 - p0) - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1
    c4 = -15 * (p1 - p0) + 8 * v0 + 7 * v1 + 1.5 * a0 - a1
    c5 = 6 * (p1 - p0) - 3 * (v0 + v1) - 0.5 * (a0 - a1)
    c2 = 0.5 * a0
    pos = p0 + u * (v0 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
    vel = v0 + u * (2 * c2 + u * (3 * c3 + u * (4 * c4 + u * 5 * c5)))
    acc = 2 * c2 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5))
    return pos, vel / h, acc / h**2
