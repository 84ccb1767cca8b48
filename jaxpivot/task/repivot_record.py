"""The record of a planned re-pivot (:mod:`jaxpivot.task.repivot` plans it, and
:mod:`jaxpivot.task.flick` its flicks): its segments, its pivot event and what it chose."""

from __future__ import annotations

import dataclasses

from jaxpivot.task.records import PivotEvent, Segment

__all__ = ["Repivot"]


@dataclasses.dataclass(frozen=True, eq=False)
class Repivot:
    """A planned re-pivot at a stop pose (:mod:`jaxpivot.task.repivot`).

    Attributes:
        theta0: the object angle it was planned for, rad. theta_d: the aim, rad.
        segments: (back-off, return), or at a turned pose (turn, back-off, return, turn
            back; :mod:`jaxpivot.task.repivot_turn`): times from the re-pivot's start (the
            first ``t_start`` is ``finger_delay``, after the grip); shift them onto a plan's
            clock with :meth:`shifted`.
        pivot: the return's :class:`PivotEvent` (``stop`` set: the braking release; its
            ``q_stop`` is the turned pose where there is one).
        length: back-off length, m. rotation: in-plane turn of the line from +-r_perp, rad.
        success_probability: the release's estimate under the planning noise (NaN: none).
        window: (lo, hi), s on the return segment's clock: the release times the release
            solver chose from (from LEAD s before the last speed peak, never before the finger
            delay, to the return's end), which a draw's own release time may use too.
        tried: one line per candidate that failed, with the reason.
        turn: the turned pose's name and angle (rad), None where it runs at the stop pose.
        flick: (joint name, back-off angle in rad) of a flick (:mod:`jaxpivot.task.flick`:
            one joint's swing instead of a line; ``length`` is then 0), else None.
        screened: True where its release was only screened (the release solver's cheap
            budgets, :data:`jaxpivot.task.family_release.SCREEN`): a candidate that could not
            win, never used as planned.
    """

    theta0: float
    theta_d: float
    segments: tuple[Segment, ...]
    pivot: PivotEvent
    length: float
    rotation: float
    success_probability: float
    window: tuple[float, float]
    tried: tuple[str, ...] = ()
    turn: tuple[str, float] | None = None
    flick: tuple[str, float] | None = None
    screened: bool = False

    @property
    def release_index(self) -> int:
        """The index in ``segments`` of the return, whose braking releases the object."""
        return 1 if self.turn is None else 2

    @property
    def forcing(self):
        """The return's forcing table (segment clock of the return)."""
        return self.pivot.stop.forcing


    def shifted(self, t0: float, segment: int) -> tuple[tuple[Segment, ...], PivotEvent]:
        """The segments and the pivot moved ``t0`` s later on a plan's clock, the first being
        segment number ``segment`` of that plan (the return ``segment + release_index``)."""
        segs = tuple(dataclasses.replace(s, t_start=s.t_start + t0) for s in self.segments)
        p = self.pivot
        piv = dataclasses.replace(p, t_stop=p.t_stop + t0,
                                  segment=int(segment) + self.release_index,
                                  t_rest=None if p.t_rest is None else p.t_rest + t0)  # fmt: skip
        return segs, piv
