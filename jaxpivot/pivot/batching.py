"""The batch-padding rule: how many lanes a batch of ``n`` is padded to, and the padding itself.

Jitted batch functions compile once per input shape. Padding a batch to a few lane counts
("buckets") keeps the number of compilations small; the padded lanes repeat the last real lane
(so they hold valid, finite inputs) and the caller drops them from the results. Every batched
caller of the swing in jaxpivot pads through :func:`padded_length` and :func:`pad_lanes`.
"""

from __future__ import annotations

import numpy as np

from jaxpivot.errors import InvalidInputError

__all__ = ["lane_bucket", "pad_lanes", "padded_length", "table_bucket"]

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
