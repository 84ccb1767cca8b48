"""A kernel's independent calls run on a pool of host threads, one call per core.

A compiled kernel of a few hundred lanes runs on one core: XLA's CPU client executes the calls
one thread issues one after the other, even when dispatched asynchronously, and does not split
so small a program over its own threads. The stop's chunks (``jaxpivot.pivot.stop``) are
independent, so :func:`map_calls` issues them from several threads at once; each call's
results are those of the same call made alone (the same executable on the same inputs), so a
batch's results do not depend on the thread count.

Threads: ``JAXPIVOT_THREADS`` (a whole number >= 1; 1 = every call in the caller's thread),
else the cores this process may use, at most ``MAX_THREADS``. The pool is made on first use
and again in a forked child (a fork copies no threads). JAX's thread-local settings (64-bit
types) are the caller's in every worker. :func:`thread_count` is also what the arm side's
batched dynamics use (``jaxpivot.timing.torque``); this module imports JAX only in
:func:`map_calls`, so the numpy arm side stays free of it.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

from jaxpivot.errors import InvalidInputError

T = TypeVar("T")
R = TypeVar("R")

MAX_THREADS = 8  # more threads than this gain nothing on the stop's 256-lane calls
_LOCK = threading.Lock()
_POOL: tuple[int, int, ThreadPoolExecutor] | None = None  # (pid, workers, pool)


def thread_count() -> int:
    """Threads :func:`map_calls` uses: ``JAXPIVOT_THREADS`` if set, else the usable cores
    (at most ``MAX_THREADS``). Raises InvalidInputError for a setting that is not a whole
    number >= 1."""
    text = os.environ.get("JAXPIVOT_THREADS", "").strip()
    if text:
        try:
            n = int(text)
        except ValueError:
            n = 0
        if n < 1:
            raise InvalidInputError(
                f"JAXPIVOT_THREADS must be a whole number >= 1 (1: no worker threads), "
                f"got {text!r}")  # fmt: skip
        return n
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, MAX_THREADS))


def _pool(workers: int) -> ThreadPoolExecutor:
    """This process's pool of ``workers`` threads: one pool, made again after a fork (the
    child has none of its threads) or when the thread count changes (the old one is shut
    down: its idle threads end)."""
    global _POOL
    with _LOCK:
        if _POOL is None or _POOL[0] != os.getpid() or _POOL[1] != workers:
            if _POOL is not None and _POOL[0] == os.getpid():
                _POOL[2].shutdown(wait=False)
            pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="jaxpivot-calls")
            _POOL = (os.getpid(), workers, pool)
        return _POOL[2]


def map_calls(fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
    """``[fn(x) for x in items]``, the calls spread over :func:`thread_count` threads; each
    result is ready (``jax.block_until_ready``) when returned. With one thread or one item,
    everything runs in the caller's thread. An error of a call is raised here; on an error or
    an interrupt in the caller the calls not yet started are cancelled."""
    items = list(items)
    workers = thread_count()
    if workers <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    import jax

    x64 = bool(jax.config.read("jax_enable_x64"))  # the caller's thread-local setting

    def run(x: T) -> R:
        with jax.enable_x64(x64):
            return jax.block_until_ready(fn(x))

    pool = _pool(workers)
    futures: Sequence[Future] = [pool.submit(run, x) for x in items]
    try:
        return [f.result() for f in futures]
    except BaseException:
        for f in futures:
            f.cancel()
        raise


def once(make: Callable[..., R]) -> Callable[..., R]:
    """``make`` called the first time only, whichever thread asks first (the others wait for
    it); later calls return that first result."""
    lock = threading.Lock()
    box: list[R] = []

    def get(*args) -> R:
        with lock:
            if not box:
                box.append(make(*args))
        return box[0]

    return get
