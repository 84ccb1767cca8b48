"""``jaxpivot sweep``: rest angles or a success map over a grid of swing inputs.

Each ``--axis NAME=START:STOP:NUM`` (or ``NAME=V1,V2,...``) sweeps one input; inputs not swept
are fixed by ``--theta0-deg``, ``--alpha-deg``, ``--g-p``, ``--omega0``, ``--d`` (and the object
by ``--param``). Axis names: theta0, omega0, d, g_p, alpha and the object fields (SI units,
rad); ``theta0_deg`` and ``alpha_deg`` take degrees. With ``--theta-d-deg`` the success map
|theta_f - theta_d| <= delta is computed too. Writes ``OUT.npz`` and ``OUT.png``; with
``--store DIR`` streams the result chunk by chunk into a Zarr store instead (resumed when DIR
already holds the same sweep; out of core, up to 1e10 swings), and ``--processes N`` fills it
with N local jax.distributed processes. Exit codes: 0 written, 2 bad input.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

from jaxpivot.cli._common import (
    UsageError,
    add_object_options,
    check_d,
    check_range,
    fmt,
    integer,
    object_values,
    path_arg,
    real,
    refuse_existing,
    to_json,
)
from jaxpivot.errors import InvalidInputError

EXAMPLE = (
    "jaxpivot sweep --axis omega0=-21:0:200 --axis d=0.0171,0.0175,0.0179,0.0183,0.0187 "
    "--theta0-deg 6 --alpha-deg -90 --g-p 9.8 --theta-d-deg 0 --out sweep_exp1"
)
MAX_NUM = 100_000  # values on one axis
MAX_LANES = 4_000_000  # swings in one in-memory sweep (memory: about 100 bytes each)
MAX_STORE_LANES = 10_000_000_000  # swings in one stored (out-of-core) sweep
_DEG_NAMES = {"theta0_deg": "theta0", "alpha_deg": "alpha"}
_FIXED_OPTION = {"theta0": "--theta0-deg", "omega0": "--omega0", "d": "--d", "g_p": "--g-p",
                 "alpha": "--alpha-deg"}  # fmt: skip
_LOWER = {"g_p": 0.0, "d": 0.0}  # task inputs with a lower bound (SI); d < d0 is checked in run


def _axis_values(name: str, spec: str, unit: str) -> np.ndarray:
    """The values of ``START:STOP:NUM`` or ``V1,V2,...`` (in ``unit``), checked finite."""
    number = real(unit=unit)
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise argparse.ArgumentTypeError(
                f"{name}={spec!r}: expected START:STOP:NUM ({unit}), e.g. {name}=0:1:10"
            )
        num = integer(1, MAX_NUM)(parts[2])
        return np.linspace(number(parts[0]), number(parts[1]), num)
    items = [v for v in spec.split(",") if v.strip()]
    if not items:
        raise argparse.ArgumentTypeError(f"{name}: no values in {spec!r}")
    return np.array([number(v) for v in items])


def parse_axis(text: str):
    """``NAME=START:STOP:NUM`` or ``NAME=V1,V2,...`` -> (name in SI, values in SI)."""
    from jaxpivot.sweeps.axes import NAMES, UNITS  # (without JAX)

    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not spec.strip():
        raise argparse.ArgumentTypeError(
            f"expected NAME=START:STOP:NUM or NAME=V1,V2, got {text!r}"
        )
    if name not in NAMES and name not in _DEG_NAMES:
        allowed = ", ".join((*NAMES, *_DEG_NAMES))
        raise argparse.ArgumentTypeError(f"unknown axis {name!r} in {text!r}; allowed: {allowed}")
    si = _DEG_NAMES.get(name, name)
    try:
        values = _axis_values(name, spec.strip(), "deg" if name in _DEG_NAMES else UNITS[si])
    except argparse.ArgumentTypeError as exc:
        message = str(exc)
        raise argparse.ArgumentTypeError(
            message if message.startswith(f"{name}") else f"{name}: {message}"
        ) from None
    if name in _DEG_NAMES:
        values = np.radians(values)
    if si in _LOWER:
        why = check_range(float(values.min()), _LOWER[si], unit=UNITS[si])
        if why:
            raise argparse.ArgumentTypeError(f"{name}: {why}")
    return si, values


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "sweep",
        help="rest angles / success map over a grid of inputs",
        description=__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=f"example: {EXAMPLE}",
    )
    p.add_argument(
        "--axis",
        action="append",
        type=parse_axis,
        default=[],
        metavar="NAME=START:STOP:NUM",
        help="a swept input (repeatable); NAME=V1,V2,... for a list",
    )
    deg = real(unit="deg")
    p.add_argument("--theta0-deg", type=deg, help="fixed initial angle, deg")
    p.add_argument("--alpha-deg", type=deg, help="fixed alpha, deg")
    p.add_argument("--g-p", type=real(0.0, unit="m/s^2"), help="fixed in-plane gravity, m/s^2")
    p.add_argument(
        "--omega0", type=real(unit="rad/s"), help="fixed initial angular velocity, rad/s (signed)"
    )
    p.add_argument("--d", type=real(0.0, unit="m"), help="fixed finger distance, m (0 <= d < d0)")
    p.add_argument("--theta-d-deg", type=deg, help="wanted angle, deg: adds the success map")
    p.add_argument(
        "--delta-deg",
        type=real(0.0, 180.0, lo_open=True, unit="deg"),
        default=math.degrees(0.05),
        help="tolerance, deg, in (0, 180] (2.865)",
    )
    add_object_options(p)
    p.add_argument("--out", default="sweep",
                   type=path_arg, help="output path prefix (default ./sweep)")
    p.add_argument("--force", action="store_true",
                   help="replace an existing OUT.npz / OUT.png (refused otherwise)")
    p.add_argument("--no-png", action="store_true", help="skip the heat map")
    p.add_argument("--store", metavar="DIR",
                   type=path_arg, help="stream the result into a Zarr store DIR "
                   "(out of core; resumes an interrupted run of the same sweep)")  # fmt: skip
    p.add_argument("--chunk-lanes", type=integer(1, 1 << 24), default=None,
                   help="swings per chunk of --store (default 65536): the memory bound")
    p.add_argument("--processes", type=integer(1, 64), default=1,
                   help="fill --store with N local jax.distributed processes (default 1)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a --store DIR that holds a different sweep")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    return p


def _check_out(out: str, *, png: bool, force: bool) -> None:
    """``--out PREFIX`` must be writable: its folder a directory (or creatable), and
    ``PREFIX.npz`` (``PREFIX.png`` with ``png``) new unless ``force``."""
    path = Path(out).expanduser()
    base = path.with_suffix("") if path.suffix in (".npz", ".png") else path  # as save() does
    refuse_existing("--out", [base.with_name(base.name + ".npz")]
                    + ([base.with_name(base.name + ".png")] if png else []), force)  # fmt: skip
    folder = path.absolute().parent
    probe = folder
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise UsageError("--out", f"{str(probe)!r} is a file, not a folder")
    if not os.access(probe, os.W_OK):
        raise UsageError("--out", f"folder {str(probe)!r} is not writable")


def _inputs(args, values: dict[str, float]):
    """(axes, fixed) in SI from the options and the object's field ``values`` (SI); checks
    duplicates, the object's axes, d < d0 and the lane count, without JAX."""
    from jaxpivot.pivot._param_values import FIELDS, check_value
    from jaxpivot.sweeps.axes import TASK_FIELDS

    axes = dict(args.axis)
    if len(axes) != len(args.axis):
        raise UsageError("--axis", "an axis is given twice")
    lanes = math.prod(len(v) for v in axes.values())
    limit = MAX_LANES if args.store is None else MAX_STORE_LANES
    if lanes > limit:
        more = "" if args.store else " in memory (use --store DIR for more)"
        raise UsageError("--axis", f"{lanes} swings in all; allowed at most {limit}{more}")
    for name in sorted(set(axes) & set(FIELDS)):
        try:
            check_value(name, axes[name])
        except InvalidInputError as exc:
            raise UsageError("--axis", f"{name}: {exc}") from None
    fixed = dict(
        theta0=None if args.theta0_deg is None else math.radians(args.theta0_deg),
        alpha=None if args.alpha_deg is None else math.radians(args.alpha_deg),
        g_p=args.g_p,
        omega0=args.omega0,
        d=args.d,
    )
    fixed = {k: v for k, v in fixed.items() if v is not None and k not in axes}  # axes win
    missing = [k for k in TASK_FIELDS if k not in axes and k not in fixed]
    if missing:
        options = ", ".join(_FIXED_OPTION[k] for k in missing)
        raise UsageError("--axis", f"no value for {', '.join(missing)}: sweep it (--axis "
                         f"NAME=...) or fix it ({options})")  # fmt: skip
    d0 = float(values["d0"])
    if "d0" not in axes:
        if "d" in axes:
            check_d("--axis", axes["d"], d0)
        if "d" in fixed:
            check_d("--d", [fixed["d"]], d0)
    return axes, fixed


