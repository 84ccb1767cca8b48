"""The redelivery of a swallowed Ctrl-C (``jaxpivot.cli._interrupt``) ends with its block.

A ``KeyboardInterrupt`` raised in a ``__del__`` is only reported to ``sys.unraisablehook``; the
hook records it and raises it again from a timer a few milliseconds later. On a loaded machine
the timer's thread may not run before the command has already stopped (at its commit) and left
the block: the interrupt must then not land in whatever the caller runs next (an in-process
caller such as the test suite)."""

from __future__ import annotations

import time

import pytest

from jaxpivot.cli import _interrupt


class _Finalised:
    def __del__(self):
        raise KeyboardInterrupt


def test_a_redelivery_still_pending_when_the_block_ends_never_lands(monkeypatch):
    monkeypatch.setattr(_interrupt, "_REDELIVER_S", 0.3)  # the timer's thread "starved"
    with _interrupt.installed():
        _Finalised()  # swallowed by Python, recorded by the hook
        assert _interrupt._STATE["interrupted"]
    try:
        time.sleep(0.8)
    except KeyboardInterrupt:
        pytest.fail("the swallowed interrupt was delivered after its block had ended")


def test_within_the_block_the_swallowed_interrupt_is_still_delivered(monkeypatch):
    monkeypatch.setattr(_interrupt, "_REDELIVER_S", 0.05)
    with pytest.raises(KeyboardInterrupt), _interrupt.installed():
        _Finalised()
        time.sleep(2.0)  # the redelivery interrupts this sleep
