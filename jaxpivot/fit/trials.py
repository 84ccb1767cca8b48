"""Logged pivoting trials: load, validate and save (synthetic ones: ``jaxpivot.fit.synthetic``).

A trial log holds one pivoting trial per row: the conditions and the measured rest angle
theta_f. A row is one of two kinds (the fit predicts each with its own model,
``jaxpivot.fit._predict``):

* impulsive (today's logs): the object starts swinging at theta0 with ``omega0`` in a gripper
  at rest (the stop idealised as an impulse);
* stop-model: ``t_brake`` is given. The object is at rest relative to the gripper at theta0
  when the fingers open; the pivot point then moves at ``v_perp`` along r_perp (and
  ``v_radial`` along r_hat) while the gripper turns at ``omega_g`` about the plane normal, and
  the arm decelerates uniformly to rest in ``t_brake``. ``omega0`` must then be absent or empty.

A log may mix both kinds (a CSV leaves the other kind's cells empty): both describe the same
object with the same coefficients, each row says which model it needs, and an older campaign
can be extended with stop-model trials and fitted as one.

Two file formats, chosen by the suffix:

* CSV (``.csv``, anything else): a header row, then one trial per row. Lines starting with
  ``#`` and blank lines are skipped.
* JSON lines (``.jsonl``, ``.ndjson``): one JSON object per line, keys as the CSV columns
  (``null`` as an empty cell).

Columns (radians and SI by default; each quantity in exactly one form):

============  ================================  =========================================
quantity      column (SI)                       alternative column
============  ================================  =========================================
theta0        ``theta0`` (rad)                  ``theta0_deg`` (deg)
omega0        ``omega0`` (rad/s, signed)        ``omega0_deg_s`` (deg/s); impulsive only
d             ``d`` (m)                         ``d_mm`` (mm)
g_p           ``g_p`` (m/s^2, >= 0)             --
alpha         ``alpha`` (rad)                   ``alpha_deg`` (deg)
theta_f       ``theta_f`` (rad, measured)       ``theta_f_deg`` (deg)
v_perp        ``v_perp`` (m/s, signed)          -- ; stop-model, required
v_radial      ``v_radial`` (m/s, signed)        -- ; stop-model, default 0
omega_g       ``omega_g`` (rad/s, signed)       -- ; stop-model, default 0
t_brake       ``t_brake`` (s, > 0)              -- ; marks a stop-model trial
============  ================================  =========================================

Frames: v_perp, v_radial are the pivot point's velocity at the release along
r_perp = (-sin theta0, cos theta0) and r_hat = (cos theta0, sin theta0) in the plane frame
(x at theta = 0, z the hinge axis, ``jaxpivot.pivot.forcing``); omega_g is the gripper's rate
about z then. Optional: ``object`` (an id string, e.g. ``mug-3``) and ``notes`` (free text).
Any other column is an error, as is giving both forms of one quantity, a stop-model column on
an impulsive row, or both ``omega0`` and ``t_brake`` on one row. Angles are not wrapped: theta_f
must be on the same branch as theta0 (the swing is continuous). Every problem raises
:class:`~jaxpivot.errors.TrialLogError` naming the row (1 = first trial) and, for files, the line.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from jaxpivot.errors import TrialLogError
from jaxpivot.fit._columns import (  # FIELDS, STOP_FIELDS, NUMERIC: public names of this module
    FIELDS,
    NUMERIC,
    OPTIONAL,
    STOP_FIELDS,
    TEXT,
    check_columns,
    check_range,
    is_empty,
    parse_number,
    row_kind,
)

if TYPE_CHECKING:  # annotations only: reading a log needs no JAX
    from jaxpivot.pivot.params import ObjectParams


@dataclasses.dataclass(frozen=True)
class Trials:
    """Pivoting trials as float64 arrays of one shape ``S``: ``(n,)`` for one log, ``(B, n)``
    for a batch of logs (many objects or bootstrap resamples, see ``Trials.stack``).

    Attributes:
        theta0: initial angle, rad. omega0: commanded initial angular velocity, rad/s (signed;
            NaN on stop-model trials).
        d: finger distance, m. g_p: in-plane gravity, m/s^2. alpha: gravity angle, rad.
        theta_f: measured rest angle, rad.
        object: per-trial object id (tuple of str, "" where none), for 1-D logs; else ``()``.
        notes: per-trial free text (tuple of str), for 1-D logs; else ``()``.
        v_perp, v_radial: the pivot point's velocity at the release along r_perp and r_hat at
            theta0 (plane frame), m/s. omega_g: the gripper's rate about the plane normal then,
            rad/s. t_brake: the arm's uniform deceleration to rest, s (> 0). All four NaN on
            impulsive trials (default: every trial impulsive); see ``is_stop``.

    Each trial is checked to be of one kind (module docstring): TrialLogError names it.
    """

    theta0: np.ndarray
    omega0: np.ndarray
    d: np.ndarray
    g_p: np.ndarray
    alpha: np.ndarray
    theta_f: np.ndarray
    object: tuple = ()
    notes: tuple = ()
    v_perp: np.ndarray | None = None
    v_radial: np.ndarray | None = None
    omega_g: np.ndarray | None = None
    t_brake: np.ndarray | None = None

    def __post_init__(self) -> None:
        shape = np.shape(self.theta0)
        for name in NUMERIC:
            val = getattr(self, name)
            arr = np.full(shape, np.nan) if val is None else np.array(val, dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
            if arr.shape != shape:
                raise TrialLogError(f"Trials.{name} has shape {arr.shape}, expected {shape}")
        if not shape or shape[-1] == 0:
            raise TrialLogError("the trial log is empty: no trials")
        for name in TEXT:
            val = tuple(getattr(self, name))
            if len(shape) == 1 and not val:
                val = ("",) * shape[0]
            if val and len(val) != int(np.prod(shape)):
                raise TrialLogError(f"Trials.{name} has {len(val)} entries for {shape[0]} trials")
            object.__setattr__(self, name, val)
        _check_kinds(self)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.theta0.shape

    @property
    def is_stop(self) -> np.ndarray:
        """Bool array of ``shape``: True for stop-model trials (``t_brake`` given)."""
        return np.isfinite(self.t_brake)

    def __len__(self) -> int:
        """Number of trials (the last axis)."""
        return self.shape[-1]

    def arrays(self) -> tuple[np.ndarray, ...]:
        """(theta0, omega0, d, g_p, alpha, theta_f)."""
        return tuple(getattr(self, k) for k in FIELDS)

    def conditions(self) -> tuple[np.ndarray, ...]:
        """The model inputs (theta0, omega0, d, g_p, alpha, v_perp, v_radial, omega_g,
        t_brake), as ``jaxpivot.fit._predict.CONDITIONS``."""
        return tuple(getattr(self, k) for k in (*FIELDS[:5], *STOP_FIELDS))

    def select(self, index) -> Trials:
        """The trials at ``index`` along the last axis, an int array of any shape (e.g. (m, n)
        bootstrap draws of a 1-D log give a (m, n) batch); numbers only, no text."""
        return Trials(**{k: np.take(getattr(self, k), index, axis=-1) for k in NUMERIC})

    def take(self, index) -> Trials:
        """The trials at ``index`` along the last axis (ints, a slice or an index array)."""
        idx = np.arange(len(self))[index]
        arrays = {k: np.take(getattr(self, k), idx, axis=-1) for k in NUMERIC}
        if self.theta0.ndim == 1:
            sel = np.atleast_1d(idx)
            arrays.update({t: tuple(getattr(self, t)[i] for i in sel) for t in TEXT})
        return Trials(**arrays)

    @staticmethod
    def stack(logs: Iterable[Trials]) -> Trials:
        """Stack 1-D logs of equal length into a batch of shape ``(B, n)``."""
        logs = list(logs)
        if not logs:
            raise TrialLogError("Trials.stack needs at least one log")
        lengths = {len(t) for t in logs}
        if len(lengths) != 1:
            raise TrialLogError(f"Trials.stack needs logs of equal length, got {sorted(lengths)}")
        return Trials(**{k: np.stack([getattr(t, k) for t in logs]) for k in NUMERIC})

    def to_rows(self) -> list[dict]:
        """One dict per trial (SI columns; a quantity the trial's kind does not use is left
        out), for a 1-D log."""
        if self.theta0.ndim != 1:
            raise TrialLogError("to_rows/to_csv need a 1-D log (use .take on a batch row)")
        rows = []
        for i in range(len(self)):
            row = {k: float(getattr(self, k)[i]) for k in NUMERIC}
            row = {k: v for k, v in row.items() if math.isfinite(v)}
            row["object"], row["notes"] = self.object[i], self.notes[i]
            rows.append(row)
        return rows

    def to_csv(self, path) -> Path:
        """Write the log as CSV (SI columns plus ``object`` and ``notes``; the stop-model
        columns only if some trial has them, other kinds' cells empty); returns the path."""
        path = Path(path)
        stop = self.is_stop
        cols = [*FIELDS[:1], *(["omega0"] if not np.all(stop) else []), *FIELDS[2:],
                *(STOP_FIELDS if np.any(stop) else ()), *TEXT]  # fmt: skip
        with path.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=cols, restval="")
            writer.writeheader()
            for row in self.to_rows():
                writer.writerow(
                    {k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()}
                )
        return path

    def to_jsonl(self, path) -> Path:
        """Write the log as JSON lines; returns the path."""
        path = Path(path)
        path.write_text("".join(json.dumps(r) + "\n" for r in self.to_rows()))
        return path


