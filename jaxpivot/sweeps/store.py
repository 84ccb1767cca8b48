"""Out-of-core sweeps: a sweep streamed chunk by chunk into a Zarr store, and resumed.

Layout of a store (a Zarr v3 group on disk, readable by ``zarr.open_group`` or xarray):

- arrays ``theta_f`` (float64, rad, NaN where not computed or not held), ``regime`` (int32,
  :class:`jaxpivot.pivot.dynamics.Regime`, -1 where not computed) and, with ``theta_d``,
  ``success`` (bool); each of the grid's shape, with ``dimension_names`` the axis names and
  a ``units`` attribute;
- one coordinate array ``axis_<name>`` (float64, SI) per axis, with its ``units``;
- ``done`` (bool, one element per chunk): set after a chunk's three arrays are written, so a
  chunk is either marked done with its values complete or recomputed on resume;
- the group attribute ``jaxpivot_sweep``: the sweep's description (names, shape, fixed
  values, theta_d, delta, units, object, integrator options, regime codes), the format tag
  and the chunk shape. Nothing in it depends on how the sweep was run (devices, processes),
  so the same sweep gives the same bytes however it is run or interrupted.

Chunks are blocks ``(1, ..., 1, c_k, n_{k+1}, ..., n_last)`` of the grid holding at most
``chunk_lanes`` swings; chunk ``j`` (C order over the chunk grid) is the unit of work, of
memory and of resume. Memory stays bounded by one chunk, whatever the sweep's size.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot._x64 import x64
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.progress import progress
from jaxpivot.sweeps._lanes import (
    UNITS,
    SweepSpec,
    block_values,
    device_count,
    prepare,
    run_lanes,
)
from jaxpivot.sweeps.result import SweepResult

__all__ = ["DEFAULT_CHUNK_LANES", "StoredSweep", "chunk_blocks", "chunk_shape_for",
           "create_store", "fill_chunks", "open_spec"]  # fmt: skip

FORMAT = "jaxpivot-sweep/1"
DEFAULT_CHUNK_LANES = 1 << 16  # swings per chunk: about 10 MB of working memory
_ATTR = "jaxpivot_sweep"


@dataclasses.dataclass(frozen=True)
class StoredSweep:
    """A sweep in a store (what ``sweep(..., store=PATH)`` returns).

    Attributes:
        path: the store's folder.
        shape: the grid's shape; chunk_shape: the shape of one chunk.
        n_chunks: chunks in all; n_done: chunks finished now (all of them after a full run).
        computed: chunks this call computed (0 when the store was already complete).
    """

    path: Path
    shape: tuple[int, ...]
    chunk_shape: tuple[int, ...]
    n_chunks: int
    n_done: int
    computed: int

    @property
    def complete(self) -> bool:
        return self.n_done == self.n_chunks

    def open(self):
        """The store as a read-only ``zarr.Group``."""
        import zarr

        return zarr.open_group(str(self.path), mode="r")

    def fractions(self) -> tuple[float, float | None]:
        """(fraction of swings that came to rest, success fraction or None), read chunk by
        chunk (memory bounded by one chunk)."""
        group = self.open()
        has_success = "success" in group
        rest = hit = 0
        for block in chunk_blocks(self.shape, self.chunk_shape):
            rest += int(np.count_nonzero(np.isfinite(group["theta_f"][block])))
            if has_success:
                hit += int(np.count_nonzero(group["success"][block]))
        n = math.prod(self.shape)
        return rest / n, (hit / n if has_success else None)

    def load(self) -> SweepResult:
        """The whole sweep in memory (only for sweeps that fit in it)."""
        group = self.open()
        meta = dict(group.attrs[_ATTR])
        axes = {k: np.asarray(group[f"axis_{k}"][:]) for k in meta["axes"]}
        success = group["success"][...] if "success" in group else None
        return SweepResult(axes=axes, theta_f=group["theta_f"][...], regime=group["regime"][...],
                           success=success, metadata=meta)  # fmt: skip


def chunk_shape_for(shape: tuple[int, ...], chunk_lanes: int) -> tuple[int, ...]:
    """The chunk shape ``(1, ..., 1, c_k, n_{k+1}, ..., n_last)`` of at most ``chunk_lanes``
    swings: whole trailing axes, as many of them as fit, and a slab of the next one."""
    if int(chunk_lanes) < 1:
        raise InvalidInputError(f"chunk_lanes must be >= 1, got {chunk_lanes!r}")
    chunk = [1] * len(shape)
    room = int(chunk_lanes)
    for k in range(len(shape) - 1, -1, -1):
        if shape[k] <= room:
            chunk[k] = shape[k]
            room //= shape[k]
        else:
            chunk[k] = max(room, 1)
            break
    return tuple(chunk)


def chunk_blocks(shape, chunk_shape) -> list[tuple[slice, ...]]:
    """The blocks of the chunk grid in C order: one slice per axis for each chunk."""
    counts = [math.ceil(n / c) for n, c in zip(shape, chunk_shape, strict=True)]
    return [tuple(slice(i * c, min((i + 1) * c, n)) for i, c, n in
                  zip(idx, chunk_shape, shape, strict=True))
            for idx in np.ndindex(*counts)]  # fmt: skip


def _description(spec: SweepSpec, chunk: tuple[int, ...]) -> dict[str, Any]:
    # a JSON round trip, so that a description read back from the store compares equal
    return json.loads(json.dumps(dict(spec.describe(), format=FORMAT, chunk_shape=list(chunk))))


def _same_axes(group, spec: SweepSpec) -> bool:
    return all(f"axis_{k}" in group and np.array_equal(group[f"axis_{k}"][:], v)
               for k, v in spec.axes.items())  # fmt: skip


def _new_store(path: Path, spec: SweepSpec, chunk: tuple[int, ...], n_chunks: int):
    import zarr
    from zarr.codecs import ZstdCodec

    group = zarr.open_group(str(path), mode="w")
    codec = ZstdCodec(level=1)  # pinned: the chunks' bytes must not follow zarr's default
    dims = tuple(spec.axes)
    arrays = [("theta_f", "float64", np.nan, "rad"), ("regime", "int32", -1, "Regime code")]
    if spec.theta_d is not None:
        arrays.append(("success", "bool", False, "|theta_f - theta_d| <= delta"))
    for name, dtype, fill, unit in arrays:
        group.create_array(name, shape=spec.shape, chunks=chunk, dtype=dtype, fill_value=fill,
                           compressors=codec, dimension_names=dims,
                           attributes={"units": unit})  # fmt: skip
    for k, v in spec.axes.items():
        a = group.create_array(f"axis_{k}", shape=v.shape, dtype="float64", compressors=codec,
                               dimension_names=(k,), attributes={"units": UNITS[k]})  # fmt: skip
        a[:] = v
    group.create_array("done", shape=(n_chunks,), chunks=(1,), dtype="bool", fill_value=False,
                       compressors=None)  # fmt: skip
    group.attrs[_ATTR] = _description(spec, chunk)  # written last: marks the store as made
    return group


def _differences(path: Path, spec: SweepSpec, chunk) -> list[str] | None:
    """What differs between the sweep stored at ``path`` and ``spec`` ([] : nothing), or None
    when the folder is not a jaxpivot sweep store."""
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r")
        old = dict(group.attrs.get(_ATTR, {}))
    except (FileNotFoundError, ValueError, KeyError, zarr.errors.GroupNotFoundError):
        return None
    if not old:
        return None
    new = _description(spec, chunk)
    diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    return diff if diff or _same_axes(group, spec) else ["axis values"]


def create_store(path, spec: SweepSpec, *, chunk_lanes: int | None = None,
                 overwrite: bool = False) -> tuple[tuple[int, ...], int]:  # fmt: skip
    """Make the store for ``spec`` at ``path``, or reopen it to resume the same sweep.

    Returns (chunk shape, number of chunks). An existing store is kept when it holds the same
    sweep (same description, axis values and chunk shape) and ``overwrite`` is false; a store
    of a different sweep is refused with the difference named, or with ``overwrite`` replaced.
    A non-empty folder that is not a sweep store is always refused (nothing of it is deleted).
    Leftover ``*.partial`` files of a write that was killed are removed (call it before any
    worker starts, never while one runs).
    """
    path = Path(path)
    chunk = chunk_shape_for(spec.shape, DEFAULT_CHUNK_LANES if chunk_lanes is None else chunk_lanes)
    n_chunks = len(chunk_blocks(spec.shape, chunk))
    if path.exists() and not path.is_dir():
        raise InvalidInputError(f"store {str(path)!r} is a file, not a folder")
    if path.exists() and any(path.iterdir()):
        diff = _differences(path, spec, chunk)
        if diff is None:
            raise InvalidInputError(f"{str(path)!r} exists and is not a jaxpivot sweep store; "
                                    "give a new or empty folder")  # fmt: skip
        if diff and not overwrite:
            raise InvalidInputError(f"store {str(path)!r} holds a different sweep (differs in "
                                    f"{', '.join(diff)}); give a new folder to start anew, or "
                                    "overwrite=True (--overwrite)")  # fmt: skip
        if not overwrite:
            for leftover in path.rglob("*.partial"):
                leftover.unlink(missing_ok=True)
            return chunk, n_chunks
    try:
        _new_store(path, spec, chunk, n_chunks)
    except OSError as exc:
        raise InvalidInputError(f"cannot write the store {str(path)!r}: "
                                f"{exc.strerror or exc}") from exc  # fmt: skip
    return chunk, n_chunks


def open_spec(path) -> tuple[SweepSpec, tuple[int, ...]]:
    """The SweepSpec and chunk shape a store was made for (what a worker or a resume needs)."""
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r")
        meta = dict(group.attrs[_ATTR])
    except (FileNotFoundError, KeyError, zarr.errors.GroupNotFoundError) as exc:
        raise InvalidInputError(f"{str(path)!r} is not a jaxpivot sweep store") from exc
    if meta.get("format") != FORMAT:
        raise InvalidInputError(f"store {str(path)!r} has format {meta.get('format')!r}; "
                                f"this jaxpivot reads {FORMAT!r}")  # fmt: skip
    axes = {k: np.asarray(group[f"axis_{k}"][:]) for k in meta["axes"]}
    opts = meta["options"]
    spec = prepare(ObjectParams(**meta["params"]), axes, meta["fixed"], theta_d=meta["theta_d"],
                   delta=meta["delta"], rtol=opts["rtol"], atol=opts["atol"],
                   max_steps=opts["max_steps"])  # fmt: skip
    return spec, tuple(meta["chunk_shape"])


def done_count(path) -> int:
    """How many chunks of the store at ``path`` are finished."""
    import zarr

    return int(np.count_nonzero(zarr.open_group(str(path), mode="r")["done"][:]))


@x64
def fill_chunks(path, *, part: int = 0, parts: int = 1, n_devices: int | None = None,
                show_progress: bool = True) -> int:  # fmt: skip
    """Compute and write the unfinished chunks ``j`` with ``j % parts == part``; returns how
    many were computed. Each chunk: its lanes (at most the chunk's size in memory), swung on
    the local devices, written to theta_f, regime (and success), then marked done.
    Different parts write different chunks, so processes may fill one store together."""
    import zarr

    spec, chunk = open_spec(path)
    group = zarr.open_group(str(path), mode="r+")
    arrays = [group["theta_f"], group["regime"]] + ([group["success"]] if "success" in group
                                                    else [])  # fmt: skip
    done = group["done"]
    blocks = chunk_blocks(spec.shape, chunk)
    finished = done[:]
    todo = [j for j in range(part, len(blocks), parts) if not finished[j]]
    n_dev, lanes = device_count(n_devices), math.prod(chunk)
    with progress(len(todo), f"sweep -> {Path(path).name}",
                  enabled=None if show_progress else False) as bar:  # fmt: skip
        for j in todo:
            block = blocks[j]
            values = block_values(spec, block)
            shape = tuple(s.stop - s.start for s in block)
            theta_f, regime = run_lanes(values, math.prod(shape), n_dev, spec.options,
                                        pad_to=lanes)  # fmt: skip
            arrays[0][block] = theta_f.reshape(shape)
            arrays[1][block] = regime.astype(np.int32).reshape(shape)
            if len(arrays) == 3:
                arrays[2][block] = (np.abs(theta_f - spec.theta_d) <= spec.delta).reshape(shape)
            done[j] = True
            bar.update(1, f"chunk {j + 1}/{len(blocks)}")
    return len(todo)
