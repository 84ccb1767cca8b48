"""Progress display for long runs (Monte Carlo, sweeps, Q-learning, the planner's stages).

Drawn with ``tqdm`` as one self-overwriting line on stderr, and only when stderr is a terminal:
in CI, under pytest or when the output is piped nothing is written (and tqdm is not even
imported). ``JAXPIVOT_PROGRESS=0`` silences it, ``=1`` forces it on.

Why tqdm rather than rich: the display is a single counter line with a note, which is exactly
what tqdm draws; tqdm is one pure-Python package with no dependencies of its own, writes plain
``\\r`` lines to any stream the caller passes, and leaves the terminal alone otherwise, whereas
rich brings its own console, markup and two more packages for a feature we do not use.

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
from collections.abc import Iterable, Iterator
from typing import IO, Any

__all__ = ["Progress", "progress", "progress_enabled"]

_OFF = ("0", "false", "no", "off")
_ON = ("1", "true", "yes", "on")


def progress_enabled(stream: IO[str] | None = None) -> bool:
    """True when a progress line should be drawn on ``stream`` (default: stderr).

    ``$JAXPIVOT_PROGRESS`` decides when set (0/false/no/off or 1/true/yes/on); otherwise the
    line is drawn only if ``stream.isatty()``.
    """
    env = os.environ.get("JAXPIVOT_PROGRESS", "").strip().lower()
    if env in _OFF:
        return False
    if env in _ON:
        return True
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class Progress:
    """A progress counter over ``total`` steps (None: unknown) labelled ``desc``.

    Iterating over it iterates over the wrapped iterable and counts; :meth:`update` counts by
    hand. ``count`` and ``note`` hold the state whether or not anything is drawn. When
    ``enabled`` (default: :func:`progress_enabled` of ``stream``) a ``tqdm`` bar draws it on
    ``stream``, redrawn at most every ``min_interval`` s; closing ends the line.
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
        self._bar = None

    def _open(self):
        """The tqdm bar, created on first use (only when enabled)."""
        if self._bar is None and self.enabled:
            from tqdm import tqdm

            self._bar = tqdm(
                total=self.total, desc=self.desc, file=self.stream, mininterval=self.min_interval,
                leave=True, dynamic_ncols=True, initial=self.count,
            )  # fmt: skip
        return self._bar

    def update(self, k: int = 1, note: str = "") -> None:
        """Count ``k`` more steps; ``note`` is shown after the counter."""
        self.count += int(k)
        changed = bool(note) and note != self.note
        if note:
            self.note = note
        bar = self._open()
        if bar is not None:
            if changed:  # a new stage is drawn at once, not at the next timed refresh
                bar.set_postfix_str(note, refresh=True)
            bar.update(int(k))

    def __iter__(self) -> Iterator[Any]:
        if self.iterable is None:
            raise TypeError("this Progress wraps no iterable; call update() instead")
        self._open()
        try:
            for item in self.iterable:
                yield item
                self.update(1)
        finally:
            self.close()

    def __enter__(self) -> Progress:
        self._open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Draw the final state and end the line (only if something was drawn)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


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