def _check_kinds(t: Trials) -> None:
    """Each trial impulsive (t_brake NaN, stop fields NaN) or stop-model (t_brake finite > 0,
    v_perp, v_radial, omega_g finite, omega0 NaN); TrialLogError naming the first bad one."""
    stop = np.isfinite(t.t_brake)
    checks = (
        (np.isinf(t.t_brake) | (stop & ~(t.t_brake > 0)), "t_brake must be a finite time > 0 s"),
        (stop & ~np.isnan(t.omega0), "a stop-model trial (t_brake) must have omega0 = NaN"),
        (stop & ~np.isfinite(t.v_perp), "a stop-model trial needs a finite v_perp"),
        (stop & ~(np.isfinite(t.v_radial) & np.isfinite(t.omega_g)),
         "a stop-model trial needs finite v_radial and omega_g (0 if not measured)"),
        (~stop & ~(np.isnan(t.v_perp) & np.isnan(t.v_radial) & np.isnan(t.omega_g)),
         "an impulsive trial (no t_brake) must have v_perp, v_radial, omega_g = NaN"),
    )  # fmt: skip
    for bad, what in checks:
        if np.any(bad):
            i = int(np.argwhere(bad)[0][-1])
            raise TrialLogError(f"trial {i + 1} (index {i}): {what}")


