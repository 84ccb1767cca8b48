"""``jaxpivot fit TRIALS.csv``: friction coefficients from a trial log.

Prints the coefficients with standard errors and a residual table (or JSON with ``--json``);
``--plot DIR`` writes predicted-vs-measured and residual figures. Exit codes: 0 ok, 2 bad input,
and 2 for a fit whose residuals no angle measurement can explain (a log in degrees in the radian
columns: its warning says the fit is meaningless); ``--force`` prints such a fit anyway (exit 0).
"""

from __future__ import annotations

import argparse
import json
import sys
import types
import warnings
from pathlib import Path

import numpy as np

from jaxpivot.cli._common import UsageError, fmt, integer, path_arg, real, to_json
from jaxpivot.errors import FitWarning, InvalidInputError
from jaxpivot.fit.limits import MAX_ITER


def _fit_names(text: str) -> tuple[str, ...]:
    """An argparse ``type`` for ``--fit``: distinct names from FITTABLE."""
    from jaxpivot.pivot._param_values import FRICTION as FITTABLE  # (without JAX)

    names = tuple(v.strip() for v in text.split(",") if v.strip())
    bad = [n for n in names if n not in FITTABLE]
    if bad or not names or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected distinct comma-separated names from {', '.join(FITTABLE)}"
        )
    return names


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "fit",
        help="fit friction coefficients to logged pivoting trials",
        description="Fit friction coefficients (mu, sigma_k, ...) to a trial log (CSV or JSON "
        "lines; columns theta0, omega0, d, g_p, alpha, theta_f in rad and SI, or *_deg forms; "
        "stop-model trials give t_brake, v_perp [, v_radial, omega_g] instead of omega0).",
    )
    p.add_argument("trials", help="trial log (.csv, .jsonl), or the name of a log shipped with "
                   "jaxpivot (trials: 40 simulated swings of exp2's object)")
    p.add_argument(
        "--object",
        default="paper",
        help="object: 'paper' or a JSON file of ObjectParams fields (SI); its "
        "coefficients are the starting guess (default: paper)",
    )
    p.add_argument(
        "--fit",
        type=_fit_names,
        default=("mu", "sigma_k"),
        help="comma-separated fields to fit: mu, sigma_k, sigma_k_static, transmission "
        "(default mu,sigma_k)",
    )
    p.add_argument("--loss", default="linear", choices=("linear", "huber", "soft_l1", "cauchy"))
    p.add_argument(
        "--f-scale-deg",
        type=real(0.0, 180.0, lo_open=True, unit="deg"),
        default=4.0,
        help="robust loss scale, deg, in (0, 180] (default 4)",
    )
    p.add_argument(
        "--noise-deg",
        type=real(0.0, 180.0, lo_open=True, unit="deg"),
        default=None,
        help="known measurement noise, deg, in (0, 180] (default: estimated from residuals)",
    )
    p.add_argument(
        "--max-iter", type=integer(1, MAX_ITER), default=50,
        help=f"Levenberg-Marquardt iterations, 1..{MAX_ITER} (default 50)",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.add_argument("--plot", metavar="DIR", default=None,
                   type=path_arg, help="write figures to DIR")
    p.add_argument("--force", action="store_true",
                   help="print a fit whose residuals no angle measurement explains (RMS above "
                   "180 deg, e.g. a log in degrees in the radian columns) instead of refusing "
                   "it with exit 2")
    return p


def _object_values(spec: str) -> dict:
    """The field values of ObjectParams.paper() or of a JSON object file (every field but the
    optional sigma_k_static and transmission, SI units), checked as ObjectParams checks them
    but without JAX; errors name ``--object``."""
    from jaxpivot.pivot._param_values import FIELDS, PAPER_VALUES, check_values

    if spec == "paper":
        return dict(PAPER_VALUES)
    try:
        data = json.loads(Path(spec).read_text())
    except OSError as exc:
        raise UsageError("--object", f"cannot read {spec!r}: {exc.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UsageError("--object", f"{spec!r} is not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise UsageError("--object", f"{spec!r} must hold a JSON object of {FIELDS}")
    unknown = sorted(set(data) - set(FIELDS))
    missing = [f for f in FIELDS[:6] if f not in data]  # the fields without a default
    if unknown or missing:
        what = (f"unknown field(s) {unknown}" if unknown else "") + (
            f"{', ' if unknown else ''}missing field(s) {missing}" if missing else ""
        )
        raise UsageError(
            "--object",
            f"{spec!r}: {what}; fields {', '.join(FIELDS)} (the last two optional)",
        )
    for name, value in data.items():
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok and not (value is None and name == "sigma_k_static"):
            raise UsageError("--object", f"{spec!r}: {name} must be a number (SI), got {value!r}")
    try:
        return check_values(data)
    except InvalidInputError as exc:
        raise UsageError("--object", f"{spec!r}: {exc}") from None


def _figure(size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _plot(res, trials, out_dir: Path) -> list[str]:
    """predicted_vs_measured.png and residuals.png (degrees) in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    meas, pred = np.degrees(trials.theta_f), np.degrees(res.predicted)
    fig, ax = _figure((4.5, 4.5))
    ax.plot(meas, pred, "o")
    lim = [np.nanmin([meas.min(), pred.min()]), np.nanmax([meas.max(), pred.max()])]
    ax.plot(lim, lim, "k--", lw=1)
    ax.set(xlabel="measured theta_f (deg)", ylabel="predicted theta_f (deg)", title="fit")
    f1 = out_dir / "predicted_vs_measured.png"
    fig.tight_layout()
    fig.savefig(f1, dpi=120)
    fig, ax = _figure((6, 3.5))
    ax.axhline(0, color="k", lw=1)
    ax.stem(np.arange(1, len(meas) + 1), np.degrees(res.residuals))
    ax.set(xlabel="trial", ylabel="residual, model - measured (deg)")
    f2 = out_dir / "residuals.png"
    fig.tight_layout()
    fig.savefig(f2, dpi=120)
    return [str(f1), str(f2)]


def _log_path(text: str) -> Path:
    """The trial log ``text`` names: an existing file, else a bare name (no folder, no suffix)
    of a shipped log (:func:`jaxpivot.resources.trial_log_file`), else the path as typed (its
    reader then says it is missing)."""
    path = Path(text)
    if path.exists() or path.suffix or path.parent != Path("."):
        return path
    from jaxpivot.resources import trial_log_file

    return trial_log_file(text)


def _fit(args):
    """(trials, FitResult) for the options; FitWarnings are kept in the result, not raised."""
    from jaxpivot.fit.trials import load_trials

    if args.plot and Path(args.plot).exists() and not Path(args.plot).is_dir():
        raise UsageError("--plot", f"{args.plot!r} is a file, not a folder")
    log = _log_path(args.trials)
    load_trials(log)  # the log's own errors (unreadable, columns, numbers) before JAX's import
    values = _object_values(args.object)
    trials = load_trials(log, types.SimpleNamespace(d0=values["d0"]))  # also d < the d0
    from jaxpivot.fit.estimation import fit_friction
    from jaxpivot.pivot.params import ObjectParams

    params = ObjectParams(**values)
    noise = None if args.noise_deg is None else float(np.deg2rad(args.noise_deg))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        res = fit_friction(
            trials,
            params,
            fit=args.fit,
            loss=args.loss,
            f_scale=float(np.deg2rad(args.f_scale_deg)),
            noise_std=noise,
            max_iter=args.max_iter,
        )
    return trials, res


def _json(args, res, trials, names, figures) -> str:
    from jaxpivot.fit.estimation import _value

    fin = lambda v: float(v) if np.isfinite(v) else None  # noqa: E731
    doc = {
        "coefficients": {
            n: {"value": float(_value(res.params, n)), "stderr": fin(res.stderr[n])}
            for n in res.fit
        },
        "covariance": [[fin(v) for v in row] for row in res.covariance],
        "converged": res.converged,
        "n_iter": res.n_iter,
        "cost": res.cost,
        "sigma_rad": fin(res.sigma),
        "loss": args.loss,
        "warnings": list(res.warnings),
        "trials": [
            {
                "row": i + 1,
                "theta_f": float(m),
                "predicted": fin(p),
                "residual": fin(r),
                "regime": g,
            }  # fmt: skip
            for i, (m, p, r, g) in enumerate(
                zip(trials.theta_f, res.predicted, res.residuals, names, strict=True)
            )
        ],
        "figures": figures,
    }
    return to_json(doc)


def _tables(args, res, trials, names) -> str:
    from jaxpivot.fit.estimation import _value

    lines = [
        f"fit of {len(trials)} trials ({args.loss} loss), converged={res.converged} "
        f"in {res.n_iter} iterations, residual scale {fmt(np.degrees(res.sigma), '.3g', 'deg')}"
    ]
    for n in res.fit:
        v, s = float(_value(res.params, n)), res.stderr[n]
        rel = f"({100 * s / v:.2g} %)" if np.isfinite(s) and v else "(not identified)"
        lines.append(f"  {n:15s} = {v:.6g} +- {fmt(s, '.3g')} {rel}")
    lines.append(f"\n{'row':>4} {'theta_f deg':>12} {'predicted':>10} {'residual':>9}  regime")
    deg = lambda x: np.degrees(x) if np.isfinite(x) else None  # noqa: E731
    for i in range(len(trials)):
        lines.append(
            f"{i + 1:4d} {fmt(deg(trials.theta_f[i]), '12.3f')} "
            f"{fmt(deg(res.predicted[i]), '10.3f'):>10} {fmt(deg(res.residuals[i]), '9.3f'):>9}"
            f"  {names[i]}"
        )
    return "\n".join(lines)


def _refuse_meaningless(res) -> None:
    """InvalidInputError for a fit whose RMS residual exceeds ``IMPLAUSIBLE_RMS`` (its warning
    says the fit is meaningless), naming ``--force``; nothing is printed or written."""
    from jaxpivot.fit.fitresult import _implausible

    msg = _implausible(np.asarray(res.residuals, float), np.ones(len(res.residuals)))
    if msg is not None:
        raise InvalidInputError(f"{msg} (pass --force to print this fit anyway)")


def run(args) -> int:
    trials, res = _fit(args)
    from jaxpivot.pivot.dynamics import Regime  # (after the inputs are read: it imports JAX)

    if not args.force:
        _refuse_meaningless(res)
    figures = _plot(res, trials, Path(args.plot)) if args.plot else []
    names = [Regime(int(c)).name for c in res.regimes]
    print(
        _json(args, res, trials, names, figures) if args.json else _tables(args, res, trials, names)
    )
    for w in res.warnings:  # every warning of the fit, on stderr in both modes
        print(f"jaxpivot fit: warning: {w}", file=sys.stderr)
    if not args.json:
        for f in figures:
            print(f"wrote {f}")
    return 0
