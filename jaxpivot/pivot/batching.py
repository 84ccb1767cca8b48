"""The batch-padding rule: how many lanes a batch of ``n`` is padded to, and the padding itself.

Jitted batch functions compile once per input shape. Padding a batch to a few lane counts
("buckets") keeps the number of compilations small; the padded lanes repeat the last real lane
(so they hold valid, finite inputs) and the caller drops them from the results. Every batched
caller of the swing in jaxpivot pads through :func:`padded_length` and :func:`pad_lanes`; the
public ``swing`` / ``rest_angle`` through :func:`to_lanes` (its padding lanes run no step).
"""

from __future__ import annotations

import numpy as np

from jaxpivot.errors import InvalidInputError

__all__ = ["chunked_bucket", "lane_bucket", "pad_lanes", "padded_length", "table_bucket",
           "to_lanes"]

BUCKETS = (256, 2048)  # lane counts of the small buckets; past the last, powers of two


def padded_length(
    n: int, *, minimum: int = 1, multiple: int = 1, power_of_two: bool = False
) -> int:
    """The lane count a batch of ``n`` lanes is padded to (``>= n``).

    Start from ``max(n, minimum)``; with ``power_of_two`` round it up to a power of two; then
    round up to a multiple of ``multiple``. ``n = 0`` gives 0 (nothing to pad).

    Example:
        >>> padded_length(9, minimum=8, power_of_two=True), padded_length(7, multiple=5)
        (16, 10)
    """
    n, minimum, multiple = int(n), int(minimum), int(multiple)
    if n < 0 or minimum < 1 or multiple < 1:
        raise InvalidInputError(
            f"need n >= 0, minimum >= 1, multiple >= 1; got {n}, {minimum}, {multiple}"
        )
    if n == 0:
        return 0
    size = max(n, minimum)
    if power_of_two:
        size = 1 << (size - 1).bit_length()
    return -(-size // multiple) * multiple


def lane_bucket(n: int) -> int:
    """The lane count of the bucket a batch of ``n`` lanes runs in: the least of ``BUCKETS``
    (256, 2048) that holds it, past them the next power of two (``n = 0`` gives 0).

    Few, widely spaced sizes: every kernel compiles once per bucket, and a plan's calls of
    the stop model (a refinement of a few candidates, a grid of a few hundred releases, a
    Monte Carlo of a couple of thousand) fall into two of them.

    Example:
        >>> lane_bucket(8), lane_bucket(320), lane_bucket(2049)
        (256, 2048, 4096)
    """
    n = int(n)
    if n < 0:
        raise InvalidInputError(f"need n >= 0 lanes, got {n}")
    if n == 0:
        return 0
    for size in BUCKETS:
        if n <= size:
            return size
    return padded_length(n, power_of_two=True)


TABLE_MIN = 1024  # samples of the smallest forcing-table bucket


def table_bucket(n: int) -> int:
    """The forcing-table size for ``n`` samples: the least ``TABLE_MIN`` * 4^k (1024, 4096,
    ...) that holds them. Every table size is a compilation of the stop model; a plan's
    tables (0.1-1 s of braking at 1 ms, front-padded with the rest state) fit the first.

    Example:
        >>> table_bucket(300), table_bucket(1025)
        (1024, 4096)
    """
    size = TABLE_MIN
    while size < int(n):
        size *= 4
    return size


def pad_lanes(x, length: int) -> np.ndarray:
    """``x`` (n, ...) with its last lane repeated along axis 0 up to ``length`` lanes."""
    x = np.asarray(x)
    pad = int(length) - x.shape[0]
    if pad < 0:
        raise InvalidInputError(f"cannot pad {x.shape[0]} lanes down to {length}")
    if pad == 0:
        return x
    return np.concatenate([x, np.repeat(x[-1:], pad, axis=0)], axis=0)


def chunked_bucket(n: int, chunk: int) -> int:
    """The lane count for ``n`` lanes of a kernel that runs a batch of more than two chunks
    of ``chunk`` lanes chunk by chunk (the public swing): up to ``2 chunk`` the next power of
    two, at least ``BUCKETS[0]``; past it a whole number of chunks (the padding then fills
    part of one chunk, as the kernel's own would). Finer than :func:`lane_bucket`: a warm
    call of 1000 lanes padded to 2048 took 2x the time of 1000 (benchmarks/rollout.py).

    Example:
        >>> chunked_bucket(3, 2048), chunked_bucket(1000, 2048), chunked_bucket(10_000, 2048)
        (256, 1024, 10240)
    """
    if n <= 2 * chunk:
        return padded_length(n, minimum=BUCKETS[0], power_of_two=True)
    return padded_length(n, multiple=chunk)


def to_lanes(values, shape, *, chunk: int, dead: int = 0,
             full: int = 1) -> tuple[list[np.ndarray], int]:  # fmt: skip
    """``values`` (numpy arrays that broadcast to ``shape``) as one batch of lanes in a bucket:
    returns (the values, the bucket's lane count).

    A batch of one (``shape`` of size 1) becomes 0-d values: every single case shares one
    program. Otherwise the first ``full`` values (``dead`` among them) and every value of more
    than one element are broadcast to ``shape``, flattened and padded to
    ``chunked_bucket(n, chunk)`` lanes (their last lane repeated), ``values[dead]`` with NaN
    instead: a lane with a NaN input runs no step, so the padding costs a few iterations of the
    batch's first loop, not a swing per padded lane.
    The other values of one element become 0-d numpy arrays (they broadcast); a batch of
    none is returned as given.
    The caller keeps the first ``n = prod(shape)`` lanes of each result and reshapes them to
    ``shape``.

    Example:
        >>> vals, lanes = to_lanes([np.zeros(3), np.float64(2.0)], (3,), chunk=2048)
        >>> lanes, vals[0].shape, vals[1].shape, bool(np.isnan(vals[0][-1]))
        (256, (256,), (), True)
    """
    if not 0 <= dead < full:
        raise ValueError(f"need 0 <= dead < full, got dead={dead}, full={full}")
    n = int(np.prod(shape, dtype=np.int64))
    if n == 0:
        return list(values), 0
    lanes = 1 if n == 1 else chunked_bucket(n, chunk)
    out = []
    for i, v in enumerate(values):
        v = np.asarray(v)  # a Python float too: one signature, whatever the caller's types
        if v.size == 1 and (i >= full or n == 1):
            out.append(v.reshape(()))
            continue
        flat = np.broadcast_to(v, shape).reshape(-1)
        if i == dead:
            pad = np.full(lanes - n, np.nan, dtype=np.result_type(flat.dtype, np.float64))
            out.append(np.concatenate([flat, pad]))
        else:
            out.append(pad_lanes(flat, lanes))
    return out, lanes
