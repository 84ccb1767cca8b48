"""The replay's figure: one pivot's theta(t) in MuJoCo beside jaxpivot's prediction, and the
pivot point's speed, the reference's and the executed one under the arm's controller.

Drawn on ``matplotlib.figure.Figure`` with an Agg canvas (the caller's backend is left alone).
"""

from __future__ import annotations

import math

import numpy as np


def speed_traces(pin, run, robot) -> dict:
    """The pivot point's speed every 5 ms of the run's arm trace (``run.arm``): ``speed_t``
    (s), on the plan's reference ``speed_ref`` and executed in MuJoCo ``speed`` (m/s)."""
    from jaxpivot.sim._replay_engine import pivot_reference
    from jaxpivot.task.output import pivot_speed

    tr = run.arm
    t = tr.t[::5]
    nom = pivot_reference(pin, 0.005, t0=0.0)
    k = np.clip(np.round((t - nom.t0) / nom.dt).astype(int), 0, len(nom.q) - 1)
    qd = np.where((t <= nom.t_end)[:, None], nom.qd[k], 0.0)
    return {"speed_t": t, "speed_ref": pivot_speed(robot, nom.q[k], qd),
            "speed": pivot_speed(robot, tr.q[::5], tr.qd[::5])}


def plot_pivot(pr, delta: float, scene: str, controller: str = ""):
    """Figure of :class:`jaxpivot.sim.mujoco_replay.PivotReplay` ``pr``: on top theta (deg)
    over the time from the segment start (s), MuJoCo's (under ``controller``, its name) and
    the predicted, theta_d +- delta (green), the release and the braking (dashed, grey); below
    the pivot point's speed (m/s), the plan's reference and the executed one in MuJoCo."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    _speed_axes(ax2, pr)
    ax.plot(pr.t, np.rad2deg(pr.theta), color="C0", lw=1.6,
            label=f"MuJoCo: rest {math.degrees(pr.theta_f):+.2f} deg")  # fmt: skip
    ax.plot(pr.predicted_t, np.rad2deg(pr.predicted_theta), color="C1", lw=1.2, ls="--",
            label=f"jaxpivot predicted: rest {math.degrees(pr.theta_f_predicted):+.2f} deg")
    ax.axhline(math.degrees(pr.theta_d), color="g", lw=0.8)
    for s in (-1, 1):
        ax.axhline(math.degrees(pr.theta_d + s * delta), color="g", lw=0.6, ls=":")
    ax.axvline(pr.t_release, color="k", lw=0.8, ls="--", label="release (fingers at d)")
    if pr.brake is not None:
        start = pr.t_release if pr.braking is None else pr.braking[0]
        ax.axvspan(start, start + pr.brake, color="0.85", zorder=0,
                   label=f"{pr.brake * 1e3:g} ms braking ramp")  # fmt: skip
    elif pr.braking is not None:
        ax.axvspan(*pr.braking, color="0.85", zorder=0, label="planned braking")
    marks = [pr.t_release, float(pr.predicted_t[0])] + ([] if pr.braking is None else
                                                        [pr.braking[0]])  # fmt: skip
    t_lo = max(0.0, min(marks) - 0.1)
    ax.set_xlim(t_lo, max(float(pr.t[-1]), float(pr.predicted_t[-1])) + 0.02)
    ax2.set_xlabel("time from the segment start [s]")
    ax.set_ylabel("object angle theta [deg]")
    ax.grid(alpha=0.25)
    joint, ratio = pr.worst_joint()
    under = f"\narm under {controller}" if controller else ""
    ax.set_title(f"{scene} pivot {pr.index}: MuJoCo replay vs prediction (green: theta_d "
                 f"+- {math.degrees(delta):.2f} deg){under}\nlargest motor torque {ratio:.2f}x its "
                 f"limit at {joint} (exact tracking: "
                 f"{float(np.max(pr.reference_torque_ratio)):.2f}x)",
                 fontsize=9)  # fmt: skip
    fig.legend(loc="outside lower center", fontsize=8, ncol=2, frameon=False)
    return fig


def _speed_axes(ax, pr) -> None:
    """The pivot point's speed: the plan's reference (dashed) and MuJoCo's executed."""
    if len(pr.speed_t):
        ax.plot(pr.speed_t, pr.speed_ref, color="k", lw=1.0, ls="--",
                label="pivot-point speed, reference")  # fmt: skip
        ax.plot(pr.speed_t, pr.speed, color="C3", lw=1.3,
                label="pivot-point speed, executed in MuJoCo")  # fmt: skip
    ax.axvline(pr.t_release, color="k", lw=0.8, ls="--")
    ax.set_ylabel("pivot speed [m/s]")
    ax.grid(alpha=0.25)
