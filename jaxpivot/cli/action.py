"""``jaxpivot action``: the pivoting action (d, omega0) for one task.

Finds a finger distance and an initial angular velocity whose rest angle lies within delta of
the wanted angle (paper eq. 5), for the paper's object unless ``--param`` changes it. Angles are
typed in degrees; the result is printed in SI units (and degrees), or as JSON with ``--json``.
Exit codes: 0 feasible, 1 infeasible (no action reaches theta_d within delta), 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

SCENARIOS = {  # the paper's three experiments (sec. VI-B): g_p, alpha, theta0, theta_d (deg)
    "exp1": (9.8, -90.0, 6.0, 0.0),
    "exp2": (9.7, -169.0, 24.0, 0.0),
    "exp3": (9.8, -70.0, 70.0, 90.0),
}


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc


def _range(text: str) -> tuple[float, float, int]:
    parts = text.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        return float(parts[0]), float(parts[1]), int(parts[2]) if len(parts) == 3 else 9
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected LO:HI[:N] (m), got {text!r}") from exc


def add_object_options(p: argparse.ArgumentParser) -> None:
    """``--param NAME=VALUE`` (repeatable): change a field of the paper's object."""
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="object field in SI units, e.g. sigma_k=12 or sigma_k_static=14 "
        "(fields: inertia, mass, r, d0, mu, sigma_k, sigma_k_static, transmission)",
    )


def object_params(args):
    from jaxpivot.errors import InvalidInputError
    from jaxpivot.pivot.params import ObjectParams

    changes = {}
    fields = ObjectParams.__dataclass_fields__
    for item in args.param:
        name, _, value = item.partition("=")
        if name not in fields or not value:
            raise InvalidInputError(
                f"--param expects NAME=VALUE with NAME in {list(fields)}, got {item!r}"
            )
        try:
            changes[name] = float(value)
        except ValueError as exc:
            raise InvalidInputError(f"--param {name} needs a number, got {value!r}") from exc
    return ObjectParams.paper().replace(**changes)


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "action",
        help="find the pivoting action (d, omega0) for one task",
        description=__doc__.split("\n\n")[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example: jaxpivot action --theta0-deg 24 --theta-d-deg 0 --g-p 9.7 "
        "--alpha-deg -169 --method robust",
    )
    p.add_argument(
        "--scenario",
        choices=sorted(SCENARIOS),
        help="take g_p, alpha, theta0 and theta_d from one of the paper's experiments",
    )
    p.add_argument("--theta0-deg", type=float, help="initial angle of the object, deg")
    p.add_argument("--theta-d-deg", type=float, help="wanted angle, deg")
    p.add_argument("--g-p", type=float, help="in-plane gravity at the pivoting pose, m/s^2")
    p.add_argument("--alpha-deg", type=float, help="angle between gravity and gripper (eq. 1), deg")
    p.add_argument(
        "--method",
        choices=("refine", "grid", "robust", "qlearning"),
        default="refine",
        help="solver (default refine)",
    )
    p.add_argument(
        "--d-set",
        type=_floats,
        help="allowed finger distances, m, comma-separated "
        "(default the paper's 0.0171,0.0175,0.0179,0.0183,0.0187)",
    )
    p.add_argument(
        "--d-range",
        type=_range,
        metavar="LO:HI[:N]",
        help="continuous finger distance range, m, searched at N values (default 9)",
    )
    p.add_argument("--omega-max", type=float, default=21.0, help="largest |omega0|, rad/s (21)")
    p.add_argument(
        "--delta-deg",
        type=float,
        default=math.degrees(0.05),
        help="tolerance on the rest angle, deg (default 2.865 = 0.05 rad)",
    )
    p.add_argument(
        "--grid-step", type=float, help="omega0 grid spacing, rad/s (grid 0.05, refine 1.5)"
    )
    p.add_argument(
        "--samples", type=int, help="Monte Carlo samples per candidate (robust; default 64)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed (robust, qlearning)")
    add_object_options(p)
    p.add_argument("--json", action="store_true", help="print the action as JSON")
    return p


def run(args) -> int:
    from jaxpivot.action.solve import solve_action
    from jaxpivot.errors import InvalidInputError

    try:
        vals = dict(
            g_p=args.g_p, alpha=args.alpha_deg, theta0=args.theta0_deg, theta_d=args.theta_d_deg
        )
        if args.scenario:
            g, a, t0, td = SCENARIOS[args.scenario]
            defaults = dict(g_p=g, alpha=a, theta0=t0, theta_d=td)
            vals = {k: defaults[k] if v is None else v for k, v in vals.items()}
        missing = [k for k, v in vals.items() if v is None]
        if missing:
            flags = {
                "g_p": "--g-p",
                "alpha": "--alpha-deg",
                "theta0": "--theta0-deg",
                "theta_d": "--theta-d-deg",
            }
            raise InvalidInputError(
                f"missing {', '.join(flags[k] for k in missing)} (or --scenario)"
            )
        params = object_params(args)
        d_range = None if args.d_range is None else args.d_range[:2]
        n_d = 9 if args.d_range is None else args.d_range[2]
        act = solve_action(
            params,
            math.radians(vals["theta0"]),
            math.radians(vals["theta_d"]),
            vals["g_p"],
            math.radians(vals["alpha"]),
            method=args.method,
            d_set=args.d_set,
            d_range=d_range,
            n_d=n_d,
            omega_max=args.omega_max,
            delta=math.radians(args.delta_deg),
            grid_step=args.grid_step,
            seed=args.seed,
            n_samples=args.samples,
        )
    except InvalidInputError as exc:
        print(f"jaxpivot action: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(act.to_dict(), indent=2, default=float))
    else:
        print(format_action(act))
    if not act.feasible:
        print(f"jaxpivot action: infeasible: {act.reason}", file=sys.stderr)
        return 1
    return 0


def format_action(act) -> str:
    """Human-readable lines for an Action."""
    lines = [
        f"method        {act.method}",
        f"feasible      {act.feasible}",
        f"d             {act.d:.5f} m",
        f"omega0        {act.omega0:+.4f} rad/s",
        f"theta_f       {act.theta_f:+.6f} rad ({math.degrees(act.theta_f):+.3f} deg), "
        f"error {math.degrees(act.error):+.4f} deg",
        f"margin        {act.margin:.4f} rad/s, success interval [{act.interval[0]:+.4f}, "
        f"{act.interval[1]:+.4f}] rad/s",
    ]
    if act.success_probability is not None:
        lines.append(f"P(success)    {act.success_probability:.3f} (Monte Carlo, NoiseModel)")
    if act.episodes is not None:
        i = act.info
        lines.append(
            f"episodes      {act.episodes} (first success at {i.get('episodes_to_first_success')}, "
            f"stable from {i.get('episodes_to_stable')}; {i.get('wall_time', 0) * 1e3:.1f} ms)"
        )
    return "\n".join(lines)