def _where(row_no: int, line_no: int | None) -> str:
    return f"row {row_no}" + (f" (line {line_no})" if line_no is not None else "")


def _parse_rows(records: list[tuple[int | None, Mapping]], params: ObjectParams | None) -> Trials:
    if not records:
        raise TrialLogError("the trial log is empty: no trials")
    values = {q: [] for q in NUMERIC}
    text = {t: [] for t in TEXT}
    d0 = None if params is None else float(np.max(np.asarray(params.d0, float)))
    columns, col_keys = None, None
    for row_no, (line_no, rec) in enumerate(records, start=1):
        where = _where(row_no, line_no)
        if not isinstance(rec, Mapping):
            raise TrialLogError(f"{where}: expected a mapping of column -> value, got {rec!r}")
        keys = tuple(k for k in rec if k is not None)
        if None in rec:
            raise TrialLogError(f"{where}: more values than header columns")
        if columns is None or keys != col_keys:
            columns, col_keys = check_columns(keys, where), keys
        vals = {}
        for q, (col, factor) in columns.items():
            if q in OPTIONAL and is_empty(rec[col]):
                continue
            vals[q] = parse_number(rec[col], where, col) * factor
            check_range(q, vals[q], col, where, d0)
        row_kind(vals, where)
        for q in NUMERIC:
            values[q].append(vals.get(q, math.nan))
        for t in TEXT:
            val = rec.get(t, "")
            text[t].append("" if val is None else str(val))
    return Trials(
        **{q: np.asarray(v) for q, v in values.items()}, **{t: tuple(v) for t, v in text.items()}
    )


