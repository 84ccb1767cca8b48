"""Write a plan to a folder: trajectories (JSON + CSV), a summary (JSON) and figures (PNG).

Files (``write_plan(plan, robot, out)``):

* ``plan.json``: ``Plan.summary()`` (scene file, object parameters, strategy, segments, pivot
  events, waypoints, fallbacks).
* ``trajectory_<k>.json`` / ``.csv``: segment k in the timing law's export format (a
  JointTrajectory-like JSON; the final velocity is stated: zero under the braking stop model,
  v* under the instantaneous ones). The JSON also lists the segment's finger commands,
  ``"gripper_events": [{"time", "finger_distance", "delay", "what"}, ...]`` (s from the
  segment start, m, s), and where the segment lies on the plan's clock, ``"t_start"`` and
  ``"t_end"`` (s): a segment after a split starts once the swing has settled and the fingers
  have closed (plan.json's pivots give ``t_rest``; its ``duration`` runs to the last rest).
* ``joints.png``: per joint, its position and velocity over time between its limits (one
  band per joint in a position and a velocity panel, the band's edges at the joint's limits).
* ``speed.png``: the pivot point's speed over time with the release (braking) or |v*| at the
  stop (instantaneous stop models) marked.
* ``swing.png``: the object's angle theta(t) from each release (the predicted swing): the
  planner's stored prediction under the braking model, else drawn with the object parameters
  the plan carries (``Plan.params``), never a scene reloaded by name; with theta_d and the
  band theta_d +- delta (under every stop model).

The output folder (:mod:`jaxpivot.task._staging`, re-exported here): :func:`check_output` says
whether a path can take the files; call it before planning. :func:`output_lock` keeps a second
process off the same folder; :func:`staged_folder` writes into a temporary sibling swapped into
place at the end (a failure leaves nothing half-written; files jaxpivot did not write are kept).
:func:`write_plan` uses all three; :func:`write_plan_files` writes into a folder as it is.

Figures are drawn on ``matplotlib.figure.Figure`` with an Agg canvas: the caller's matplotlib
backend is never changed. They are drawn cheaply (a fresh process pays for matplotlib's first
figure): fixed margins instead of a layout engine, and few Axes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxpivot.errors import InvalidInputError
from jaxpivot.task._staging import (  # noqa: F401 - the output folder's API, re-exported
    PLAN_FILES,
    check_output,
    is_plan_file,
    output_lock,
    staged_folder,
    staged_new,
)

# ---------------------------------------------------------------------------------------------
# the plan's files


def write_plan(plan, robot, out, *, params=None, figures: bool = True,
               force: bool = False) -> list[Path]:  # fmt: skip
    """Write ``plan``'s files (see the module docstring) into folder ``out``, atomically.

    Args:
        plan: a :class:`jaxpivot.task.records.Plan`.
        robot: the robot it was planned for (joint limits, pivot-point Jacobian, inverse
            dynamics for the trajectories' feed-forward efforts).
        out: the folder; new, empty, or (with ``force``) one whose jaxpivot files are replaced
            as a whole (stale ``trajectory_<k>`` files of an earlier plan are removed).
        params: object parameters for the swing figure (default: ``plan.params``).
        figures: write the PNG figures.

    Returns:
        The written paths, sorted, inside ``out``.

    Raises:
        OutputPathError: ``out`` cannot be used (see :func:`check_output`), or another process
            is writing it (:func:`output_lock`).
        InvalidInputError: figures asked for a plan that carries no object parameters.
    """
    check_plan_files(plan, params=params, figures=figures)
    _check_robot(robot)
    with output_lock(out), staged_folder(out, force=force) as tmp:
        write_plan_files(plan, robot, tmp, params=params, figures=figures)
        names = sorted(p.name for p in tmp.iterdir())
    return [Path(out) / name for name in names]


def check_plan_files(plan, *, params=None, figures: bool = True) -> None:
    """InvalidInputError if :func:`write_plan_files` cannot write ``plan`` as asked: not a
    Plan, or no object parameters for the figures."""
    from jaxpivot.task.records import Plan

    if not isinstance(plan, Plan):
        raise InvalidInputError(f"plan must be a Plan (what plan_task returns), got "
                                f"{type(plan).__name__}")  # fmt: skip
    params = plan.params if params is None else params
    if figures and plan.pivots and params is None:
        raise InvalidInputError(f"plan for {plan.scene!r} carries no object parameters "
                                f"(Plan.params); pass params= or figures=False")  # fmt: skip


_ROBOT_NEEDS = ("lower", "upper", "velocity_limits", "pivot_point", "point_velocities",
                "inverse_dynamics")  # what the files and figures read of the robot


def _check_robot(robot) -> None:
    """InvalidInputError unless ``robot`` has what the plan's files need (a
    :class:`~jaxpivot.arm.robot.Robot`, or an object with the same members)."""
    missing = [a for a in _ROBOT_NEEDS if not hasattr(robot, a)]
    if missing:
        raise InvalidInputError(f"robot must be the Robot the plan was made for "
                                f"(jp.load_robot), got {type(robot).__name__} (no "
                                f"{', '.join(missing)})")  # fmt: skip


def write_plan_files(plan, robot, folder, *, params=None, figures: bool = True) -> None:
    """Write ``plan``'s files into the existing folder ``folder`` as they are (no staging, no
    lock: :func:`write_plan` adds those; the command line writes more files beside them
    before its one swap). Arguments as in :func:`write_plan`."""
    import json

    check_plan_files(plan, params=params, figures=figures)
    folder = Path(folder)
    (folder / "plan.json").write_text(json.dumps(plan.summary(), indent=2))
    for k, seg in enumerate(plan.segments):
        _write_trajectory(seg, robot, folder / f"trajectory_{k}")
    if figures:
        plot_plan(plan, robot, folder, params=plan.params if params is None else params)


def _write_trajectory(seg, robot, stem: Path) -> None:
    """The segment's trajectory as ``<stem>.json`` (with its finger commands added) and
    ``<stem>.csv``, both with the feed-forward efforts at every point (N m)."""
    import json

    from jaxpivot.timing.torque import with_efforts

    traj = with_efforts(robot, seg.trajectory)
    path = stem.with_suffix(".json")
    traj.to_json(path)
    traj.to_csv(stem.with_suffix(".csv"))
    doc = json.loads(path.read_text())
    doc["gripper_events"] = [e.to_dict() for e in seg.gripper_events]
    doc["gripper_commands"] = [  # the plan's clock, s: send at t_command, fingers there at t_done
        {"t_command": float(seg.t_start + e.time), "t_done": float(seg.t_start + e.time + e.delay),
         "finger_distance": float(e.finger_distance), "what": e.what}
        for e in seg.gripper_events]  # fmt: skip
    doc["t_start"] = float(seg.t_start)  # the plan's clock, s (as plan.json's segments)
    doc["t_end"] = float(seg.t_start + seg.duration)
    path.write_text(json.dumps(doc, indent=1, allow_nan=False))


def pivot_speed(robot, q, qd) -> np.ndarray:
    """Speed of the pivot point, m/s, (M,), for joint samples q, qd (M, n)."""
    return np.linalg.norm(robot.point_velocities(q, qd, robot.pivot_point), axis=1)


# ---------------------------------------------------------------------------------------------
# figures


def _figure(width: float, height: float, margins: tuple[float, float, float, float]):
    """An Agg-canvas figure of ``width`` x ``height`` inches with fixed margins (left, right,
    top, bottom, inches): no layout engine (the constrained layout draws a figure twice to
    measure its texts; measured 2-3x the drawing time of these figures)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    left, right, top, bottom = margins
    fig.subplots_adjust(left=left / width, right=1 - right / width, top=1 - top / height,
                        bottom=bottom / height)  # fmt: skip
    return fig


