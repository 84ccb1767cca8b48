"""Which compiled stop kernels a batch of lanes runs in.

The stop (``jaxpivot.pivot.stop``) runs in three kernels of ``KERNEL_LANES`` lanes
(``_stop_model``: the start, the forced phase's loop, the final swing), each compiled once per
table size K and options (together 3-4 CPU s of XLA): every batch, of any size, runs in calls
of them; after the start the host sorts the lanes by where their forced phase starts
(held lanes last) and cuts them into chunks of ``KERNEL_LANES`` (the last one padded with
lanes that are done before the loop). The lanes are independent, so a lane's result does not
depend on the chunk it runs in. So a process compiles the stop model once per table size and
options, whatever its batch sizes (a plan: a few lanes for the refinements, a few hundred to a
few thousand for the grids and Monte Carlo screens), and ``jaxpivot.sweeps.ahead`` compiles
those kernels for every lane bucket at once.

``KERNEL_LANES`` = 256: the chunk the forced phase ran in for the plans' 2048-lane batches
when the chunks were cut inside one compiled program (``_stop_runner.run``, still so for a
caller's transformation), and the chunk of the final swings and the held test; so no
kernel holds a loop over chunks (smaller programs: their compilation is the cold plan's
largest cost).
"""

from __future__ import annotations

import threading

KERNEL_LANES = 256

_LOCK = threading.Lock()
_COMPILED: set[tuple] = set()


def stop_key(lanes: int, table_size: int, opts: dict) -> tuple:
    """What one compilation of the stop's kernels is for: (``KERNEL_LANES``, table size K,
    options); every lane count ``lanes`` of a batch runs in the same kernels."""
    del lanes  # a batch of any size runs in calls of the KERNEL_LANES kernels
    return ("stop", KERNEL_LANES, int(table_size), tuple(sorted(opts.items())))


def compiled(lanes: int, table_size: int, opts: dict) -> None:
    """Record that the kernels a batch of ``lanes`` lanes runs in have been compiled (they
    ran)."""
    with _LOCK:
        _COMPILED.add(stop_key(lanes, table_size, opts))


def is_compiled(table_size: int, opts: dict) -> bool:
    """Whether this process has run the stop's kernels for this table size and options."""
    with _LOCK:
        return stop_key(KERNEL_LANES, table_size, opts) in _COMPILED


def reset() -> None:
    """Forget the record (tests: the state of a fresh process; compiled code stays cached)."""
    with _LOCK:
        _COMPILED.clear()