def _read_csv(text: str) -> list[tuple[int, dict]]:
    lines = [
        (i, ln)
        for i, ln in enumerate(text.splitlines(), start=1)
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not lines:
        raise TrialLogError("the trial log is empty: no header and no trials")
    header_line = lines[0][0]
    reader = csv.reader(io.StringIO("\n".join(ln for _, ln in lines)))
    rows = list(reader)
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise TrialLogError(f"header (line {header_line}): duplicate column {dup[0]!r}")
    check_columns(header, f"header (line {header_line})")
    if len(rows) == 1:
        raise TrialLogError(f"the trial log is empty: a header (line {header_line}) and no trials")
    out = []
    for (line_no, _), cells in zip(lines[1:], rows[1:], strict=True):
        if len(cells) != len(header):
            where = f"row {len(out) + 1} (line {line_no})"
            raise TrialLogError(f"{where}: {len(cells)} values for {len(header)} columns")
        out.append((line_no, dict(zip(header, cells, strict=True))))
    return out


def _read_jsonl(text: str) -> list[tuple[int, dict]]:
    out = []
    for line_no, ln in enumerate(text.splitlines(), start=1):
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        try:
            rec = json.loads(ln)
        except json.JSONDecodeError as exc:
            raise TrialLogError(
                f"row {len(out) + 1} (line {line_no}): invalid JSON: {exc.msg}"
            ) from None
        out.append((line_no, rec))
    return out


def load_trials(source, params: ObjectParams | None = None) -> Trials:
    """Read and validate a trial log.

    Args:
        source: a path (``.csv``; ``.jsonl``/``.ndjson`` for JSON lines), a ``Trials`` (returned
            as is, after the ``d0`` check), or an iterable of dicts (one per trial, keys as the
            CSV columns).
        params: if given, finger distances must be below ``params.d0`` (m; an
            ``ObjectParams``, or any record with a ``d0``: the CLI checks before JAX loads).

    Returns:
        ``Trials`` with arrays of shape ``(n,)`` in SI units and radians (NaN where a trial's
        kind has no value; ``Trials.is_stop`` tells the kinds apart).

    Raises:
        TrialLogError: empty log, unknown, duplicate or missing column, a non-numeric, NaN or
            infinite value, ``d <= 0``, ``d >= d0``, ``g_p < 0``, ``t_brake <= 0``, a row of
            neither or both kinds (``omega0`` and ``t_brake``), a stop-model row without
            ``v_perp`` or a stop-model column on an impulsive row; the message names the row
            (1-based trial number), the file line and the column.

    Example:
        >>> trials = load_trials("trials.csv", ObjectParams.paper())  # doctest: +SKIP
        >>> len(trials), trials.theta_f[:3]  # doctest: +SKIP
    """
    if isinstance(source, Trials):
        if params is not None:
            bad = np.nonzero(source.d >= float(np.max(np.asarray(params.d0, float))))[-1]
            if bad.size:
                raise TrialLogError(
                    f"row {int(bad[0]) + 1}, column 'd': finger distance is not below d0 = "
                    f"{float(np.max(params.d0))!r} m (object not held)"
                )
        return source
    if isinstance(source, (str, Path)):
        path = Path(source)
        try:
            text = path.read_text()
        except OSError as exc:
            raise TrialLogError(f"cannot read trial log {str(path)!r}: {exc.strerror}") from None
        reader = _read_jsonl if path.suffix.lower() in (".jsonl", ".ndjson") else _read_csv
        try:
            return _parse_rows(reader(text), params)
        except TrialLogError as exc:
            raise TrialLogError(f"{path.name}: {exc}") from None
    try:
        records = [(None, r) for r in source]
    except TypeError:
        raise TrialLogError(f"cannot read trials from {type(source).__name__}") from None
    return _parse_rows(records, params)