def preload_figures():
    """Start importing what the figures are drawn with (matplotlib's ``Figure``, its Agg
    canvas and PNG writer: 0.3-0.4 s in a fresh process) on a background thread, so that it
    runs while the caller plans (whose main thread mostly waits for XLA's threads). Returns
    the started thread; join it before drawing (the figures are then drawn on one thread)."""
    import threading

    def load() -> None:
        import matplotlib.backends.backend_agg  # noqa: F401
        import matplotlib.figure  # noqa: F401
        import PIL.PngImagePlugin  # noqa: F401

    thread = threading.Thread(target=load, name="jaxpivot-figure-imports", daemon=True)
    thread.start()
    return thread


def plot_plan(plan, robot, folder, *, params=None) -> None:
    """The three figures of a plan (see the module docstring) into ``folder``."""
    params = plan.params if params is None else params
    folder = Path(folder)
    plot_joints(plan, robot).savefig(folder / "joints.png", dpi=110)
    plot_speed(plan, robot).savefig(folder / "speed.png", dpi=110)
    if plan.pivots:
        plot_swing(plan, params).savefig(folder / "swing.png", dpi=110)


def _mark_stops(plan, ax) -> None:
    for p in plan.pivots:
        ax.axvline(p.t_stop, color="k", lw=0.8, ls="--")


