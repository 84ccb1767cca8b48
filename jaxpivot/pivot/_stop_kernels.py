"""Which compiled stop kernel a batch of lanes runs in.

The stop kernel (``jaxpivot.pivot.stop``) is compiled for ``KERNEL_LANES`` lanes, once per
table size K and options (5-8 CPU s of XLA): every batch, of any size, runs in calls of that
one kernel, its lanes sorted by their release on the host and cut into chunks of
``KERNEL_LANES`` (the last one padded with invalid lanes, done before the loop). The lanes are
independent, so a lane's result does not depend on the chunk it runs in. So a process compiles
the stop model once per table size and options, whatever its batch sizes (a plan: a few lanes
for the refinements, a few hundred to a few thousand for the grids and Monte Carlo screens),
and ``jaxpivot.sweeps.ahead`` compiles that kernel for every lane bucket at once.

``KERNEL_LANES`` = 256: the chunk the forced phase ran in for the plans' 2048-lane batches
when the chunks were cut inside the compiled program (``_stop_runner.run``), and the chunk of
the final swings and the held test, so that the kernel holds no loop over chunks (a smaller
program: its compilation is the cold plan's largest cost).
"""

from __future__ import annotations

import threading

KERNEL_LANES = 256

_LOCK = threading.Lock()
_COMPILED: set[tuple] = set()


def stop_key(lanes: int, table_size: int, opts: dict) -> tuple:
    """What one compilation of the stop kernel is for: (``KERNEL_LANES``, table size K,
    options); every lane count ``lanes`` of a batch runs in the same kernel."""
    del lanes  # a batch of any size runs in calls of the KERNEL_LANES kernel
    return ("stop", KERNEL_LANES, int(table_size), tuple(sorted(opts.items())))


def compiled(lanes: int, table_size: int, opts: dict) -> None:
    """Record that the kernel a batch of ``lanes`` lanes runs in has been compiled (it ran)."""
    with _LOCK:
        _COMPILED.add(stop_key(lanes, table_size, opts))


def is_compiled(table_size: int, opts: dict) -> bool:
    """Whether this process has run the stop kernel for this table size and options."""
    with _LOCK:
        return stop_key(KERNEL_LANES, table_size, opts) in _COMPILED


def reset() -> None:
    """Forget the record (tests: the state of a fresh process; compiled code stays cached)."""
    with _LOCK:
        _COMPILED.clear()
