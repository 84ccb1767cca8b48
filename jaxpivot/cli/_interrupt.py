"""Ctrl-C (SIGINT) for the command line: always "interrupted", exit 130, nothing written.

Python turns SIGINT into a ``KeyboardInterrupt`` raised wherever the main thread happens to be.
Two places lose it: a garbage-collector callback or ``__del__`` (JAX's ``_xla_gc_callback``
runs often during its import and the first compilations; an exception there is only printed,
"Exception ignored in ..."), and a library's ``except BaseException`` that does not re-raise.
The command would then go on and write its output. This module closes both holes:

* :func:`installed` puts in a SIGINT handler that records the interrupt (a flag) before
  raising ``KeyboardInterrupt``, and a ``sys.unraisablehook`` that, for a swallowed
  ``KeyboardInterrupt``, delivers the interrupt again a few milliseconds later, once the
  hook has returned (``_thread.interrupt_main`` from a timer thread), instead of printing it.
* :func:`commit` is the point of no return of a command that writes files: it raises
  ``KeyboardInterrupt`` if an interrupt was ever recorded (a backstop for a lost one), then
  ignores SIGINT from there on, so that the files it is about to put in place (a rename) are
  either all there with exit 0 or not there with exit 130; a Ctrl-C after that is too late
  and is ignored, the command finishes.
* :func:`ignore` is the end of a process: a Ctrl-C while the interpreter shuts down (JAX's
  exit handlers, joining threads) printed a traceback; after ``ignore`` it cannot.
* :func:`abandon` ends an interrupted process at once. A normal exit waits for every
  non-daemon thread: the kernels compiled ahead (``jaxpivot.kernels.pending``, seconds each
  on a cold cache) and the stop's call pool. An interrupted command wants none of their
  results, and a thread that never ends (one waiting on an import lock that the interrupt
  left taken) would hang the exit.
"""

from __future__ import annotations

import _thread
import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from typing import NoReturn

INTERRUPTED = 130
"""The exit status of an interrupted command (128 + SIGINT, as a shell reports it)."""

_STATE = {"interrupted": False}
_PENDING: list[threading.Timer] = []  # redeliveries not yet fired (cancelled when a block ends)
_REDELIVER_S = 0.005  # s: when a swallowed interrupt is raised again (the hook has returned)


def _on_sigint(signum, frame) -> None:
    _STATE["interrupted"] = True
    raise KeyboardInterrupt


def check() -> None:
    """Raise ``KeyboardInterrupt`` if an interrupt was recorded (one that was swallowed)."""
    if _STATE["interrupted"]:
        raise KeyboardInterrupt


def commit() -> None:
    """The point of no return: raise ``KeyboardInterrupt`` for any interrupt so far, then
    ignore SIGINT for the rest of the command (its outputs are about to be put in place)."""
    check()
    ignore()  # a SIGINT from here on finds SIG_IGN, even one whose handler is still pending


def ignore() -> None:
    """Ignore SIGINT from now on (the command is over; the process is exiting)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def abandon(code: int) -> NoReturn:
    """End the process now with exit status ``code``: stdout and stderr flushed, then
    ``os._exit``, without joining the background threads or running the exit handlers
    (see the module docstring). The caller has removed its partial outputs already."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken stream: nothing more to say
            pass
    os._exit(code)


def _unraisable(previous):
    def hook(unraisable) -> None:
        if isinstance(unraisable.exc_value, KeyboardInterrupt) or (
                unraisable.exc_type is not None
                and issubclass(unraisable.exc_type, KeyboardInterrupt)):  # fmt: skip
            _STATE["interrupted"] = True
            # delivered again from another thread, a moment later: raised here, inside the
            # hook, it would be "ignored" once more
            timer = threading.Timer(_REDELIVER_S, _thread.interrupt_main, (signal.SIGINT,))
            timer.daemon = True  # an exit does not wait for it
            _PENDING.append(timer)
            timer.start()
            return
        previous(unraisable)

    return hook


@contextlib.contextmanager
def installed(*, restore: bool = True) -> Iterator[None]:
    """Within the block, SIGINT is recorded and never lost (see the module docstring).

    ``restore``: put the previous SIGINT handler back after the block (an in-process caller of
    ``jaxpivot.cli.main``); False for the ``jaxpivot`` program, which ends the block with
    :func:`ignore` and exits. Outside the main thread it does nothing (signal handlers
    belong to the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old_handler, old_hook = signal.getsignal(signal.SIGINT), sys.unraisablehook
    _STATE["interrupted"] = False
    signal.signal(signal.SIGINT, _on_sigint)
    sys.unraisablehook = _unraisable(old_hook)
    try:
        yield
    finally:
        # a redelivery still pending (its thread starved on a loaded machine) must not land
        # after the block, in whatever the caller runs next
        while _PENDING:
            _PENDING.pop().cancel()
        sys.unraisablehook = old_hook
        if restore:
            signal.signal(signal.SIGINT, old_handler if old_handler is not None
                          else signal.default_int_handler)  # fmt: skip
        _STATE["interrupted"] = False