BAND = 0.8
"""Height of a joint's band in :func:`plot_joints` (rows are 1 apart: 0.2 between bands)."""


def joint_band(y, lo: float, hi: float, row: int) -> tuple[float, float]:
    """Where :func:`plot_joints` draws a joint: ``(offset, scale)`` such that a value v (rad or
    rad/s) is drawn at ``offset + scale * v``, its limits [lo, hi] at the edges of the band
    [row, row + BAND]. Limits that are not finite (or lo >= hi) give the band to the range of
    the samples ``y`` and 0 instead."""
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        lo, hi = min(np.min(y, initial=0.0), 0.0), max(np.max(y, initial=0.0), 0.0)
        lo, hi = (lo - 0.5, hi + 0.5) if hi - lo < 1e-9 else (lo, hi)
    scale = BAND / (hi - lo)
    return row - scale * lo, scale


def plot_joints(plan, robot):
    """Per joint, a band (top to bottom in joint order) in each of two panels: position
    (left, rad) and velocity (right, rad/s) over time, scaled so that the band's edges are
    that joint's limits (dotted, the joint's colour; their values and 0 are the tick labels),
    with the stops (dashed black). One Axes per panel: a figure of 2n Axes took ~3x as long
    to draw (Axes and their ticks are matplotlib's costly part)."""
    t, q, qd, _ = plan.trajectory()
    n = q.shape[1]
    height = 0.95 * n + 1.35
    fig = _figure(10.0, height, (0.95, 0.12, 0.55, 0.8))
    fig.subplots_adjust(wspace=0.14)
    axes = fig.subplots(1, 2, sharex=True)
    limits = ((robot.lower, robot.upper), (-robot.velocity_limits, robot.velocity_limits))
    for ax, y, (lo, hi) in zip(axes, (q, qd), limits, strict=True):
        ticks, labels = [], []
        for j in range(n):
            row, colour = n - 1 - j, f"C{j % 10}"
            offset, scale = joint_band(y[:, j], lo[j], hi[j], row)
            ax.plot(t, offset + scale * y[:, j], color=colour, lw=1.4)
            if np.isfinite(lo[j]) and np.isfinite(hi[j]) and lo[j] < hi[j]:
                for edge in (row, row + BAND):
                    ax.axhline(edge, color=colour, lw=1.3, ls=":")
            ends = [(row - offset) / scale, (row + BAND - offset) / scale]
            ticks += [row, row + BAND]
            labels += [f"{v:+.2f}" for v in ends]
            if row + 0.12 < offset < row + BAND - 0.12:  # 0 inside, clear of the edges' labels
                ticks.append(offset)
                labels.append("0")
        ax.set_yticks(ticks, labels, fontsize=6)
        ax.set_ylim(-0.15, n - 1 + BAND + 0.15)
        ax.tick_params(axis="x", labelsize=7)
        ax.grid(axis="x", alpha=0.25)
        _mark_stops(plan, ax)
        ax.set_xlabel("time [s]")
    for j in range(n):
        axes[0].annotate(plan.joint_names[j] if plan.joint_names else f"joint {j}",
                         (0.0, n - 1 - j + BAND / 2), xycoords=axes[0].get_yaxis_transform(),
                         xytext=(-34, 0), textcoords="offset points", rotation=90,
                         ha="center", va="center", fontsize=8)  # fmt: skip
    axes[0].set_title("position [rad]", fontsize=9)
    axes[1].set_title("velocity [rad/s]", fontsize=9)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="0.3", lw=1.4), Line2D([], [], color="0.3", ls=":"),
               Line2D([], [], color="k", ls="--", lw=0.8)]  # fmt: skip
    fig.legend(handles, ["trajectory", "limits of that joint (band edges)",
                         "arm stops, object pivots"], loc="lower center",
               bbox_to_anchor=(0.5, 0.0), ncol=3, fontsize=8, frameon=False)  # fmt: skip
    fig.suptitle(f"{plan.scene}: {plan.strategy} plan, joint positions and velocities "
                 f"within their limits", fontsize=10)  # fmt: skip
    return fig


