"""Write a plan to a folder: trajectories (JSON + CSV), a summary (JSON) and figures (PNG).

Files (``write_plan(plan, robot, out)``):

* ``plan.json``: ``Plan.summary()`` (strategy, segments, pivot events, waypoints, fallbacks).
* ``trajectory_<k>.json`` / ``.csv``: segment k in the timing law's export format (a
  JointTrajectory-like JSON; the final velocity is stated since it is not zero before a pivot).
* ``joints.png``: joint positions and velocities over time with their limits.
* ``speed.png``: the pivot point's speed over time with |v*| marked at each stop.
* ``swing.png``: the object's angle theta(t) after each stop (the predicted swing).

Everything is written into a temporary folder first and moved into place at the end, so a
failure never leaves half-written outputs.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np


def write_plan(plan, robot, out, *, params=None, figures: bool = True) -> list[Path]:
    """Write ``plan``'s files into folder ``out`` (created; existing files are replaced).

    Returns the written paths.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".jaxpivot-", dir=out.parent))
    try:
        (tmp / "plan.json").write_text(json.dumps(plan.summary(), indent=2))
        for k, seg in enumerate(plan.segments):
            seg.trajectory.to_json(tmp / f"trajectory_{k}.json")
            seg.trajectory.to_csv(tmp / f"trajectory_{k}.csv")
        if figures:
            plot_plan(plan, robot, tmp, params=params)
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for f in sorted(tmp.iterdir()):
            dest = out / f.name
            os.replace(f, dest)
            written.append(dest)
        return written
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def pivot_speed(robot, q, qd) -> np.ndarray:
    """Speed of the pivot point, m/s, (M,), for joint samples q, qd (M, n)."""
    return np.array([
        np.linalg.norm(robot.jacobian(qi, point=robot.pivot_point)[:3] @ qdi)
        for qi, qdi in zip(q, qd, strict=True)
    ])  # fmt: skip


def plot_plan(plan, robot, folder, *, params=None) -> None:
    """The three figures of a plan (see the module docstring) into ``folder``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    t, q, qd, _ = plan.trajectory()
    n = q.shape[1]

    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for j in range(n):
        (line,) = axes[0].plot(t, q[:, j], label=plan.joint_names[j])
        axes[1].plot(t, qd[:, j], color=line.get_color())
        for lim in (robot.velocity_limits[j], -robot.velocity_limits[j]):
            axes[1].axhline(lim, color=line.get_color(), lw=0.6, ls=":")
    for p in plan.pivots:
        for ax in axes:
            ax.axvline(p.t_stop, color="k", lw=0.8, ls="--")
    axes[0].set_ylabel("joint position [rad]")
    axes[1].set_ylabel("joint velocity [rad/s]\n(dotted: limits)")
    axes[1].set_xlabel("time [s]")
    axes[0].legend(fontsize=7, ncol=4)
    axes[0].set_title(f"{plan.scene}: {plan.strategy} plan (dashed: arm stops, object pivots)")
    fig.tight_layout()
    fig.savefig(folder / "joints.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, pivot_speed(robot, q, qd), label="pivot point speed")
    for p in plan.pivots:
        ax.plot([p.t_stop], [p.speed], "r*", ms=12, label=f"|v*| = {p.speed:.3f} m/s")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.legend()
    ax.set_title("End-effector (pivot point) speed; the arm stops at v* and the object swings")
    fig.tight_layout()
    fig.savefig(folder / "speed.png", dpi=110)
    plt.close(fig)

    from jaxpivot.pivot.dynamics import swing

    fig, ax = plt.subplots(figsize=(8, 4))
    for p in plan.pivots:
        obj = params
        if obj is None:
            act = p.action
            obj = getattr(act, "params", None)
        if obj is None:
            from jaxpivot.task.scene import load_scene

            obj = load_scene(plan.scene).object.params
        res = swing(obj, p.theta0, p.omega0, p.d, p.g_p, p.alpha, trace=True)
        k = int(res.n_steps) + 1
        ax.plot(p.t_stop + np.asarray(res.trace_t)[:k], np.rad2deg(np.asarray(res.trace_theta)[:k]),
                label=f"d = {p.d * 1000:.1f} mm, omega0 = {p.omega0:.2f} rad/s")
        ax.axhline(np.rad2deg(p.theta_d), color="g", lw=0.8)
        for s in (-1, 1):
            ax.axhline(np.rad2deg(p.theta_d) + s * 2.86, color="g", lw=0.6, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("object angle theta [deg]")
    ax.set_title("The object's swing after the stop (green: theta_d +- 2.86 deg)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(folder / "swing.png", dpi=110)
    plt.close(fig)
