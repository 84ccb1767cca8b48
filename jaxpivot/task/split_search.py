"""The split's candidates (Algorithm 2, eq. 12) and the order they are solved in full.

A split candidate is a path point P_i where the arm stops and pivots, in the path's pose or a
turned one (:mod:`jaxpivot.task.pivot_pose`). Under the braking stop model its timing family
is first only screened (the members ranked on cheap release solves,
:func:`jaxpivot.task.braking.prepare_braking`); :func:`by_promise` then solves the candidates
in full (:func:`jaxpivot.task.braking.finish_braking`) likeliest first, and only while a
screened one could still beat the best solved: its estimate plus ``SCREEN_MARGIN`` above it.
Probabilities are success estimates in [0, 1].
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from jaxpivot.task._context import CandidateFailed, PlanningContext
from jaxpivot.task.braking import finish_braking
from jaxpivot.task.records import PivotEvent, Segment

__all__ = ["SCREEN_MARGIN", "SplitCandidate", "by_promise", "mark", "success_estimate"]

# a split candidate whose braking family was only screened is solved in full only while its
# screened estimate plus this margin could beat the best candidate solved in full: the
# screen's 64-draw estimate spreads by ~0.06 at p = 0.5 and runs high (the best of noisy
# candidates; 0.01-0.06 above the full solve on exp1-exp3's chosen members)
SCREEN_MARGIN = 0.1


class SplitCandidate(NamedTuple):
    """A path point P_i where the arm can stop and pivot (eq. 12), timed up to the stop."""

    success: float  # the action's estimated success probability (robust), else its margin
    index: int  # i, the point's index on the path
    segments: list[Segment] | None  # the timed path P_0 -> P_i, ending with the pivot
    pivots: list[PivotEvent] | None  # the pivot at P_i (its q_stop: the pose, turned or not)
    attempt: int = -1  # its PivotPoseAttempt's index in ctx.attempts (-1: the path's pose)
    prepared: Any = None  # a braking pivot only screened (braking.PreparedBraking): success
    # is then the screen's estimate, segments and pivots None until by_promise solves it


def success_estimate(pivot) -> float:
    """The action's estimated success probability (robust), else its margin as a proxy."""
    p = getattr(pivot.action, "success_probability", None)
    if p is not None and np.isfinite(p):
        return float(p)
    m = getattr(pivot.action, "margin", 0.0)
    return float(m) if m is not None and np.isfinite(m) else 0.0


def mark(ctx: PlanningContext, cand: SplitCandidate, status: str, reason: str) -> None:
    """Set the status of a turned candidate's attempt (nothing for the path's own pose)."""
    if cand.attempt >= 0:
        ctx.attempts[cand.attempt] = dataclasses.replace(ctx.attempts[cand.attempt],
                                                         status=status, reason=reason)


def by_promise(ctx: PlanningContext, found: list[SplitCandidate], reasons: list[str]):
    """The candidates solved in full, likeliest first (ties: ``found``'s order): a screened
    one (``prepared``) is solved when its estimate plus ``SCREEN_MARGIN`` is the highest of
    all (a solved one's counts as it is); the rest are never solved (their ``prepared``
    stays). A generator: the caller stops at the first it keeps. ``found`` is updated in
    place with each solved candidate; failures go to ``reasons`` (and the turned pose's
    attempt, whose ``success`` becomes the full solve's estimate)."""
    pool = list(enumerate(found))
    while pool:
        k = max(range(len(pool)), key=lambda j: (
            pool[j][1].success + (SCREEN_MARGIN if pool[j][1].prepared is not None else 0.0),
            -pool[j][0]))  # fmt: skip
        pos, cand = pool.pop(k)
        if cand.prepared is None:
            yield cand
            continue
        ctx.stages.enter(f"split candidate P_{cand.index}, the release in full")
        try:
            segs, pivs = finish_braking(ctx, cand.prepared, 0.0)
        except CandidateFailed as e:
            reasons.append(f"P_{cand.index}: {e}")
            mark(ctx, cand, "failed", str(e))
            continue
        cand = cand._replace(success=success_estimate(pivs[0]), segments=segs, pivots=pivs,
                             prepared=None)  # fmt: skip
        found[pos] = cand
        if cand.attempt >= 0:
            ctx.attempts[cand.attempt] = dataclasses.replace(ctx.attempts[cand.attempt],
                                                             success=cand.success)  # fmt: skip
        pool.append((pos, cand))
