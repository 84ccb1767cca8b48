"""``jaxpivot action``: the pivoting action (d, omega0) for one task.

Finds a finger distance and an initial angular velocity whose rest angle lies within delta of
the wanted angle (paper eq. 5), for the paper's object unless ``--param`` changes it. Angles are
typed in degrees; the result is printed in SI units (and degrees), or as JSON with ``--json``.
Exit codes: 0 feasible, 1 infeasible (no action reaches theta_d within delta), 2 bad input.
"""

from __future__ import annotations

import argparse
import math
import sys

from jaxpivot.cli._common import (
    UsageError,
    add_object_options,
    check_d,
    fmt,
    fmt_interval,
    integer,
    object_values,
    real,
    real_list,
    span,
    to_json,
)

SCENARIOS = {  # the paper's three experiments (sec. VI-B): g_p, alpha, theta0, theta_d (deg)
    "exp1": (9.8, -90.0, 6.0, 0.0),
    "exp2": (9.7, -169.0, 24.0, 0.0),
    "exp3": (9.8, -70.0, 70.0, 90.0),
}
METHODS = ("refine", "grid", "robust", "qlearning")
# method-specific options: CLI flag -> (solve_action keyword, the methods it applies to)
_METHOD_OPTIONS = {
    "--grid-step": ("grid_step", ("grid", "refine", "robust")),
    "--samples": ("n_samples", ("robust",)),
    "--seed": ("seed", ("robust", "qlearning")),
}
MAX_SAMPLES = 10_000  # about a minute on a CPU
MAX_D = 1_000  # finger distances searched in a --d-range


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
    deg = real(unit="deg")
    p.add_argument("--theta0-deg", type=deg, help="initial angle of the object, deg")
    p.add_argument("--theta-d-deg", type=deg, help="wanted angle, deg")
    p.add_argument(
        "--g-p", type=real(0.0, unit="m/s^2"), help="in-plane gravity at the pivoting pose, "
        "m/s^2 (>= 0)"
    )  # fmt: skip
    p.add_argument("--alpha-deg", type=deg, help="angle between gravity and gripper (eq. 1), deg")
    p.add_argument("--method", choices=METHODS, default="refine", help="solver (default refine)")
    p.add_argument(
        "--d-set",
        type=real_list(0.0, unit="m"),
        help="allowed finger distances, m, comma-separated, each 0 <= d < d0 "
        "(default the paper's 0.0171,0.0175,0.0179,0.0183,0.0187)",
    )
    p.add_argument(
        "--d-range",
        type=span(0.0, unit="m", max_n=MAX_D),
        metavar="LO:HI[:N]",
        help="continuous finger distance range, m, searched at N values (default 9)",
    )
    p.add_argument(
        "--omega-max",
        type=real(0.0, lo_open=True, unit="rad/s"),
        default=21.0,
        help="largest |omega0|, rad/s, > 0 (21)",
    )
    p.add_argument(
        "--delta-deg",
        type=real(0.0, 180.0, lo_open=True, unit="deg"),
        default=math.degrees(0.05),
        help="tolerance on the rest angle, deg, in (0, 180] (default 2.865 = 0.05 rad)",
    )
    p.add_argument(
        "--grid-step",
        type=real(0.0, lo_open=True, unit="rad/s"),
        help="omega0 grid spacing, rad/s, > 0 (grid 0.05, refine and robust 1.5)",
    )
    p.add_argument(
        "--samples",
        type=integer(1, MAX_SAMPLES),
        help=f"Monte Carlo samples per candidate, 1..{MAX_SAMPLES} (robust only; default 64)",
    )
    p.add_argument(
        "--seed",
        type=integer(0, 2**32 - 1),
        help="random seed, 0..2^32-1 (robust, qlearning; default 0)",
    )
    add_object_options(p)
    p.add_argument("--json", action="store_true", help="print the action as JSON")
    return p


