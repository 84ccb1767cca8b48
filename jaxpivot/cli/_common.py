"""Shared pieces of the sub-commands: typed argparse converters and number formatting.

Converters reject a bad value at parse time with argparse's own one-line error
(``jaxpivot action: error: argument --samples: ...``, exit code 2) that names the bad value,
the allowed range and its unit. Checks that need more than one option (a finger distance
against the object's ``d0``) raise :class:`UsageError` from ``run``; ``app.main`` prints it in
the same form; so do :func:`refuse_existing` (an output file that exists, without ``--force``)
and :func:`require_extra` (an optional dependency), checked before the work. Formatting:
:func:`fmt` prints an absent or non-finite value as ``none`` and a value that rounds to zero
without a sign, so tables never show ``-0.0000`` or ``[+nan, +nan]``;
:func:`to_json` writes such values as ``null`` (strict JSON, never ``NaN``).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable

from jaxpivot.errors import InvalidInputError

NONE = "none"  # how an absent value or interval is printed


class UsageError(InvalidInputError):
    """A command-line option whose value is wrong given the other options (exit code 2)."""

    def __init__(self, option: str, message: str):
        super().__init__(f"argument {option}: {message}")
        self.option = option


def one_line_errors(p: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    """Make ``p`` report a bad option on one line (``jaxpivot COMMAND: error: ...``), exit 2."""

    prog = f"jaxpivot {command}".strip()

    def error(message: str):
        p.exit(2, f"{prog}: error: {message} (see {prog} --help)\n")

    p.error = error
    return p


def path_arg(text: str) -> str:
    """An argparse ``type`` for a file or folder path: refuses an empty one (``--out ""``,
    e.g. an unset shell variable in quotes), which would mean the current folder."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path; give a file or folder name (an unset "
                                         "shell variable?)")  # fmt: skip
    return text


def refuse_existing(option: str, paths, force: bool) -> None:
    """Raise :class:`UsageError` for ``option`` if one of the output files ``paths`` exists
    and ``force`` (``--force``) was not given: a run never replaces a file unasked. A folder
    in a file's place is refused even with ``force``."""
    from pathlib import Path

    for path in map(Path, paths):
        if path.is_dir():
            raise UsageError(option, f"{str(path)!r} is a folder; give a file name")
        if path.exists() and not force:
            raise UsageError(option, f"{str(path)!r} exists; use --force to replace it, or "
                             f"give another name")  # fmt: skip


def require_extra(module: str, extra: str, option: str) -> None:
    """Raise :class:`UsageError` for ``option`` unless the optional dependency ``module``
    (installed by the pip extra ``extra``) imports: checked before any work, so that a
    missing extra costs neither the planning nor the outputs."""
    import importlib

    try:
        importlib.import_module(module)
    except ImportError as exc:
        raise UsageError(option, f"needs the {module.split('.')[0]!r} package, which does not "
                         f"import ({exc}); install the {extra} extra: pip install "
                         f"'jaxpivot[{extra}]'") from None  # fmt: skip


# -- ranges ------------------------------------------------------------------------------------
def _bounds(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool, unit: str) -> str:
    """``'>= 0 m/s^2'``, ``'in (0, 180] deg'`` or ``'any finite number'`` for messages."""
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{u}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}{u}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:g}{u}"
    return f"any finite number{',' + u if u else ''}"


def check_range(value: float, lo=None, hi=None, *, lo_open=False, hi_open=False, unit="") -> str:
    """'' if ``value`` is finite and within the bounds, else why not (for a message)."""
    allowed = _bounds(lo, hi, lo_open, hi_open, unit)
    if not math.isfinite(value):
        return f"{value!r} is not finite; allowed {allowed}"
    low = lo is not None and (value <= lo if lo_open else value < lo)
    high = hi is not None and (value >= hi if hi_open else value > hi)
    return f"{value:g} is out of range; allowed {allowed}" if low or high else ""


def real(lo=None, hi=None, *, lo_open=False, hi_open=False, unit="") -> Callable[[str], float]:
    """An argparse ``type``: a finite float within [lo, hi] (open ends as asked), in ``unit``."""

    def convert(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a number; allowed {_bounds(lo, hi, lo_open, hi_open, unit)}"
            ) from None
        why = check_range(value, lo, hi, lo_open=lo_open, hi_open=hi_open, unit=unit)
        if why:
            raise argparse.ArgumentTypeError(why)
        return value

    convert.__name__ = "number"
    return convert


def integer(lo: int = 1, hi: int | None = None) -> Callable[[str], int]:
    """An argparse ``type``: an integer in [lo, hi]."""
    allowed = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"

    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not an integer; allowed {allowed}"
            ) from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{value} is out of range; allowed {allowed}")
        return value

    convert.__name__ = "integer"
    return convert


positive_int = integer(1)


