"""A tiny progress display for long runs (Monte Carlo, sweeps, Q-learning).

It writes one self-overwriting line to stderr, and only when stderr is a terminal: in CI, under
pytest or when the output is piped it prints nothing. ``JAXPIVOT_PROGRESS=0`` silences it,
``=1`` forces it on.

Usage, as an iterator or as a context manager with manual updates::

    for episode in progress(range(2000), "Q-learning"):
        ...

    with progress(3, "simulate exp2") as bar:
        stage_one(); bar.update(1, "first pivot")
        stage_two(); bar.update(1, "re-pivot")
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterable, Iterator
from typing import IO, Any

__all__ = ["Progress", "progress", "progress_enabled"]


def progress_enabled(stream: IO[str] | None = None) -> bool:
    """True when a progress line should be drawn on ``stream`` (default: stderr)."""
    env = os.environ.get("JAXPIVOT_PROGRESS", "").strip().lower()
    if env in ("0", "false", "no", "off"):
        return False
    if env in ("1", "true", "yes", "on"):
        return True
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class Progress:
    """A progress counter over ``total`` steps (None: unknown) labelled ``desc``.

    Iterating over it iterates over the wrapped iterable and counts; :meth:`update` counts by
    hand. Drawing is throttled to ``min_interval`` s. Silent unless ``enabled``.
    """

    def __init__(self, iterable: Iterable | None, total: int | None, desc: str, *,
                 stream: IO[str] | None = None, enabled: bool | None = None,
                 min_interval: float = 0.1):  # fmt: skip
        self.iterable = iterable
        self.total = total
        self.desc = desc
        self.count = 0
        self.note = ""
        self.stream = sys.stderr if stream is None else stream
        self.enabled = progress_enabled(self.stream) if enabled is None else bool(enabled)
        self.min_interval = float(min_interval)
        self._t0 = time.perf_counter()
        self._last = -float("inf")
        self._drawn = False

    # -- counting ------------------------------------------------------------------------------
    def update(self, k: int = 1, note: str = "") -> None:
        """Count ``k`` more steps; ``note`` is shown after the counter."""
        self.count += int(k)
        if note:
            self.note = note
        self._draw()

    def __iter__(self) -> Iterator[Any]:
        if self.iterable is None:
            raise TypeError("this Progress wraps no iterable; call update() instead")
        try:
            for item in self.iterable:
                yield item
                self.update(1)
        finally:
            self.close()

    def __enter__(self) -> Progress:
        self._draw(force=True)
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Draw the final state and end the line (only if something was drawn)."""
        if self.enabled and self._drawn:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False

    # -- drawing -------------------------------------------------------------------------------
    def _line(self) -> str:
        elapsed = time.perf_counter() - self._t0
        if self.total:
            frac = min(self.count / self.total, 1.0)
            bar = "#" * int(20 * frac) + "-" * (20 - int(20 * frac))
            head = f"{self.desc}: [{bar}] {self.count}/{self.total}"
        else:
            head = f"{self.desc}: {self.count}"
        note = f" {self.note}" if self.note else ""
        return f"{head} {elapsed:6.1f} s{note}"

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < self.min_interval:
            return
        self._last = now
        self.stream.write("\r" + self._line() + "\x1b[K")
        self.stream.flush()
        self._drawn = True


def progress(iterable_or_total: Iterable | int | None, desc: str = "", *,
             stream: IO[str] | None = None, enabled: bool | None = None) -> Progress:  # fmt: skip
    """A :class:`Progress` over an iterable (its ``len`` is the total if it has one) or over an
    integer number of steps counted with ``update``; silent unless stderr is a terminal."""
    if iterable_or_total is None or isinstance(iterable_or_total, int):
        return Progress(None, iterable_or_total, desc, stream=stream, enabled=enabled)
    try:
        total = len(iterable_or_total)  # type: ignore[arg-type]
    except TypeError:
        total = None
    return Progress(iterable_or_total, total, desc, stream=stream, enabled=enabled)
