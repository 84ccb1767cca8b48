"""The lanes of a sweep: its validated inputs (:class:`SweepSpec`), the input values of any
block of the grid, and the jitted, device-sharded swing that turns lanes into rest angles.

A sweep's grid is the outer product of its axes (``indexing="ij"``). :func:`prepare` checks the
inputs once; :func:`block_values` gives the lane values of the sub-grid picked by one slice per
axis (so an out-of-core sweep never builds more than one block of lanes), and
:func:`run_lanes` swings them on the process's local JAX devices. SI units, radians.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxpivot.errors import InvalidInputError, NotHeldError
from jaxpivot.pivot.batching import pad_lanes, padded_length
from jaxpivot.pivot.dynamics import Regime, swing_core
from jaxpivot.pivot.integrator_options import integrator_options
from jaxpivot.pivot.params import PARAM_FIELDS, ObjectParams
from jaxpivot.sweeps.axes import NAMES, TASK_FIELDS, UNITS


@dataclasses.dataclass(frozen=True, eq=False)
class SweepSpec:
    """A checked sweep: what to compute, independent of how (devices, processes, chunks).

    Attributes:
        params: the object; its fields are the defaults of the object-field names.
        axes: name -> 1-D float64 values (SI), in grid order.
        fixed: name -> scalar (SI) for the task inputs not swept.
        theta_d: wanted angle (rad) of the success map, or None; delta: its tolerance (rad).
        options: the integrator's ``(("rtol", .), ("atol", .), ("max_steps", .))``.
    """

    params: ObjectParams
    axes: dict[str, np.ndarray]
    fixed: dict[str, float]
    theta_d: float | None
    delta: float
    options: tuple

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid's shape: the axes' lengths in order."""
        return tuple(v.size for v in self.axes.values())

    @property
    def size(self) -> int:
        """Number of swings (lanes) in the grid."""
        return math.prod(self.shape)

    def describe(self) -> dict[str, Any]:
        """A JSON-ready description (the axis values excepted): names, fixed values, the
        success map's theta_d and delta, units, object, integrator options, regime codes."""
        return dict(
            axes=list(self.axes),
            shape=list(self.shape),
            fixed=dict(self.fixed),
            theta_d=self.theta_d,
            delta=self.delta,
            units=UNITS,
            params=self.params.to_dict(),
            options=dict(self.options),
            regimes={r.name: int(r) for r in Regime},
        )


def _vector(name, v) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"sweep value {name} must be real, got {v!r}") from exc
    if not np.all(np.isfinite(a)):
        raise InvalidInputError(f"sweep value {name} must be finite, got {a!r}")
    return a


def _check_names(axes, fixed) -> None:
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


def _check_ranges(params: ObjectParams, ax, fixed) -> None:
    """The object fields are valid, g_p >= 0 (m/s^2) and 0 <= d < d0 (m; the largest d0 where
    d0 is swept), checked on the axes' values (the grid is never built here)."""
    lo_hi = {k: (float(v.min()), float(v.max())) for k, v in ax.items()}
    lo_hi.update({k: (v, v) for k, v in fixed.items()})
    for k in PARAM_FIELDS:
        if k in ax:
            params.replace(**{k: ax[k]})  # validates every value
    g_lo = lo_hi["g_p"][0]
    if g_lo < 0:
        raise InvalidInputError(f"sweep value g_p must be >= 0 m/s^2, got {g_lo:g}")
    d0 = lo_hi["d0"][1] if "d0" in lo_hi else float(params.d0)
    d_lo, d_hi = lo_hi["d"]
    bad = d_lo if d_lo < 0 else (d_hi if d_hi >= d0 else None)
    if bad is not None:
        raise NotHeldError(
            f"sweep value d={bad:g} m is outside 0 <= d < d0 = {d0:g} m: the object would "
            "not be held (finger distances are in metres)"
        )


