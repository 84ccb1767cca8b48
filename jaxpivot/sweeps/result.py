"""The result of an in-memory sweep, :class:`SweepResult`: its arrays, its ``.npz`` file and its
figure (a success map or the rest angle over the first two axes, on an Agg canvas).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.sweeps._lanes import UNITS

__all__ = ["SweepResult"]


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """A sweep: ``theta_f`` (rad) and ``regime`` with shape ``tuple(len(v) for v in axes)``.

    ``success`` (bool, same shape) is present when ``theta_d`` was given. ``metadata`` holds
    the fixed values, theta_d, delta, units and the device count.
    """

    axes: dict[str, np.ndarray]
    theta_f: np.ndarray
    regime: np.ndarray
    success: np.ndarray | None
    metadata: dict[str, Any]

    def save(self, out, *, png: bool = True) -> tuple[Path, Path | None]:
        """Write ``<out>.npz`` (axes, values, metadata as JSON) and ``<out>.png`` (heat map)."""
        out = Path(out)
        base = out.with_suffix("") if out.suffix in (".npz", ".png") else out
        base.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f"axis_{k}": v for k, v in self.axes.items()}
        arrays.update(theta_f=self.theta_f, regime=self.regime)
        if self.success is not None:
            arrays["success"] = self.success
        npz = base.with_name(base.name + ".npz")
        np.savez(npz, axes=np.array(list(self.axes)), metadata=json.dumps(self.metadata), **arrays)
        return npz, (self.plot(base.with_name(base.name + ".png")) if png else None)

    def plot(self, path) -> Path:
        """PNG of the first two axes (the others at their first value) on an Agg canvas.

        A success map is drawn in two colours (success / miss) with a legend; otherwise the
        rest angle theta_f in degrees with a colour bar. Angles (theta0, alpha) are shown in
        degrees and lengths (d, d0, r) in mm; the title says what is mapped and at which
        fixed values. One axis: a curve.
        """
        self.figure().savefig(path, dpi=100)
        return Path(path)

    def figure(self):
        """The figure :meth:`plot` writes, a ``matplotlib.figure.Figure`` on an Agg canvas."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        names = list(self.axes)
        idx = tuple([slice(None)] * min(2, len(names)) + [0] * max(len(names) - 2, 0))
        binary = self.success is not None
        z = (self.success if binary else np.degrees(self.theta_f))[idx].astype(float)
        fig = Figure(figsize=(7.4, 5.0), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        if len(names) == 1:
            _plot_curve(ax, names[0], self.axes[names[0]], z, binary)
        else:
            _plot_map(fig, ax, names[:2], self.axes, z, binary)
        ax.set_title(_plot_title(self, names, z), fontsize=9)
        return fig


# ---------------------------------------------------------------------------------------------
# the figure of a sweep: display units, the map or curve, the title

_SHOWN = {"theta0": ("deg", 180.0 / math.pi), "alpha": ("deg", 180.0 / math.pi),
          "d": ("mm", 1e3), "d0": ("mm", 1e3), "r": ("mm", 1e3)}  # fmt: skip
"""name -> (unit, factor from SI) for the figure; other names keep their SI unit."""
_MISS, _HIT = "#d3d3d3", "#1a9850"  # the two colours of a success map


def _shown(name: str, values) -> tuple[np.ndarray, str]:
    """Values of ``name`` in the figure's unit, and that unit."""
    unit, factor = _SHOWN.get(name, (UNITS[name], 1.0))
    return np.asarray(values, float) * factor, unit


def _ticks(axis, values) -> None:
    """Ticks at the values themselves when there are few, else at most 6 round ones."""
    from matplotlib.ticker import MaxNLocator

    if len(values) <= 8:
        axis.set_ticks(values, [f"{v:.4g}" for v in values])
    else:
        axis.set_major_locator(MaxNLocator(nbins=6))


def _plot_map(fig, ax, names, axes, z, binary: bool) -> None:
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    (y, y_unit), (x, x_unit) = (_shown(n, axes[n]) for n in names)
    if binary:
        im = ax.pcolormesh(x, y, z, shading="nearest", cmap=ListedColormap([_MISS, _HIT]),
                           norm=BoundaryNorm([-0.5, 0.5, 1.5], 2))  # fmt: skip
        fig.legend([Patch(color=_HIT), Patch(color=_MISS)],
                   ["success", "miss (or not held)"],
                   loc="outside lower center", ncol=2, fontsize=8, frameon=False)  # fmt: skip
    else:
        im = ax.pcolormesh(x, y, z, shading="nearest", cmap="viridis")
        blank = " (blank: not held)" if np.isnan(z).any() else ""
        fig.colorbar(im, ax=ax, label=f"rest angle theta_f [deg]{blank}")
    _ticks(ax.xaxis, x)
    _ticks(ax.yaxis, y)
    ax.set_xlabel(f"{names[1]} [{x_unit}]")
    ax.set_ylabel(f"{names[0]} [{y_unit}]")


def _plot_curve(ax, name, values, z, binary: bool) -> None:
    x, unit = _shown(name, values)
    if binary:
        ax.step(x, z, where="mid", color=_HIT)
        ax.set_yticks([0, 1], ["miss", "success"])
        ax.set_ylim(-0.15, 1.15)
    else:
        ax.plot(x, z)
        ax.set_ylabel("rest angle theta_f [deg]")
    _ticks(ax.xaxis, x)
    ax.set_xlabel(f"{name} [{unit}]")
    ax.grid(alpha=0.3)


def _plot_title(res: SweepResult, names, z) -> str:
    """What is mapped (rest angle, or success for theta_d +- delta) and at which values."""
    meta = res.metadata
    if res.success is not None:
        what = (f"success map |theta_f - theta_d| <= delta for theta_d = "
                f"{math.degrees(meta['theta_d']):.4g} deg, delta = "
                f"{math.degrees(meta['delta']):.3g} deg ({100 * np.mean(z):.0f}% of it succeeds)")
    else:
        what = "rest angle theta_f"
    at = []
    for n, v in meta.get("fixed", {}).items():
        value, unit = _shown(n, v)
        at.append(f"{n} = {float(value):.4g} {unit}")
    for n in names[2:]:
        value, unit = _shown(n, res.axes[n][0])
        at.append(f"{n} = {float(value):.4g} {unit} (first of {len(res.axes[n])})")
    return what + ("\nat " + ", ".join(at) if at else "")
