"""The order the split's candidates are solved in full (jaxpivot.task.split_search.by_promise):
a candidate whose braking family was only screened is solved only while its screened estimate
plus SCREEN_MARGIN could beat the best one solved; pruned ones are never solved, and the
choice is the one solving every candidate would make."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import pytest

from jaxpivot.task import split_search as ss
from jaxpivot.task._context import CandidateFailed


@pytest.fixture
def solver(monkeypatch):
    """finish_braking scripted: a prepared candidate's full estimate is its ``full``; the
    solved ones are recorded in order."""
    solved = []

    def finish(ctx, prep, t_start):
        solved.append(prep.name)
        if prep.full is None:
            raise CandidateFailed(f"scripted failure of {prep.name}")
        return [f"segment {prep.name}"], [NS(action=NS(success_probability=prep.full))]

    monkeypatch.setattr(ss, "finish_braking", finish)
    return solved


def _ctx():
    return NS(stages=NS(enter=lambda *a: None), attempts=[])


def _found():
    """A candidate solved already (0.45), a screened one far below it (0.20) and a screened
    one above it (0.50, 0.42 in full)."""
    return [ss.SplitCandidate(0.45, 10, ["segment a"], [NS()]),
            ss.SplitCandidate(0.20, 20, None, None, prepared=NS(name="b", full=0.21)),
            ss.SplitCandidate(0.50, 30, None, None, prepared=NS(name="c", full=0.42))]


def _first(found, reasons=None):
    return next(ss.by_promise(_ctx(), found, [] if reasons is None else reasons))


def test_a_screened_candidate_that_cannot_win_is_never_solved(solver, monkeypatch):
    assert ss.SCREEN_MARGIN == pytest.approx(0.1)
    first = _first(_found())
    assert first.index == 10 and solver == ["c"]  # b (0.20 + 0.1 < 0.45): pruned
    # solving every candidate (no margin can prune) chooses the same one
    monkeypatch.setattr(ss, "SCREEN_MARGIN", math.inf)
    solver.clear()
    assert _first(_found()).index == 10 and sorted(solver) == ["b", "c"]


def test_a_screened_candidate_that_may_win_is_solved_and_chosen(solver):
    # screened 0.40: below the solved 0.45, but within the margin; in full it is 0.47
    found = [ss.SplitCandidate(0.45, 10, ["segment a"], [NS()]),
             ss.SplitCandidate(0.40, 20, None, None, prepared=NS(name="b", full=0.47))]
    first = _first(found)
    assert first.index == 20 and first.success == pytest.approx(0.47)
    assert first.segments == ["segment b"] and first.prepared is None
    assert found[1] is first and solver == ["b"]


def test_when_the_kept_ones_are_refused_the_pruned_ones_are_solved_in_turn(solver):
    # the caller refuses each candidate it gets (its last segment fails): every one comes,
    # likeliest first, the pruned one solved last; a failing solve is skipped with its reason
    found = _found() + [ss.SplitCandidate(0.30, 40, None, None, prepared=NS(name="d", full=None))]
    reasons: list[str] = []
    order = [c.index for c in ss.by_promise(_ctx(), found, reasons)]
    assert order == [10, 30, 20]
    assert solver == ["c", "d", "b"]
    assert reasons == ["P_40: scripted failure of d"]
