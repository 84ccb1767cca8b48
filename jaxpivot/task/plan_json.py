"""Reading a plan folder's ``plan.json`` (written by :func:`jaxpivot.task.output.write_plan`),
checked, without JAX.

The replay (:mod:`jaxpivot.sim._replay_input`), the 3D page (:mod:`jaxpivot.viewer.source`)
and the CLI's ``replay`` and ``view`` read a plan folder through :func:`read_plan_json`, so that
a folder that is not a plan's, a truncated file or a pivot field that is not a number is one
clear :class:`InvalidInputError` (and, from the CLI, one line and exit 2) before JAX, MuJoCo or
any mesh is loaded.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.errors import InvalidInputError

PLAN_JSON = "plan.json"
WRITE_ONE = "`jaxpivot plan SCENE --out DIR`"

PIVOT_NUMBERS = {"theta0": "rad", "theta_d": "rad", "theta_f": "rad", "d": "m",
                 "omega0": "rad/s", "g_p": "m/s^2", "alpha": "rad", "phi": "rad"}  # fmt: skip
"""The pivot fields the replay and the page read as numbers, and their units."""


def field(obj: Any, key: str, default: Any = None) -> Any:
    """``obj[key]`` for a plan.json dict, ``obj.key`` for a record (e.g. a ``PivotEvent``)."""
    return obj.get(key, default) if isinstance(obj, dict) else getattr(obj, key, default)


def pivot_number(piv: Any, key: str, k: int) -> float:
    """Field ``key`` of pivot ``k`` (a PivotEvent or its plan.json dict) as a finite float.

    Raises:
        InvalidInputError: the field is missing, not a number (``"abc"``, a bool) or not finite.
    """
    v = field(piv, key)
    ok = isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
    if not ok or not math.isfinite(float(v)):
        unit = PIVOT_NUMBERS.get(key, "")
        raise InvalidInputError(f"plan pivot {k}: {key} must be a finite number"
                                f"{f' ({unit})' if unit else ''}, got {v!r}")  # fmt: skip
    return float(v)


def check_plan_numbers(doc: dict) -> None:
    """Check every pivot of a plan.json document (``doc``) for the numbers of
    :data:`PIVOT_NUMBERS`; raises InvalidInputError naming the first bad one."""
    pivots = doc.get("pivots", []) if isinstance(doc, dict) else None
    if not isinstance(pivots, list) or not all(isinstance(p, dict) for p in pivots):
        raise InvalidInputError("plan.json: 'pivots' must be a list of pivot records")
    for k, piv in enumerate(pivots):
        for key in PIVOT_NUMBERS:
            pivot_number(piv, key, k)


def read_json(path: Path, missing: str, folder: Path | None = None, hint: str = "") -> dict:
    """The JSON object in ``path``.

    Raises:
        InvalidInputError: no such file (the message is ``folder or path`` + ``missing``), a
            file that is not UTF-8 JSON (+ ``hint``), or JSON that is not an object.
    """
    if not path.is_file():
        raise InvalidInputError(f"{str(folder or path)!r} {missing}")
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"{str(path)!r} is not readable JSON ({exc}){hint}") from None
    if not isinstance(doc, dict):
        raise InvalidInputError(f"{str(path)!r} holds no JSON object")
    return doc


def read_plan_json(folder: str | Path) -> dict:
    """The checked ``plan.json`` document of the plan folder ``folder``.

    Raises:
        InvalidInputError: ``folder`` is not a folder, has no plan.json, the file is not a
            JSON object, or a pivot's number field is missing or not a finite number.
    """
    folder = Path(folder)
    if not folder.is_dir():
        what = "a file" if folder.exists() else "no such folder"
        raise InvalidInputError(f"{str(folder)!r} is not a plan folder ({what}); write one "
                                f"with {WRITE_ONE}")  # fmt: skip
    doc = read_json(folder / PLAN_JSON, f"is not a plan folder: it has no {PLAN_JSON} (write "
                    f"one with {WRITE_ONE})", folder,
                    f"; write the plan again with {WRITE_ONE}")  # fmt: skip
    check_plan_numbers(doc)
    return doc
