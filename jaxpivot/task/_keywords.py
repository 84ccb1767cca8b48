"""``plan_task``'s keywords of before the option records, mapped onto them.

:func:`options_from_keywords` turns ``plan_task(..., strategy_order="paper", n_grid=200,
action_options={...}, timing_options={...})`` into the :class:`~jaxpivot.task.options.PlanOptions`
they mean. A keyword left out (None) keeps the record's value: the default, or the value of the
``options`` given. A keyword given beside ``options`` must agree with it; otherwise
InvalidInputError names both. The ``action_options`` and ``timing_options`` dicts go to the
records' typed fields where they name one and to their ``extra`` passthrough otherwise.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxpivot.errors import InvalidInputError
from jaxpivot.task.options import ActionOptions, PlanOptions, StrategyOptions, TimingOptions

# plan_task's keywords and the record each belongs to (same names as the records' fields)
STRATEGY_KEYWORDS = tuple(f.name for f in dataclasses.fields(StrategyOptions))
ACTION_KEYWORDS = ("method", "finger_distances", "undershoot")
TIMING_KEYWORDS = ("n_grid",)
PLAN_KEYWORDS = ("stop_model", "compile_ahead")


def options_from_keywords(options: PlanOptions | None = None, *, action_options=None,
                          timing_options=None, **keywords) -> PlanOptions:  # fmt: skip
    """The :class:`PlanOptions` of ``options`` (default ``PlanOptions()``) with the old
    keywords applied (each None: left out). Raises InvalidInputError for a keyword plan_task
    does not take, a bad value (naming the record's field) or, with ``options``, a keyword
    that disagrees with it."""
    if options is not None and not isinstance(options, PlanOptions):
        raise InvalidInputError(f"options must be a PlanOptions (or None), got {options!r}")
    known = STRATEGY_KEYWORDS + ACTION_KEYWORDS + TIMING_KEYWORDS + PLAN_KEYWORDS
    unknown = sorted(set(keywords) - set(known))
    if unknown:
        raise InvalidInputError(f"plan_task takes no option {unknown[0]!r}; the options are "
                                f"{sorted(known)}")  # fmt: skip
    given = {k: v for k, v in keywords.items() if v is not None}
    base, check = options or PlanOptions(), options is not None
    act_typed, act_extra = _split(action_options, ActionOptions, "action_options")
    tim_typed, tim_extra = _split(_torques(timing_options), TimingOptions, "timing_options")
    act_typed.update({k: given[k] for k in ACTION_KEYWORDS if k in given})
    tim_typed.update({k: given[k] for k in TIMING_KEYWORDS if k in given})
    parts = {
        "strategy": _merge(base.strategy, {k: given[k] for k in STRATEGY_KEYWORDS if k in given},
                           {}, check, "strategy"),
        "action": _merge(base.action, act_typed, act_extra, check, "action"),
        "timing": _merge(base.timing, tim_typed, tim_extra, check, "timing"),
    }
    top = {k: given[k] for k in PLAN_KEYWORDS if k in given}
    merged = dataclasses.replace(base, **parts, **top)
    if check:
        _agree(base, merged, top, "")
    return merged


def _torques(timing_options) -> Mapping[str, Any] | None:
    """The old ``timing_options`` with its ``torque_limits`` in the record's terms: None (off)
    as ``torque_reserve`` None, ``"urdf"`` as the whole effort limits (reserve 1)."""
    if not isinstance(timing_options, Mapping) or "torque_limits" not in timing_options:
        return timing_options
    out = dict(timing_options)
    tau = out.pop("torque_limits")
    if tau is None:
        out["torque_reserve"] = None
    elif isinstance(tau, str) and tau == "urdf":
        out["torque_reserve"] = 1.0
    else:
        out["torque_limits"] = tau
    return out


def _split(given, kind, name: str) -> tuple[dict, dict]:
    """An old options dict as (the record's typed fields, the rest for ``extra``)."""
    if given is None:
        return {}, {}
    if not isinstance(given, Mapping):
        raise InvalidInputError(f"{name} must be a dict of keywords, got {given!r}")
    typed = {f.name for f in dataclasses.fields(kind)} - {"extra"}
    return ({k: v for k, v in given.items() if k in typed},
            {k: v for k, v in given.items() if k not in typed})  # fmt: skip


def _merge(record, changes: dict, extra: dict, check: bool, where: str):
    """``record`` with ``changes`` (fields) and ``extra`` (passthrough keywords) applied,
    checked again; with ``check`` every change must agree with ``record``."""
    if extra:
        changes = {**changes, "extra": {**record.extra, **extra}}
    if not changes:
        return record
    new = dataclasses.replace(record, **changes)
    if check:
        _agree(record, new, changes, f"{where}.")
        for k, v in extra.items():
            if k in record.extra and not _same(record.extra[k], v):
                raise InvalidInputError(f"plan_task: {k}={v!r} disagrees with "
                                        f"options.{where}.extra[{k!r}]="
                                        f"{record.extra[k]!r}; give it in one place")
    return new


def _agree(old, new, changes: dict, where: str) -> None:
    """Raise InvalidInputError where a changed field of ``new`` differs from ``old``."""
    for k in changes:
        if k != "extra" and not _same(getattr(old, k), getattr(new, k)):
            raise InvalidInputError(f"plan_task: {k}={changes[k]!r} disagrees with "
                                    f"options.{where}{k}={getattr(old, k)!r}; give it in one "
                                    "place")  # fmt: skip


def _same(a, b) -> bool:
    """Whether two option values are equal (arrays element-wise, same shape)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.shape(a) == np.shape(b) and np.array_equal(a, b))
    try:
        return bool(a == b)
    except (TypeError, ValueError):
        return a is b
