"""The common ground of the planner's option records (:mod:`jaxpivot.task.options`).

:class:`OptionRecord` gives a frozen, checked dataclass its JSON-ready form: ``to_dict`` writes
each field in JSON's terms (:func:`jaxpivot.task._values.plain`) under its name, or
``name_unit`` where the field's metadata names a unit (``_unit``: ``h`` -> ``h_m``);
``from_dict`` reads that form back (unknown keys refused, every value checked again by the
record's ``__post_init__``); ``replace`` makes a checked copy. ``_set`` is how a record's
``__post_init__`` stores a converted value in its frozen field.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from jaxpivot.task._values import fail, plain

__all__ = ["OptionRecord"]


def _unit(unit: str) -> dict:
    """Field metadata: the unit a field's key carries in ``to_dict`` (``h`` -> ``h_m``)."""
    return {"unit": unit}


def _set(record, name: str, value) -> None:
    """Store ``value`` in ``record``'s frozen field ``name`` (in its ``__post_init__``)."""
    object.__setattr__(record, name, value)


class OptionRecord:
    """What every options record shares: JSON-ready dicts and their reading back, and
    checked copies."""

    def to_dict(self) -> dict[str, Any]:
        """The record as a JSON-ready dict; a field with a unit is keyed ``name_unit``."""
        out = {}
        for f in dataclasses.fields(self):
            unit = f.metadata.get("unit")
            out[f"{f.name}_{unit}" if unit else f.name] = plain(getattr(self, f.name))
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]):
        """The record from :meth:`to_dict`'s form (checked again); unknown keys are refused."""
        if not isinstance(data, Mapping):
            fail(cls.__name__, data, "a mapping (as to_dict writes it)")
        keys = {(f"{f.name}_{f.metadata['unit']}" if "unit" in f.metadata else f.name): f
                for f in dataclasses.fields(cls)}  # fmt: skip
        unknown = sorted(set(data) - set(keys))
        if unknown:
            fail(f"{cls.__name__} keys", unknown, f"among {sorted(keys)}")
        kw = {keys[k].name: cls._read(keys[k].name, v) for k, v in data.items()}
        return cls(**kw)

    @classmethod
    def _read(cls, name: str, value):
        """A field's value from its JSON form (lists back to tuples)."""
        return tuple(value) if isinstance(value, list) else value

    def replace(self, **changes):
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)
