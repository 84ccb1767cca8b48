"""Batched parameter sweeps of the swing: rest angles or success maps over a grid of any inputs.

Any of the swing's inputs may be an axis (a 1-D array of values) or fixed (a scalar): the
object's fields (``inertia, mass, r, d0, mu, sigma_k, sigma_k_static, transmission``, SI),
the pose (``g_p`` m/s^2, ``alpha`` rad), the action (``d`` m, ``omega0`` rad/s signed) and
``theta0`` (rad). Object fields default to ``params``; the others must be given. The grid is
the outer product of the axes (``indexing="ij"``: the result's shape is the axes' lengths in
the order given). With ``theta_d`` the result also holds the success map
``|theta_f - theta_d| <= delta``.

The lanes are split over every JAX device (``jax.devices()``): a 1-D ``Mesh`` with
``NamedSharding``, padded to a multiple of the device count, each device swinging its own
shard (``jax.shard_map``). On a CPU, ``XLA_FLAGS=--xla_force_host_platform_device_count=N``
gives N host devices.

Example:
    >>> res = sweep(ObjectParams.paper(), axes={"omega0": np.linspace(0, 21, 200),
    ...             "d": PAPER_FINGER_DISTANCES}, fixed={"theta0": 0.1, "g_p": 9.8,
    ...             "alpha": -np.pi / 2}, theta_d=0.0)
    >>> res.save("sweep_out")  # sweep_out.npz, sweep_out.png  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxpivot._x64 import x64
from jaxpivot.errors import InvalidInputError, NotHeldError
from jaxpivot.pivot.batching import pad_lanes, padded_length
from jaxpivot.pivot.dynamics import Regime, swing_core
from jaxpivot.pivot.params import PARAM_FIELDS, PARAM_UNITS, ObjectParams

TASK_FIELDS = ("theta0", "omega0", "d", "g_p", "alpha")
NAMES = TASK_FIELDS + PARAM_FIELDS
UNITS = dict(
    theta0="rad",
    omega0="rad/s",
    d="m",
    g_p="m/s^2",
    alpha="rad",
    **PARAM_UNITS,
)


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


@functools.lru_cache(maxsize=16)
def _sweep_fn(n_dev: int, names: tuple[str, ...], opts: tuple):
    mesh = Mesh(np.array(jax.devices()[:n_dev]), ("lanes",))
    spec = PartitionSpec("lanes")

    def local(lanes):
        fields = {k: lanes[k] for k in PARAM_FIELDS if k in lanes}
        p = ObjectParams(**fields)
        r = swing_core(p, *(lanes[k] for k in TASK_FIELDS), **dict(opts))
        return r.theta_f, r.regime

    # the swing builds constants inside its loops: skip the varying-axes type check
    fn = jax.shard_map(
        local,
        mesh=mesh,
        in_specs=({k: spec for k in names},),
        out_specs=(spec, spec),
        check_vma=False,
    )
    return jax.jit(fn), NamedSharding(mesh, spec)


def _vector(name, v):
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"sweep value {name} must be real, got {v!r}") from exc
    if not np.all(np.isfinite(a)):
        raise InvalidInputError(f"sweep value {name} must be finite, got {a!r}")
    return a


def _check_task_ranges(values: dict[str, np.ndarray]) -> None:
    """g_p >= 0 (m/s^2) and 0 <= d < d0 (m; the largest d0 where d0 is swept) for every lane."""
    g_p = values["g_p"]
    if np.any(g_p < 0):
        raise InvalidInputError(f"sweep value g_p must be >= 0 m/s^2, got {g_p.min():g}")
    d, d0 = values["d"], float(np.max(values["d0"]))
    bad = d[(d < 0) | (d >= d0)]
    if bad.size:
        raise NotHeldError(
            f"sweep value d={bad[0]:g} m is outside 0 <= d < d0 = {d0:g} m: the object would "
            "not be held (finger distances are in metres)"
        )


@x64
def sweep(
    params: ObjectParams,
    axes: dict[str, Any],
    fixed: dict[str, Any] | None = None,
    *,
    theta_d: float | None = None,
    delta: float = 0.05,
    n_devices: int | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 4000,
) -> SweepResult:
    """Rest angles (and success map) over the outer product of ``axes``; see the module doc.

    Args:
        params: the object; its fields are the defaults for object-field names.
        axes: name -> 1-D array of values (SI units, rad); at least one.
        fixed: name -> scalar for the task inputs not swept (theta0, omega0, d, g_p, alpha).
        theta_d: wanted angle (rad) for a success map; delta: tolerance (rad).
        n_devices: how many of ``jax.devices()`` to shard over (default all).

    Raises:
        InvalidInputError: unknown names, non-finite values, g_p < 0, bad object fields;
            ``NotHeldError`` where a swept or fixed d lies outside 0 <= d < d0 (m).
    """
    if not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be an ObjectParams, got {type(params).__name__}")
    fixed = dict(fixed or {})
    if not axes:
        raise InvalidInputError("sweep needs at least one axis")
    for name in (*axes, *fixed):
        if name not in NAMES:
            raise InvalidInputError(f"unknown sweep name {name!r}; allowed: {', '.join(NAMES)}")
    both = set(axes) & set(fixed)
    if both:
        raise InvalidInputError(f"{sorted(both)} given both as axis and fixed")
    missing = [k for k in TASK_FIELDS if k not in axes and k not in fixed]
    if missing:
        raise InvalidInputError(f"sweep needs values for {missing} (as axes or fixed)")
    ax = {k: _vector(k, v).reshape(-1) for k, v in axes.items()}
    if any(v.size == 0 for v in ax.values()):
        raise InvalidInputError("every sweep axis needs at least one value")
    if theta_d is not None and not (math.isfinite(delta) and delta > 0):
        raise InvalidInputError(f"delta must be finite and > 0 rad, got {delta!r}")
    shape = tuple(v.size for v in ax.values())
    values = _lane_values(params, ax, fixed)
    params.replace(**{k: v for k, v in values.items() if k in PARAM_FIELDS})  # validates
    _check_task_ranges(values)
    n = int(np.prod(shape))
    devices = jax.devices()
    n_dev = len(devices) if n_devices is None else int(n_devices)
    if not 1 <= n_dev <= len(devices):
        raise InvalidInputError(f"n_devices must be in 1..{len(devices)}, got {n_devices!r}")
    opts = (("rtol", rtol), ("atol", atol), ("max_steps", max_steps))
    theta_f, regime = _run_lanes(values, n, n_dev, opts)
    theta_f, regime = theta_f.reshape(shape), regime.reshape(shape)
    success = None if theta_d is None else np.abs(theta_f - float(theta_d)) <= delta
    meta = _metadata(params, ax, fixed, theta_d, delta, n_dev)
    return SweepResult(axes=ax, theta_f=theta_f, regime=regime, success=success, metadata=meta)


# the pieces of sweep


def _lane_values(params: ObjectParams, ax, fixed) -> dict[str, np.ndarray]:
    """Name -> values per lane: the axes' outer product flattened (``indexing="ij"``), and
    (shape (1,)) the fixed values and the object's fields that are not swept."""
    grids = np.meshgrid(*ax.values(), indexing="ij") if ax else []
    values = {k: g.reshape(-1) for k, g in zip(ax, grids, strict=True)}
    values.update({k: np.full(1, float(_vector(k, v))) for k, v in fixed.items()})
    for f in PARAM_FIELDS:
        if f not in values and getattr(params, f) is not None:
            values[f] = np.asarray(getattr(params, f), float).reshape(1)
    return values