def _task(args) -> dict[str, float]:
    """g_p (m/s^2) and the angles in deg, from the options and ``--scenario``."""
    vals = dict(
        g_p=args.g_p, alpha=args.alpha_deg, theta0=args.theta0_deg, theta_d=args.theta_d_deg
    )
    if args.scenario:
        defaults = dict(
            zip(("g_p", "alpha", "theta0", "theta_d"), SCENARIOS[args.scenario], strict=True)
        )
        vals = {k: defaults[k] if v is None else v for k, v in vals.items()}
    flags = {
        "g_p": "--g-p",
        "alpha": "--alpha-deg",
        "theta0": "--theta0-deg",
        "theta_d": "--theta-d-deg",
    }
    missing = [flags[k] for k, v in vals.items() if v is None]
    if missing:
        raise UsageError(missing[0], f"missing {', '.join(missing)} (or --scenario)")
    return vals


def _method_options(args) -> dict:
    """The solve_action keywords of the method-specific options that were given."""
    out = {}
    for flag, (key, methods) in _METHOD_OPTIONS.items():
        value = getattr(args, flag[2:].replace("-", "_"))
        if value is None:
            continue
        if args.method not in methods:
            raise UsageError(
                flag, f"does not apply to --method {args.method} (only to {', '.join(methods)})"
            )
        out[key] = value
    return out


def run(args) -> int:
    vals = _task(args)
    values = object_values(args)  # every input is checked before JAX is imported
    d0 = float(values["d0"])
    if args.d_set is not None:
        check_d("--d-set", args.d_set, d0)
    if args.d_range is not None:
        check_d("--d-range", args.d_range[:2], d0)
    if args.d_set is not None and args.d_range is not None:
        raise UsageError("--d-range", "give either --d-set or --d-range, not both")
    if args.d_set is None and args.d_range is None:
        from jaxpivot.pivot._param_values import PAPER_FINGER_DISTANCES

        try:
            check_d("--d-set", PAPER_FINGER_DISTANCES, d0)
        except UsageError as exc:
            raise UsageError(
                "--param", f"d0 = {d0:g} m: the default --d-set fails: {exc}"
            ) from None
    options = _method_options(args)
    from jaxpivot.action.solve import solve_action
    from jaxpivot.pivot.params import ObjectParams

    act = solve_action(
        ObjectParams(**values),
        math.radians(vals["theta0"]),
        math.radians(vals["theta_d"]),
        vals["g_p"],
        math.radians(vals["alpha"]),
        method=args.method,
        d_set=args.d_set,
        d_range=None if args.d_range is None else args.d_range[:2],
        n_d=9 if args.d_range is None else args.d_range[2],
        omega_max=args.omega_max,
        delta=math.radians(args.delta_deg),
        **options,
    )
    if args.json:
        print(to_json(act.to_dict()))
    else:
        print(format_action(act))
    if not act.feasible:
        print(f"jaxpivot action: infeasible: {act.reason}", file=sys.stderr)
        return 1
    return 0


def format_action(act) -> str:
    """Human-readable lines for an Action (SI units, the rest angle also in degrees)."""
    theta_deg = math.degrees(act.theta_f) if math.isfinite(act.theta_f) else None
    error_deg = math.degrees(act.error) if math.isfinite(act.error) else None
    lines = [
        f"method        {act.method}",
        f"feasible      {act.feasible}",
        f"d             {fmt(act.d, '.5f', 'm')}",
        f"omega0        {fmt(act.omega0, '+.4f', 'rad/s')}",
        f"theta_f       {fmt(act.theta_f, '+.6f', 'rad')} ({fmt(theta_deg, '+.3f', 'deg')}), "
        f"error {fmt(error_deg, '+.4f', 'deg')}",
        f"margin        {fmt(act.margin, '.4f', 'rad/s')}, success interval "
        f"{fmt_interval(*act.interval, unit='rad/s')}",
    ]
    if act.success_probability is not None:
        lines.append(f"P(success)    {fmt(act.success_probability, '.3f')} (Monte Carlo)")
    if act.episodes is not None:
        i = act.info
        lines.append(
            f"episodes      {act.episodes} (first success at {i.get('episodes_to_first_success')}, "
            f"stable from {i.get('episodes_to_stable')}; {i.get('wall_time', 0) * 1e3:.1f} ms)"
        )
    return "\n".join(lines)