def plot_speed(plan, robot):
    """The pivot point's speed (m/s) over time, |v*| marked at each stop."""
    t, q, qd, _ = plan.trajectory()
    fig = _figure(8.0, 4.2, (0.7, 0.15, 0.35, 0.95))
    ax = fig.add_subplot()
    ax.plot(t, pivot_speed(robot, q, qd), label="pivot point speed")
    for k, p in enumerate(plan.pivots):
        t_mark = p.t_stop if p.stop is None else p.t_stop - p.stop.braking[1] + p.stop.t_release
        what = "stop" if p.stop is None else "release"
        ax.plot([t_mark], [p.speed], "*", color=f"C{k + 1}", ms=12,
                label=f"{what} {k}: |v| = {p.speed:.3f} m/s")  # fmt: skip
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.grid(alpha=0.25)
    fig.legend(loc="lower center", bbox_to_anchor=(0.5, 0.0), fontsize=8, ncol=3,
               frameon=False)  # fmt: skip
    ax.set_title(f"{plan.scene}: pivot point speed; {plan.stop_caption()}", fontsize=10)
    return fig


def plot_swing(plan, params):
    """theta(t) (deg) after each stop, from ``params``, with theta_d +- delta where known."""
    fig = _figure(8.0, 4.2, (0.7, 0.15, 0.35, 0.95))
    ax = fig.add_subplot()
    delta = plan.delta
    for k, p in enumerate(plan.pivots):
        if p.stop is not None:
            t0 = p.t_stop - p.stop.braking[1]
            ax.plot(t0 + p.stop.predicted_t, np.rad2deg(p.stop.predicted_theta), color=f"C{k}",
                    label=f"release {k}: d = {p.d * 1000:.1f} mm at "
                    f"t = {t0 + p.stop.t_release:.3f} s")  # fmt: skip
            ax.axvline(p.t_stop, color=f"C{k}", lw=0.8, ls="--")
        else:
            from jaxpivot.pivot.dynamics import swing

            res = swing(params, p.theta0, p.omega0, p.d, p.g_p, p.alpha, trace=True)
            m = int(res.n_steps) + 1
            ax.plot(p.t_stop + np.asarray(res.trace_t)[:m],
                    np.rad2deg(np.asarray(res.trace_theta)[:m]), color=f"C{k}",
                    label=f"stop {k}: d = {p.d * 1000:.1f} mm, "
                    f"omega0 = {p.omega0:+.2f} rad/s")  # fmt: skip
        ax.axhline(np.rad2deg(p.theta_d), color="g", lw=0.8)
        if delta is not None:
            for s in (-1, 1):
                ax.axhline(np.rad2deg(p.theta_d + s * delta), color="g", lw=0.6, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("object angle theta [deg]")
    ax.grid(alpha=0.25)
    band = "" if delta is None else f", dotted: +- delta = {np.rad2deg(delta):.2f} deg"
    ax.set_title(f"{plan.scene}: the object's swing after the stop (green: theta_d{band})",
                 fontsize=10)  # fmt: skip
    fig.legend(loc="lower center", bbox_to_anchor=(0.5, 0.0), fontsize=8, ncol=2,
               frameon=False)  # fmt: skip
    return fig
