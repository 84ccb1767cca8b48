"""The replay's figure: one pivot's theta(t) in MuJoCo beside jaxpivot's prediction.

Drawn on ``matplotlib.figure.Figure`` with an Agg canvas (the caller's backend is left alone).
"""

from __future__ import annotations

import math

import numpy as np


def plot_pivot(pr, delta: float, scene: str):
    """Figure of :class:`jaxpivot.sim.mujoco_replay.PivotReplay` ``pr``: theta (deg) over the
    time from the segment start (s), MuJoCo's and the predicted, theta_d +- delta (green),
    the release and the end of the braking ramp (dashed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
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
    ax.set_xlabel("time from the segment start [s]")
    ax.set_ylabel("object angle theta [deg]")
    ax.grid(alpha=0.25)
    joint, ratio = pr.worst_joint()
    ax.set_title(f"{scene} pivot {pr.index}: MuJoCo replay vs prediction (green: theta_d "
                 f"+- {math.degrees(delta):.2f} deg)\nlargest motor torque {ratio:.2f}x its "
                 f"limit at {joint} (exact tracking: "
                 f"{float(np.max(pr.reference_torque_ratio)):.2f}x)",
                 fontsize=9)  # fmt: skip
    fig.legend(loc="outside lower center", fontsize=8, ncol=2, frameon=False)
    return fig
