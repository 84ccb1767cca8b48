"""Figures of :mod:`jaxpivot.study.robustness`: success against the finger error's half-width,
and the release alternatives' success map with the plan's choice.

Drawn on ``matplotlib.figure.Figure`` with an Agg canvas (the caller's backend is left alone);
each function writes ``path`` (PNG, PDF, ... by extension) and returns it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from jaxpivot.errors import InvalidInputError

__all__ = ["plot_finger_error_curves", "plot_release_map"]


def _figure(size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def plot_finger_error_curves(curves, path, *, title: str | None = None) -> Path:
    """Success (%) against the finger error's half-width (mm), one colour per scene: the
    single shot solid, the full strategy dashed, each with a band of +-2 binomial standard
    errors; a grey line at the planning model's half-width.

    ``curves``: :class:`~jaxpivot.study.robustness.FingerErrorCurve` records (a list, or one).
    """
    curves = [curves] if hasattr(curves, "half_widths") else list(curves)
    if not curves:
        raise InvalidInputError("plot_finger_error_curves needs at least one FingerErrorCurve")
    fig = _figure((6.4, 4.2))
    ax = fig.add_subplot()
    for k, c in enumerate(curves):
        colour = f"C{k}"
        rows = [("single shot", c.half_widths, c.single, c.single_se, "-", "o")]
        if c.full is not None:
            rows.append((f"full (<= {c.max_repivots} re-pivots)", c.full_half_widths, c.full,
                         c.full_se, "--", "s"))  # fmt: skip
        for label, x, rate, se, ls, marker in rows:
            x = x * 1e3
            ax.plot(x, 100 * rate, ls=ls, marker=marker, ms=3.5, color=colour,
                    label=f"{c.scene}: {label}")  # fmt: skip
            ax.fill_between(x, 100 * np.clip(rate - 2 * se, 0, 1),
                            100 * np.clip(rate + 2 * se, 0, 1), color=colour, alpha=0.12, lw=0)
    planned = curves[0].planning_noise.finger_distance * 1e3
    ax.axvline(planned, color="0.5", lw=0.8, ls=":",
               label=f"planned for +-{planned:.2f} mm")  # fmt: skip
    ax.set_xlabel("finger error half-width a [mm] (uniform in [-a, a])")
    ax.set_ylabel(f"success within +-{math.degrees(curves[0].delta):.2f} deg [%]")
    ax.set_ylim(0, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2 if len(curves) > 1 else 1, loc="lower left")
    from jaxpivot.action.noise import NoiseModel

    n, seed, paper = curves[0].n, curves[0].seed, NoiseModel.paper()
    rest = ("other errors as NoiseModel.paper()" if all(
        c.noise.replace(finger_distance=paper.finger_distance) == paper for c in curves)
        else "other errors as given")  # fmt: skip
    ax.set_title(title or f"Success against the finger error (simulated, n = {n} per point, "
                 f"seed {seed}; {rest})", fontsize=9, wrap=True)
    fig.savefig(path, dpi=120)
    return Path(path)


def plot_release_map(m, path, *, title: str | None = None) -> Path:
    """The success map of :class:`~jaxpivot.study.robustness.ReleaseMap` ``m``: left over the
    release instant (s) and the finger distance (mm), the releases whose nominal rest angle
    lands within delta outlined; right the same releases placed at the pivot point's speed at
    the release (m/s; where several instants share a speed, the likeliest is drawn on top).
    The finger distances are the map's rows, evenly spaced (the grid
    crowds them near the loosest grip, where the landing depends most on d). The plan's
    choice is a star, the map's best a cross."""
    fig = _figure((10.0, 4.6))
    ax, ax2 = fig.subplots(1, 2, sharey=True)
    rows, pct = np.arange(m.d.size), 100 * m.success
    mesh = ax.pcolormesh(m.t_release, rows, pct, vmin=0, vmax=100, cmap="viridis",
                         shading="nearest")  # fmt: skip
    within = np.abs(m.theta_f - m.theta_d)
    if np.nanmin(within) < m.delta < np.nanmax(within):
        ax.contour(m.t_release, rows, within, levels=[m.delta], colors="w", linewidths=0.8)
    # a speed that several instants share (a cruise): the most likely drawn on top
    top = np.argsort(pct.ravel(), kind="stable")
    ax2.scatter(np.broadcast_to(m.speed[None, :], pct.shape).ravel()[top],
                np.broadcast_to(rows[:, None], pct.shape).ravel()[top], c=pct.ravel()[top],
                vmin=0, vmax=100, cmap="viridis", s=16, marker="s", lw=0)  # fmt: skip
    row_of = lambda p: int(np.argmin(np.abs(m.d - p.d)))  # noqa: E731
    for a, x_of in ((ax, lambda p: p.t_release), (ax2, lambda p: p.speed)):
        a.plot(x_of(m.chosen), row_of(m.chosen), "*", ms=14, mfc="red", mec="w",
               label=f"plan: {100 * m.chosen.success:.1f} %")  # fmt: skip
        a.plot(x_of(m.best), row_of(m.best), "x", ms=9, mew=2, color="orange",
               label=f"map's best: {100 * m.best.success:.1f} %")  # fmt: skip
    step = max(1, m.d.size // 12)
    ax.set_yticks(rows[::step], [f"{x * 1e3:.2f}" for x in m.d[::step]])
    ax.set_xlabel("release instant t_release [s, segment clock]")
    ax.set_ylabel("finger distance d [mm] (the map's rows)")
    ax2.set_xlabel("pivot-point speed at the release [m/s]")
    ax2.legend(fontsize=8, loc="best")
    fig.colorbar(mesh, ax=(ax, ax2), label="success estimate [%]")
    fam = ", ".join(f"{s:.2f}: {'-' if p is None else f'{100 * p:.0f} %'}" for s, p in m.family)
    ax.set_title(title or (f"{m.scene}: releases on the braking of the run-up capped at "
                           f"{m.speed_share:.2f} of the time optimum's peak speed "
                           f"(n = {m.n} draws each, seed {m.seed}); white: nominal landing "
                           f"within +-{math.degrees(m.delta):.2f} deg"
                           + (f"; the family's members (share: screened estimate) {fam}"
                              if fam else "")),
                 fontsize=8, wrap=True, loc="left")  # fmt: skip
    fig.savefig(path, dpi=120)
    return Path(path)
