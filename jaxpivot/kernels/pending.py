"""Kernels being compiled ahead on a background thread, by the key of what they compile.

A caller about to run a kernel that :mod:`jaxpivot.sweeps.ahead` may be compiling waits for that
compilation (:func:`wait`) instead of starting a second, identical one: JAX's jit cache does not
merge two threads' misses on the same shapes. An error of the background compilation is raised
here, in the caller's thread.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable
from concurrent.futures import Future

_LOCK = threading.Lock()
_JOBS: dict[Hashable, Future] = {}


def submit(key: Hashable, job: Callable[[], object]) -> Future:
    """Run ``job`` on a thread of its own unless ``key`` was submitted before (its future is
    returned then). The thread is not a daemon: the interpreter waits for it at exit."""
    with _LOCK:
        if key in _JOBS:
            return _JOBS[key]
        fut: Future = Future()
        _JOBS[key] = fut

    def work() -> None:
        try:
            fut.set_result(job())
        except BaseException as exc:  # handed to whoever waits (see wait)
            fut.set_exception(exc)

    threading.Thread(target=work, name=f"jaxpivot-ahead-{key}").start()
    return fut


def wait(key: Hashable) -> None:
    """Block until the compilation of ``key`` (if one was submitted) is done; re-raise its
    error. Returns at once for a key never submitted."""
    with _LOCK:
        fut = _JOBS.get(key)
    if fut is not None:
        fut.result()


def keys() -> list:
    """The keys submitted so far (running or done)."""
    with _LOCK:
        return list(_JOBS)


def forget() -> None:
    """Drop the record of finished jobs (tests: a fresh process's state; running jobs stay)."""
    with _LOCK:
        for key in [k for k, f in _JOBS.items() if f.done()]:
            del _JOBS[key]