def real_list(lo=None, hi=None, *, hi_open=False, unit="") -> Callable[[str], list[float]]:
    """An argparse ``type``: comma-separated finite floats, each within [lo, hi]."""
    one = real(lo, hi, hi_open=hi_open, unit=unit)

    def convert(text: str) -> list[float]:
        items = [v.strip() for v in text.split(",") if v.strip()]
        if not items:
            raise argparse.ArgumentTypeError(
                f"expected comma-separated numbers ({unit}), got {text!r}"
            )
        return [one(v) for v in items]

    convert.__name__ = "list"
    return convert


def span(lo=None, hi=None, *, hi_open=False, unit="", default_n=9, max_n=100_000):
    """An argparse ``type`` for ``LO:HI[:N]``: lo <= hi within [lo, hi] (``unit``), 1 <= N."""
    one, count = real(lo, hi, hi_open=hi_open, unit=unit), integer(1, max_n)

    def convert(text: str) -> tuple[float, float, int]:
        parts = text.split(":")
        if len(parts) not in (2, 3):
            raise argparse.ArgumentTypeError(f"expected LO:HI[:N] ({unit}), got {text!r}")
        a, b = one(parts[0]), one(parts[1])
        n = count(parts[2]) if len(parts) == 3 else default_n
        if a > b:
            raise argparse.ArgumentTypeError(f"LO {a:g} is above HI {b:g} in {text!r}")
        return a, b, n

    convert.__name__ = "range"
    return convert


# -- the object (--param) ----------------------------------------------------------------------
def param_item(text: str) -> tuple[str, float]:
    """An argparse ``type`` for ``--param NAME=VALUE``: a known field and a finite number."""
    from jaxpivot.pivot._param_values import FIELDS as PARAM_FIELDS  # (without JAX)

    name, _, value = text.partition("=")
    name = name.strip()
    if name not in PARAM_FIELDS or not value.strip():
        raise argparse.ArgumentTypeError(
            f"expected NAME=VALUE with NAME in {', '.join(PARAM_FIELDS)}, got {text!r}"
        )
    return name, real()(value)  # its range is checked by ObjectParams


def add_object_options(p: argparse.ArgumentParser) -> None:
    """``--param NAME=VALUE`` (repeatable): change a field of the paper's object."""
    p.add_argument(
        "--param",
        action="append",
        type=param_item,
        default=[],
        metavar="NAME=VALUE",
        help="a field of the object (jaxpivot.ObjectParams) in SI units, e.g. mu=0.006, "
        "sigma_k=12 or sigma_k_static=14",
    )


def object_values(args) -> dict[str, float]:
    """The fields of the paper's object with ``--param`` changes, checked as ObjectParams
    checks them but without importing JAX (SI units)."""
    from jaxpivot.pivot._param_values import PAPER_VALUES, check_value

    values = {**PAPER_VALUES, **dict(args.param)}
    for name, value in values.items():
        try:
            check_value(name, value)
        except InvalidInputError as exc:
            raise UsageError("--param", str(exc)) from None
    return values


def check_d(option: str, values, d0: float) -> None:
    """Finger distances (m) must satisfy 0 <= d < d0 (the object is held)."""
    bad = [v for v in values if not 0.0 <= v < d0]
    if bad:
        raise UsageError(
            option,
            f"finger distance {bad[0]:g} m is out of range; allowed 0 <= d < d0 = {d0:g} m "
            "(distances are in metres, not millimetres)",
        )


# -- formatting --------------------------------------------------------------------------------
def fmt(value, spec: str = ".4f", unit: str = "") -> str:
    """``value`` formatted with ``spec``; ``none`` when absent or not finite; zero unsigned.

    A ``+`` in ``spec`` shows the sign of non-zero values; a value that rounds to zero prints
    as ``0.000...`` (never ``-0.0000`` or ``+0.0000``). ``unit`` is appended after a space.
    """
    u = f" {unit}" if unit else ""
    if value is None:
        return NONE
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(v):
        return NONE
    text = format(v, spec)
    if float(text) == 0.0:  # rounds to zero: drop the sign
        text = format(0.0, spec.replace("+", ""))
    return text + u


def fmt_interval(lo, hi, spec: str = "+.4f", unit: str = "") -> str:
    """``[lo, hi] unit`` or ``none`` when either end is absent or not finite."""
    if NONE in (fmt(lo), fmt(hi)):
        return NONE
    return f"[{fmt(lo, spec)}, {fmt(hi, spec)}]" + (f" {unit}" if unit else "")


def _plain(obj):
    """``obj`` with numpy values as Python ones, non-finite floats as None and -0.0 as 0.0."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, str):  # numpy / jax arrays and scalars
        return _plain(obj.tolist())
    if isinstance(obj, float):
        return (obj + 0.0) if math.isfinite(obj) else None
    return obj


def to_json(obj) -> str:
    """Strict JSON for ``--json`` output: an absent value (NaN, inf) is ``null``, never ``NaN``."""
    return json.dumps(_plain(obj), indent=2, allow_nan=False, default=str)
