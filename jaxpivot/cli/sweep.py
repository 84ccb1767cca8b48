"""``jaxpivot sweep``: rest angles or a success map over a grid of swing inputs.

Each ``--axis NAME=START:STOP:NUM`` (or ``NAME=V1,V2,...``) sweeps one input; inputs not swept
are fixed by ``--theta0-deg``, ``--alpha-deg``, ``--g-p``, ``--omega0``, ``--d`` (and the object
by ``--param``). Axis names: theta0, omega0, d, g_p, alpha and the object fields (SI units,
rad); ``theta0_deg`` and ``alpha_deg`` take degrees. With ``--theta-d-deg`` the success map
|theta_f - theta_d| <= delta is computed too. Writes ``OUT.npz`` and ``OUT.png``.
Exit codes: 0 written, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np


def parse_axis(text: str):
    """``NAME=START:STOP:NUM`` or ``NAME=V1,V2,...`` -> (name in SI, values in SI)."""
    name, sep, spec = text.partition("=")
    if not sep or not spec:
        raise argparse.ArgumentTypeError(
            f"expected NAME=START:STOP:NUM or NAME=V1,V2, got {text!r}"
        )
    try:
        if ":" in spec:
            start, stop, num = spec.split(":")
            values = np.linspace(float(start), float(stop), int(num))
        else:
            values = np.array([float(v) for v in spec.split(",") if v.strip()])
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"bad axis values in {text!r}: {exc}") from exc
    name = name.strip()
    if name.endswith("_deg"):
        name, values = name[:-4], np.radians(values)
    return name, values


def add_parser(sub) -> argparse.ArgumentParser:
    from jaxpivot.cli.action import add_object_options

    p = sub.add_parser(
        "sweep",
        help="rest angles / success map over a grid of inputs",
        description=__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example: jaxpivot sweep --axis omega0=0:21:200 "
        "--axis d=0.0171,0.0175,0.0179,0.0183,0.0187 --theta0-deg 6 "
        "--alpha-deg -90 --g-p 9.8 --theta-d-deg 0 --out sweep_exp1",
    )
    p.add_argument(
        "--axis",
        action="append",
        type=parse_axis,
        default=[],
        metavar="NAME=START:STOP:NUM",
        help="a swept input (repeatable); NAME=V1,V2,... for a list",
    )
    p.add_argument("--theta0-deg", type=float, help="fixed initial angle, deg")
    p.add_argument("--alpha-deg", type=float, help="fixed alpha, deg")
    p.add_argument("--g-p", type=float, help="fixed in-plane gravity, m/s^2")
    p.add_argument("--omega0", type=float, help="fixed initial angular velocity, rad/s (signed)")
    p.add_argument("--d", type=float, help="fixed finger distance, m")
    p.add_argument("--theta-d-deg", type=float, help="wanted angle, deg: adds the success map")
    p.add_argument(
        "--delta-deg", type=float, default=math.degrees(0.05), help="tolerance, deg (2.865)"
    )
    add_object_options(p)
    p.add_argument("--out", default="sweep", help="output path prefix (default ./sweep)")
    p.add_argument("--no-png", action="store_true", help="skip the heat map")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    return p


def run(args) -> int:
    from jaxpivot.cli.action import object_params
    from jaxpivot.errors import InvalidInputError
    from jaxpivot.pivot.sweeps import sweep

    try:
        fixed = {
            k: v
            for k, v in dict(
                theta0=None if args.theta0_deg is None else math.radians(args.theta0_deg),
                alpha=None if args.alpha_deg is None else math.radians(args.alpha_deg),
                g_p=args.g_p,
                omega0=args.omega0,
                d=args.d,
            ).items()
            if v is not None
        }
        axes = dict(args.axis)
        if len(axes) != len(args.axis):
            raise InvalidInputError("an axis is given twice")
        for k in list(fixed):
            if k in axes:
                del fixed[k]  # the axis wins over a fixed value
        theta_d = None if args.theta_d_deg is None else math.radians(args.theta_d_deg)
        res = sweep(
            object_params(args), axes, fixed, theta_d=theta_d, delta=math.radians(args.delta_deg)
        )
        npz, png = res.save(args.out, png=not args.no_png)
    except InvalidInputError as exc:
        print(f"jaxpivot sweep: error: {exc}", file=sys.stderr)
        return 2
    summary = dict(
        npz=str(npz),
        png=None if png is None else str(png),
        shape=list(res.theta_f.shape),
        axes=list(res.axes),
        n_devices=res.metadata["n_devices"],
        success_fraction=None if res.success is None else float(res.success.mean()),
    )
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"swept {' x '.join(f'{k}[{len(v)}]' for k, v in res.axes.items())} on "
            f"{summary['n_devices']} device(s); wrote {npz}" + (f" and {png}" if png else "")
        )
        if res.success is not None:
            print(f"success fraction {summary['success_fraction']:.3f}")
    return 0