def _run_lanes(values, n: int, n_dev: int, opts) -> tuple[np.ndarray, np.ndarray]:
    """theta_f (rad) and regime, each (n,), of the n lanes sharded over ``n_dev`` devices
    (padded with copies of the first lane to a multiple of n_dev)."""
    n_pad = padded_length(n, multiple=n_dev)
    names = tuple(sorted(values))
    fn, sharding = _sweep_fn(n_dev, names, opts)
    lanes = {}
    for k in names:
        v = pad_lanes(np.broadcast_to(values[k], (n,)), n_pad)
        lanes[k] = jax.device_put(jnp.asarray(v), sharding)
    theta_f, regime = fn(lanes)
    return np.asarray(theta_f)[:n], np.asarray(regime)[:n]


def _metadata(params: ObjectParams, ax, fixed, theta_d, delta, n_dev: int) -> dict[str, Any]:
    """SweepResult.metadata: the fixed values, theta_d, delta, units, params, device count."""
    return dict(
        fixed={k: float(_vector(k, v)) for k, v in fixed.items()},
        axes=list(ax),
        theta_d=None if theta_d is None else float(theta_d),
        delta=float(delta),
        units=UNITS,
        params=params.to_dict(),
        n_devices=n_dev,
        regimes={r.name: int(r) for r in Regime},
    )
