"""The progress display (jaxpivot.progress on tqdm): drawn on a terminal, silent otherwise."""

from __future__ import annotations

import io
import os
import subprocess
import sys

import pytest

from jaxpivot.progress import progress, progress_enabled


class FakeTTY(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


@pytest.fixture
def no_env(monkeypatch):
    monkeypatch.delenv("JAXPIVOT_PROGRESS", raising=False)


def test_progress_silent_when_not_a_tty(no_env):
    buf = io.StringIO()  # isatty() is False
    assert not progress_enabled(buf)
    assert list(progress(range(5), "x", stream=buf)) == [0, 1, 2, 3, 4]
    with progress(3, "y", stream=buf) as bar:
        bar.update(2, "note")
    assert buf.getvalue() == ""
    assert bar.count == 2 and bar.note == "note"  # still counts while silent


def test_progress_draws_when_enabled(monkeypatch):
    buf = io.StringIO()
    with progress(2, "stage", stream=buf, enabled=True) as bar:
        bar.update(2, "done")
    out = buf.getvalue()
    assert "stage" in out and "2/2" in out and out.endswith("\n")
    monkeypatch.setenv("JAXPIVOT_PROGRESS", "1")
    assert progress_enabled(io.StringIO())
    monkeypatch.setenv("JAXPIVOT_PROGRESS", "0")
    assert not progress_enabled(io.StringIO())


def test_progress_draws_on_a_terminal_by_itself(no_env):
    tty = FakeTTY()
    assert progress_enabled(tty)
    with progress(3, "simulate exp2", stream=tty) as bar:
        bar.update(1, "first pivot")
        bar.update(2, "re-pivot")
    out = tty.getvalue()
    assert out.startswith("\r") and out.endswith("\n") and out.count("\n") == 1  # one line
    last = out.rstrip("\n").split("\r")[-1]  # what the terminal shows at the end
    assert last.startswith("simulate exp2") and "3/3" in last and "re-pivot" in last
    assert "100%" in last


def test_progress_iterates_and_counts_on_a_terminal(no_env):
    tty = FakeTTY()
    items = list(progress(iter(["a", "b", "c", "d"]), "walk", stream=tty))  # no len: no total
    assert items == ["a", "b", "c", "d"]
    last = tty.getvalue().rstrip("\n").split("\r")[-1]
    assert last.startswith("walk") and "4it" in last


def test_env_overrides_the_terminal(monkeypatch):
    for off in ("0", "off", "no"):
        monkeypatch.setenv("JAXPIVOT_PROGRESS", off)
        tty = FakeTTY()
        with progress(2, "quiet", stream=tty) as bar:
            bar.update(2)
        assert tty.getvalue() == ""
    monkeypatch.setenv("JAXPIVOT_PROGRESS", "on")
    buf = io.StringIO()
    list(progress(range(2), "forced", stream=buf))
    assert "forced" in buf.getvalue() and "2/2" in buf.getvalue()


def test_progress_without_iterable_cannot_be_iterated():
    with pytest.raises(TypeError, match="update"):
        list(progress(3, "x", enabled=False))


def test_closed_stream_counts_as_no_terminal(no_env):
    buf = io.StringIO()
    buf.close()  # isatty() raises ValueError
    assert not progress_enabled(buf)


def test_silent_progress_does_not_import_tqdm():
    code = (
        "import sys, io\n"
        "from jaxpivot.progress import progress\n"
        "list(progress(range(3), 'x', stream=io.StringIO()))\n"
        "print('tqdm' in sys.modules)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "JAXPIVOT_PROGRESS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True)  # fmt: skip
    assert out.stdout.strip() == "False"


def test_a_new_stage_note_is_drawn_at_once(no_env):
    # a planner stage that starts right after another must show while it runs, not at the next
    # timed refresh (which may come only after the stage is over)
    tty = FakeTTY()
    from jaxpivot.progress import Progress

    with Progress(None, None, "plan exp3", stream=tty, min_interval=3600.0) as bar:
        bar.update(1, "split candidate P_49: timing")
        bar.update(1, "split candidate P_59: action")
        shown = tty.getvalue().split("\r")[-1]
        assert "P_59: action" in shown
        before = tty.getvalue()
        bar.update(1, "split candidate P_59: action")  # same note: no redraw needed
        assert tty.getvalue() == before
