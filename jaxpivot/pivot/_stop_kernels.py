"""Which compiled stop kernel a batch of lanes runs in.

The stop kernel (``jaxpivot.pivot.stop``) compiles once per lane bucket (256, 2048, then powers
of two; ``batching.lane_bucket``) and table size, 2-3 s of XLA each. A cold plan calls it with
two buckets: a few hundred to a couple of thousand lanes (grid, Monte Carlo) and a few lanes
(the refinements), and the continuous release's grid 3072 (a third, 4096). Until the process
has made ``WARM_AFTER`` calls outside the compiled buckets, such a batch runs in a kernel that
is already compiled (or being compiled ahead, ``sweeps.ahead``) with the same table size and
options: a small batch in a larger kernel (its extra lanes are padding, done before the loop),
a large one in several calls of the largest. The lanes are independent, so the results are
those of its own bucket; only the run time differs (a few ms). After that the process is
evidently planning repeatedly, and batches get their own bucket (compiled at that call), which
is faster warm. So a one-shot script compiles the stop model once.
"""

from __future__ import annotations

import threading

from jaxpivot.kernels import pending as _pending
from jaxpivot.pivot.batching import lane_bucket

# Small calls served by a larger compiled kernel before their own bucket compiles: more than a
# plan makes (with the release-speed family of issue 28: exp1 32, exp2 30, exp3's split plan
# 102), so a one-shot plan compiles the stop model once. A borrowed call costs ~5 ms more (8
# lanes: 10.3 ms in the 2048-lane kernel, 5.0 ms in their own), 128 of them ~0.6 s over a
# process's life, a fifth of the compilations avoided.
WARM_AFTER = 128

_LOCK = threading.Lock()
_COMPILED: set[tuple] = set()
_BORROWED = [0]


def stop_key(lanes: int, table_size: int, opts: dict) -> tuple:
    """What one compilation of the stop kernel is for: (lane bucket, table size K, options)."""
    return ("stop", int(lanes), int(table_size), tuple(sorted(opts.items())))


def choose_lanes(n: int, table_size: int, opts: dict) -> int:
    """The lane count of the kernel a batch of ``n`` lanes runs in (see the module docstring):
    its own bucket, or while the process is cold the smallest compiled kernel (of this table
    size and options) that holds it, else the largest compiled one (the batch then runs in
    several calls of it)."""
    size = lane_bucket(n)
    key = stop_key(size, table_size, opts)
    with _LOCK:
        known = _COMPILED | set(_pending.keys())
        if key in known or _BORROWED[0] >= WARM_AFTER:
            return size
        lanes = sorted(k[1] for k in known if k[0] == "stop" and k[2:] == key[2:])
        if not lanes:
            return size
        _BORROWED[0] += 1
        return next((m for m in lanes if m >= size), lanes[-1])


def compiled(lanes: int, table_size: int, opts: dict) -> None:
    """Record that the kernel of ``lanes`` lanes has been compiled (it ran)."""
    with _LOCK:
        _COMPILED.add(stop_key(lanes, table_size, opts))


def reset() -> None:
    """Forget the record (tests: the state of a fresh process; compiled code stays cached)."""
    with _LOCK:
        _COMPILED.clear()
        _BORROWED[0] = 0