def run(args) -> int:
    values = object_values(args)  # every input is checked before JAX is imported
    axes, fixed = _inputs(args, values)
    theta_d = None if args.theta_d_deg is None else math.radians(args.theta_d_deg)
    if args.processes > 1 and args.store is None:
        raise UsageError("--processes", "needs --store DIR (each process writes its chunks "
                         "there)")  # fmt: skip
    if args.store is None:
        _check_out(args.out, png=not args.no_png, force=args.force)
    from jaxpivot.pivot.params import ObjectParams
    from jaxpivot.sweeps.grid import sweep

    params = ObjectParams(**values)
    if args.store is not None:
        res = sweep(params, axes, fixed, theta_d=theta_d, delta=math.radians(args.delta_deg),
                    store=args.store, chunk_lanes=args.chunk_lanes, processes=args.processes,
                    overwrite=args.overwrite)  # fmt: skip
        return _report_store(res, args)
    res = sweep(params, axes, fixed, theta_d=theta_d, delta=math.radians(args.delta_deg))
    npz, png = res.save(args.out, png=not args.no_png)
    summary = dict(
        npz=str(npz),
        png=None if png is None else str(png),
        shape=list(res.theta_f.shape),
        axes=list(res.axes),
        n_devices=res.metadata["n_devices"],
        success_fraction=None if res.success is None else float(res.success.mean()),
        rest_fraction=float(np.isfinite(res.theta_f).mean()),
    )
    if res.success is not None and not res.success.any():
        print(
            "jaxpivot sweep: warning: no swept input brings theta_f within delta of theta_d: "
            "the success map is empty (check the sign of omega0 and the units of the axes)",
            file=sys.stderr,
        )
    if args.json:
        print(to_json(summary))
        return 0
    print(
        f"swept {' x '.join(f'{k}[{len(v)}]' for k, v in res.axes.items())} on "
        f"{summary['n_devices']} device(s); wrote {npz}" + (f" and {png}" if png else "")
    )
    print(f"swings that came to rest {fmt(summary['rest_fraction'], '.3f')}")
    if res.success is not None:
        print(f"success fraction {fmt(summary['success_fraction'], '.3f')}")
    return 0


def _report_store(res, args) -> int:
    """The summary of a stored sweep: where, its shape and chunks, what this run computed."""
    rest, success = res.fractions()
    summary = dict(store=str(res.path), shape=list(res.shape), chunk_shape=list(res.chunk_shape),
                   n_chunks=res.n_chunks, computed=res.computed, processes=args.processes,
                   success_fraction=success, rest_fraction=rest)  # fmt: skip
    if args.json:
        print(to_json(summary))
        return 0
    resumed = res.n_chunks - res.computed
    print(f"swept {' x '.join(str(n) for n in res.shape)} into {res.path} ({res.n_chunks} "
          f"chunks of {' x '.join(str(n) for n in res.chunk_shape)}; computed "
          f"{res.computed} on {args.processes} process(es)"
          + (f", {resumed} already there" if resumed else "") + ")")
    print(f"swings that came to rest {fmt(rest, '.3f')}")
    if success is not None:
        print(f"success fraction {fmt(success, '.3f')}")
    return 0
