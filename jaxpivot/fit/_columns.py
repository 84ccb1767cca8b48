"""The columns of a trial log (``jaxpivot.fit.trials``): names, SI factors, and the checks of
a header, a cell and a row (which kind of trial it is). Raises TrialLogError naming the place.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from jaxpivot.errors import TrialLogError

FIELDS = ("theta0", "omega0", "d", "g_p", "alpha", "theta_f")
"""The numeric quantities of an impulsive trial, in order (SI column names)."""

STOP_FIELDS = ("v_perp", "v_radial", "omega_g", "t_brake")
"""The stop-model quantities (m/s, m/s, rad/s, s); NaN on impulsive trials."""

NUMERIC = (*FIELDS, *STOP_FIELDS)
STOP_DEFAULTS = {"v_radial": 0.0, "omega_g": 0.0}  # a stop-model row may leave these out
OPTIONAL = ("omega0", *STOP_FIELDS)  # may be empty in a row (which ones depends on the kind)

ALTERNATIVES = {  # alternative column -> (quantity, factor to SI)
    "theta0_deg": ("theta0", math.pi / 180),
    "omega0_deg_s": ("omega0", math.pi / 180),
    "d_mm": ("d", 1e-3),
    "alpha_deg": ("alpha", math.pi / 180),
    "theta_f_deg": ("theta_f", math.pi / 180),
}
TEXT = ("object", "notes")
KNOWN = (*NUMERIC, *ALTERNATIVES, *TEXT)


def check_columns(columns: Iterable[str], where: str) -> dict[str, tuple[str, float]]:
    """Map each quantity to (column, factor to SI); raise on unknown / duplicate / missing."""
    found: dict[str, tuple[str, float]] = {}
    for col in columns:
        if col in TEXT:
            continue
        if col in NUMERIC:
            q, factor = col, 1.0
        elif col in ALTERNATIVES:
            q, factor = ALTERNATIVES[col]
        else:
            raise TrialLogError(f"{where}: unknown column {col!r}; allowed: {', '.join(KNOWN)}")
        if q in found:
            raise TrialLogError(
                f"{where}: columns {found[q][0]!r} and {col!r} both give {q}; keep one"
            )
        found[q] = (col, factor)
    stop = "t_brake" in found
    need = [q for q in FIELDS if not (q == "omega0" and stop)] + (["v_perp"] if stop else [])
    missing = [q for q in need if q not in found]
    if missing:
        alts = {q: [a for a, (qq, _) in ALTERNATIVES.items() if qq == q] for q in missing}
        text = ", ".join(f"{q!r}" + (f" (or {alts[q][0]!r})" if alts[q] else "") for q in missing)
        hint = " (or 't_brake' and 'v_perp' for stop-model trials)" if "omega0" in missing else ""
        hint += " (a stop-model trial, with 't_brake', needs it)" if "v_perp" in missing else ""
        raise TrialLogError(f"{where}: missing column {text}{hint}")
    return found


def parse_number(raw, where: str, col: str) -> float:
    """A cell as a finite float, or TrialLogError naming row and column."""
    try:
        if isinstance(raw, bool) or raw is None:
            raise ValueError
        v = float(raw.strip() if isinstance(raw, str) else raw)
    except (TypeError, ValueError):
        raise TrialLogError(f"{where}, column {col!r}: not a number: {raw!r}") from None
    if not math.isfinite(v):
        raise TrialLogError(f"{where}, column {col!r}: must be finite, got {raw!r}")
    return v


def check_range(q: str, v: float, col: str, where: str, d0: float | None) -> None:
    """The allowed range of quantity ``q`` (SI value ``v``, read from column ``col``)."""
    if q == "d" and v <= 0:
        raise TrialLogError(f"{where}, column {col!r}: finger distance must be > 0 m, got {v!r} m")
    if q == "d" and d0 is not None and v >= d0:
        raise TrialLogError(
            f"{where}, column {col!r}: finger distance d = {v!r} m is not below "
            f"d0 = {d0!r} m (object not held); allowed 0 < d < d0"
        )
    if q == "g_p" and v < 0:
        raise TrialLogError(f"{where}, column {col!r}: g_p must be >= 0 m/s^2, got {v!r}")
    if q == "t_brake" and v <= 0:
        raise TrialLogError(
            f"{where}, column {col!r}: braking time must be > 0 s, got {v!r} s "
            "(an instantaneous stop is an impulsive trial: give omega0 instead)"
        )


def row_kind(vals: dict, where: str) -> None:
    """Check that the row is one kind of trial; fill a stop-model row's defaults in place."""
    if "t_brake" in vals:
        if "omega0" in vals:
            raise TrialLogError(
                f"{where}: both 'omega0' and 't_brake' given; a trial is impulsive (omega0) or "
                "stop-model (t_brake, v_perp): leave one empty"
            )
        if "v_perp" not in vals:
            raise TrialLogError(f"{where}: a stop-model trial (t_brake given) needs 'v_perp' (m/s)")
        for q, v in STOP_DEFAULTS.items():
            vals.setdefault(q, v)
        return
    extra = [q for q in STOP_FIELDS if q in vals]
    if extra:
        raise TrialLogError(
            f"{where}: column {extra[0]!r} is for stop-model trials: give 't_brake' too, or "
            "leave it empty"
        )
    if "omega0" not in vals:
        raise TrialLogError(
            f"{where}: neither 'omega0' (impulsive trial) nor 't_brake' (stop-model trial) given"
        )


def is_empty(raw) -> bool:
    return raw is None or (isinstance(raw, str) and not raw.strip())
