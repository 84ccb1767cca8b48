"""Batched parameter sweeps of the swing: rest angles or success maps over a grid of any inputs.

Any of the swing's inputs may be an axis (a 1-D array of values) or fixed (a scalar): the
object's fields (``inertia, mass, r, d0, mu, sigma_k, sigma_k_static, transmission``, SI),
the pose (``g_p`` m/s^2, ``alpha`` rad), the action (``d`` m, ``omega0`` rad/s signed) and
``theta0`` (rad). Object fields default to ``params``; the others must be given. The grid is
the outer product of the axes (``indexing="ij"``: the result's shape is the axes' lengths in
the order given). With ``theta_d`` the result also holds the success map
``|theta_f - theta_d| <= delta``.

The lanes are split over every local JAX device (``jax.local_devices()``): a 1-D ``Mesh`` with
``NamedSharding``, padded to a multiple of the device count, each device swinging its own
shard (``jax.shard_map``). On a CPU, ``XLA_FLAGS=--xla_force_host_platform_device_count=N``
gives N host devices.

Example:
    >>> res = sweep(ObjectParams.paper(), axes={"omega0": np.linspace(0, 21, 200),
    ...             "d": PAPER_FINGER_DISTANCES}, fixed={"theta0": 0.1, "g_p": 9.8,
    ...             "alpha": -np.pi / 2}, theta_d=0.0)
    >>> res.save("sweep_out")  # sweep_out.npz, sweep_out.png  # doctest: +SKIP

Out of core: with ``store=PATH`` the result is streamed chunk by chunk into a Zarr store
(:mod:`jaxpivot.sweeps.store`; memory bounded by ``chunk_lanes``) and a
:class:`~jaxpivot.sweeps.store.StoredSweep` is returned; run again with the same inputs it
resumes from the chunks already finished. ``processes=N`` fills the store with N local
processes joined by ``jax.distributed`` (:mod:`jaxpivot.sweeps.distributed`).
"""

from __future__ import annotations

from jaxpivot._x64 import x64
from jaxpivot.errors import InvalidInputError
from jaxpivot.sweeps._lanes import (
    NAMES,
    TASK_FIELDS,
    UNITS,
    SweepSpec,
    block_values,
    device_count,
    prepare,
    run_lanes,
)
from jaxpivot.sweeps.result import SweepResult
from jaxpivot.sweeps.store import StoredSweep, create_store, done_count, fill_chunks

__all__ = ["NAMES", "TASK_FIELDS", "UNITS", "SweepResult", "sweep"]


@x64
def sweep(
    params,
    axes,
    fixed=None,
    *,
    theta_d: float | None = None,
    delta: float = 0.05,
    n_devices: int | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_steps: int = 4000,
    store=None,
    chunk_lanes: int | None = None,
    processes: int = 1,
    overwrite: bool = False,
) -> SweepResult | StoredSweep:
    """Rest angles (and success map) over the outer product of ``axes``; see the module doc.

    Args:
        params: the object (:class:`~jaxpivot.pivot.params.ObjectParams`); its fields are the
            defaults for object-field names.
        axes: name -> 1-D array of values (SI units, rad); at least one.
        fixed: name -> scalar for the task inputs not swept (theta0, omega0, d, g_p, alpha).
        theta_d: wanted angle (rad) for a success map; delta: tolerance (rad).
        n_devices: how many local JAX devices to shard over (default all).
        store: a folder: stream the result into a Zarr store there (resumed if it holds the
            same sweep, unless ``overwrite``) and return a StoredSweep instead.
        chunk_lanes: swings per chunk of the store (default 65536): the memory bound.
        processes: with ``store``, fill it with this many local ``jax.distributed`` processes.

    Raises:
        InvalidInputError: unknown names, non-finite values, g_p < 0, bad object fields, a
            store holding another sweep, ``processes`` without ``store``;
            ``NotHeldError`` where a swept or fixed d lies outside 0 <= d < d0 (m).
        DistributedSweepError: a worker process failed (the store keeps its finished chunks).
    """
    spec = prepare(params, axes, fixed, theta_d=theta_d, delta=delta, rtol=rtol, atol=atol,
                   max_steps=max_steps)  # fmt: skip
    n_dev = device_count(n_devices)
    if not (isinstance(processes, int) and processes >= 1):
        raise InvalidInputError(f"processes must be an integer >= 1, got {processes!r}")
    if store is not None:
        return _to_store(spec, store, chunk_lanes, processes, n_devices, overwrite)
    if processes != 1:
        raise InvalidInputError(f"processes={processes!r} needs a store (store=PATH): each "
                                "process writes its own chunks there")  # fmt: skip
    values = block_values(spec, tuple(slice(None) for _ in spec.axes))
    theta_f, regime = run_lanes(values, spec.size, n_dev, spec.options)
    theta_f, regime = theta_f.reshape(spec.shape), regime.reshape(spec.shape)
    success = None if theta_d is None else abs(theta_f - spec.theta_d) <= spec.delta
    meta = dict(spec.describe(), n_devices=n_dev)
    return SweepResult(axes=spec.axes, theta_f=theta_f, regime=regime, success=success,
                       metadata=meta)  # fmt: skip


def _to_store(spec: SweepSpec, store, chunk_lanes, processes, n_devices, overwrite):
    """Create or reopen the store, fill its unfinished chunks (here or in N processes)."""
    from pathlib import Path

    chunk, n_chunks = create_store(store, spec, chunk_lanes=chunk_lanes, overwrite=overwrite)
    before = done_count(store)
    if processes == 1:
        computed = fill_chunks(store, n_devices=n_devices)
    else:
        from jaxpivot.sweeps.distributed import launch

        launch(store, processes, n_devices=n_devices)
        computed = done_count(store) - before
    return StoredSweep(Path(store), spec.shape, chunk, n_chunks, done_count(store), computed)
