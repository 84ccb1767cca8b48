"""The shipped scenes planned as shipped (``plan_task(name)``, no options), once per test
session: several test files check the same default plan of exp1, exp2 or exp3, and exp3 alone
takes tens of seconds to plan. A :class:`~jaxpivot.task.records.Plan` is frozen; a test that
needs a changed plan makes a copy (``dataclasses.replace``)."""

from __future__ import annotations

import functools

# the real planner, bound before any test replaces the module's name (use_default_plans)
from jaxpivot.task.algorithm1 import plan_task as _plan_task

SCENES = ("exp1", "exp2", "exp3")


@functools.cache
def default_plan(name: str):
    """``plan_task(name)`` for a shipped scene ``name`` (one of SCENES), planned on first use."""
    if name not in SCENES:
        raise ValueError(f"default_plan: a shipped scene name ({', '.join(SCENES)}), got {name!r}")
    return _plan_task(name)


def use_default_plans(monkeypatch) -> list:
    """Make ``jaxpivot.task.algorithm1.plan_task(scene)`` (as the commands call it, no
    options) return :func:`default_plan` for ``scene``'s name, for a command test whose
    subject is not the planning; returns the list of the scene names it was asked for."""
    import jaxpivot.task.algorithm1 as algorithm1

    asked = []

    def planner(scene, **kwargs):
        assert not kwargs, f"use_default_plans: only the default plan, not {kwargs}"
        asked.append(scene.name)
        return default_plan(scene.name)

    monkeypatch.setattr(algorithm1, "plan_task", planner)
    return asked


@functools.cache
def line_plan(name: str):
    """``plan_task(name)`` without the flick (``ActionOptions.flick_angles=()``): the path's
    own release at its end, one segment on exp1, whose physics (its creep, its servo lag, its
    overshoots at the stop pose) some tests describe; planned on first use."""
    if name not in SCENES:
        raise ValueError(f"line_plan: a shipped scene name ({', '.join(SCENES)}), got {name!r}")
    from jaxpivot.task.options import ActionOptions, PlanOptions

    return _plan_task(name, options=PlanOptions(action=ActionOptions(flick_angles=())))

