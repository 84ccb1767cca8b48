"""``jaxpivot fit TRIALS.csv``: friction coefficients from a trial log.

Prints the coefficients with standard errors and a residual table (or JSON with ``--json``);
``--plot DIR`` writes predicted-vs-measured and residual figures. Exit codes: 0 ok, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

from jaxpivot.errors import FitWarning, InvalidInputError


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "fit",
        help="fit friction coefficients to logged pivoting trials",
        description="Fit friction coefficients (mu, sigma_k, ...) to a trial log (CSV or JSON "
        "lines; columns theta0, omega0, d, g_p, alpha, theta_f in rad and SI, or *_deg forms).",
    )
    p.add_argument("trials", help="trial log (.csv, .jsonl)")
    p.add_argument(
        "--object",
        default="paper",
        help="object: 'paper' or a JSON file of ObjectParams fields (SI); its "
        "coefficients are the starting guess (default: paper)",
    )
    p.add_argument(
        "--fit",
        default="mu,sigma_k",
        help="comma-separated fields to fit: mu, sigma_k, sigma_k_static, transmission",
    )
    p.add_argument("--loss", default="linear", choices=("linear", "huber", "soft_l1", "cauchy"))
    p.add_argument("--f-scale-deg", type=float, default=4.0, help="robust loss scale, deg")
    p.add_argument(
        "--noise-deg",
        type=float,
        default=None,
        help="known measurement noise, deg (default: estimated from residuals)",
    )
    p.add_argument("--max-iter", type=int, default=50)
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.add_argument("--plot", metavar="DIR", default=None, help="write figures to DIR")
    return p


def _load_object(spec: str):
    from jaxpivot.pivot.params import PARAM_FIELDS, ObjectParams

    if spec == "paper":
        return ObjectParams.paper()
    path = Path(spec)
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise InvalidInputError(f"cannot read object file {spec!r}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise InvalidInputError(f"object file {spec!r} is not JSON: {exc.msg}") from None
    unknown = sorted(set(data) - set(PARAM_FIELDS))
    if unknown:
        raise InvalidInputError(
            f"object file {spec!r}: unknown field(s) {unknown}; allowed {PARAM_FIELDS}"
        )
    try:
        return ObjectParams(**data)
    except TypeError as exc:
        raise InvalidInputError(f"object file {spec!r}: {exc}") from None


def _plot(res, trials, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    meas, pred = np.degrees(trials.theta_f), np.degrees(res.predicted)
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.plot(meas, pred, "o")
    lim = [min(meas.min(), pred.min()), max(meas.max(), pred.max())]
    ax.plot(lim, lim, "k--", lw=1)
    ax.set(xlabel="measured theta_f (deg)", ylabel="predicted theta_f (deg)", title="fit")
    f1 = out_dir / "predicted_vs_measured.png"
    fig.tight_layout()
    fig.savefig(f1, dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.axhline(0, color="k", lw=1)
    ax.stem(np.arange(1, len(meas) + 1), np.degrees(res.residuals))
    ax.set(xlabel="trial", ylabel="residual, model - measured (deg)")
    f2 = out_dir / "residuals.png"
    fig.tight_layout()
    fig.savefig(f2, dpi=120)
    plt.close(fig)
    return [str(f1), str(f2)]


def run(args) -> int:
    from jaxpivot.errors import JaxPivotError
    from jaxpivot.fit.estimation import _value, fit_friction
    from jaxpivot.fit.trials import load_trials
    from jaxpivot.pivot.dynamics import Regime

    try:
        params = _load_object(args.object)
        trials = load_trials(args.trials, params)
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
    except JaxPivotError as exc:
        print(f"jaxpivot fit: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError) else 1
    figures = _plot(res, trials, Path(args.plot)) if args.plot else []
    names = [Regime(int(c)).name for c in res.regimes]
    if args.json:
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
                    "predicted": float(p),
                    "residual": float(r),
                    "regime": g,
                }
                for i, (m, p, r, g) in enumerate(
                    zip(trials.theta_f, res.predicted, res.residuals, names, strict=True)
                )
            ],
            "figures": figures,
        }
        print(json.dumps(doc, indent=2))
        return 0
    print(
        f"fit of {len(trials)} trials ({args.loss} loss), converged={res.converged} "
        f"in {res.n_iter} iterations, residual scale {np.degrees(res.sigma):.3g} deg"
    )
    for n in res.fit:
        v, s = float(_value(res.params, n)), res.stderr[n]
        rel = f"({100 * s / v:.2g} %)" if np.isfinite(s) and v else "(not identified)"
        print(f"  {n:15s} = {v:.6g} +- {s:.3g} {rel}")
    print(f"\n{'row':>4} {'theta_f deg':>12} {'predicted':>10} {'residual':>9}  regime")
    for i in range(len(trials)):
        print(
            f"{i + 1:4d} {np.degrees(trials.theta_f[i]):12.3f} {np.degrees(res.predicted[i]):10.3f}"
            f" {np.degrees(res.residuals[i]):9.3f}  {names[i]}"
        )
    for w in res.warnings:
        print(f"warning: {w}")
    for f in figures:
        print(f"wrote {f}")
    return 0