def prepare(params, axes, fixed=None, *, theta_d=None, delta=0.05, rtol=1e-6, atol=1e-8,
            max_steps=4000) -> SweepSpec:  # fmt: skip
    """Check a sweep's inputs (see :func:`jaxpivot.sweeps.grid.sweep`) into a SweepSpec.

    Raises:
        InvalidInputError: unknown names, non-finite values, g_p < 0, bad object fields;
            ``NotHeldError`` where a swept or fixed d lies outside 0 <= d < d0 (m).
    """
    if not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be an ObjectParams, got {type(params).__name__}")
    fixed = dict(fixed or {})
    _check_names(axes, fixed)
    ax = {k: _vector(k, v).reshape(-1) for k, v in axes.items()}
    if any(v.size == 0 for v in ax.values()):
        raise InvalidInputError("every sweep axis needs at least one value")
    fx = {}
    for k, v in fixed.items():
        value = _vector(k, v)
        if value.size != 1:
            raise InvalidInputError(f"fixed sweep value {k} must be a scalar, got {v!r}")
        fx[k] = float(value.reshape(()))
    if theta_d is not None and not (math.isfinite(delta) and delta > 0):
        raise InvalidInputError(f"delta must be finite and > 0 rad, got {delta!r}")
    params.replace(**{k: v for k, v in fx.items() if k in PARAM_FIELDS})  # validates
    _check_ranges(params, ax, fx)
    checked = integrator_options(rtol, atol, max_steps)
    opts = tuple((k, checked[k]) for k in ("rtol", "atol", "max_steps"))
    theta_d = None if theta_d is None else float(_vector("theta_d", theta_d))
    return SweepSpec(params, ax, fx, theta_d, float(delta), opts)


def block_values(spec: SweepSpec, block: tuple[slice, ...]) -> dict[str, np.ndarray]:
    """Name -> values per lane of the sub-grid ``block`` (one slice per axis): the sliced axes'
    outer product flattened (C order), and (shape (1,)) the fixed values and the object's
    fields that are not swept."""
    parts = [v[s] for v, s in zip(spec.axes.values(), block, strict=True)]
    grids = np.meshgrid(*parts, indexing="ij")
    values = {k: g.reshape(-1) for k, g in zip(spec.axes, grids, strict=True)}
    values.update({k: np.full(1, v) for k, v in spec.fixed.items()})
    for f in PARAM_FIELDS:
        if f not in values and getattr(spec.params, f) is not None:
            values[f] = np.asarray(getattr(spec.params, f), float).reshape(1)
    return values


@functools.lru_cache(maxsize=16)
def _sweep_fn(n_dev: int, names: tuple[str, ...], opts: tuple):
    """The jitted swing of lanes sharded over the first ``n_dev`` local devices."""
    mesh = Mesh(np.array(jax.local_devices()[:n_dev]), ("lanes",))
    spec = PartitionSpec("lanes")

    def local(lanes):
        fields = {k: lanes[k] for k in PARAM_FIELDS if k in lanes}
        p = ObjectParams(**fields)
        r = swing_core(p, *(lanes[k] for k in TASK_FIELDS), **dict(opts))
        return r.theta_f, r.regime

    # the swing builds constants inside its loops: skip the varying-axes type check
    fn = jax.shard_map(local, mesh=mesh, in_specs=({k: spec for k in names},),
                       out_specs=(spec, spec), check_vma=False)  # fmt: skip
    return jax.jit(fn), NamedSharding(mesh, spec)


def device_count(n_devices: int | None) -> int:
    """How many local JAX devices to shard over: ``n_devices`` (checked) or all of them."""
    n_local = jax.local_device_count()
    n_dev = n_local if n_devices is None else int(n_devices)
    if not 1 <= n_dev <= n_local:
        raise InvalidInputError(f"n_devices must be in 1..{n_local}, got {n_devices!r}")
    return n_dev


def run_lanes(values, n: int, n_dev: int, opts, *, pad_to: int | None = None):
    """theta_f (rad, float64) and regime (int), each (n,), of n lanes sharded over ``n_dev``
    local devices, padded (copies of the last lane) to ``pad_to`` (default n) rounded up to a
    multiple of n_dev, so that blocks of one sweep share one compilation. Call under x64."""
    n_pad = padded_length(max(n, pad_to or n), multiple=n_dev)
    names = tuple(sorted(values))
    fn, sharding = _sweep_fn(n_dev, names, opts)
    lanes = {}
    for k in names:
        v = pad_lanes(np.broadcast_to(values[k], (n,)), n_pad)
        lanes[k] = jax.device_put(jnp.asarray(v), sharding)
    theta_f, regime = fn(lanes)
    return np.asarray(theta_f)[:n], np.asarray(regime)[:n]
