"""Benchmark: friction fitting (jaxpivot.fit.estimation) against scipy least_squares on rest_angle.

Run:  .venv/bin/python benchmarks/fitting.py [--repeats 5] [--quick]

Problems: synthetic logs from the paper's object (``simulate_trials`` defaults: |omega0| 8-21
rad/s, the paper's five finger distances, g_p 0-9.81 m/s^2, alpha anywhere, 2 deg noise), fitted
for (mu, sigma_k) from a wrong start (mu x1.5, sigma_k x0.7), linear loss.

* ours, single log: ``fit_friction`` with its defaults (coarse grid of starts, soft_l1 first
  pass, 3 starts, LM with forward-mode Jacobians), for 8, 100 and 10,000 trials;
* ours, batch: ``fit_friction_batch`` of 1000 objects x 8 trials in one call (LM from the start);
* ours, ``init="start"``: LM from the start only (no grid, one start), like the baseline;
* baseline: ``scipy.optimize.least_squares`` (trust-region reflective, 2-point finite
  differences, same log parameters and start), calling ``rest_angle`` for the residuals, for 8
  and 100 trials, and object by object for the batch (50 objects timed, scaled to 1000).

Times are warm medians over ``--repeats`` runs (the first call, which compiles the swing
kernels once per process, is reported apart); ratio = baseline / ours. Errors are the worse
relative error of mu and sigma_k against the truth.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np


def timed(fn, repeats):
    t0 = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, first, float(np.median(times))


def scipy_fit(trials, start):
    from scipy.optimize import least_squares

    from jaxpivot.pivot.dynamics import rest_angle

    conds = trials.arrays()[:5]

    def resid(z):
        p = start.replace(mu=float(np.exp(z[0])), sigma_k=float(np.exp(z[1])))
        return np.asarray(rest_angle(p, *conds)) - trials.theta_f

    z0 = np.log([start.mu, start.sigma_k])
    sol = least_squares(resid, z0, method="trf", diff_step=1e-6)
    return np.exp(sol.x), sol.nfev


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="skip the 10,000-trial case")
    args = ap.parse_args()

    from jaxpivot.errors import FitWarning
    from jaxpivot.fit.estimation import fit_friction, fit_friction_batch
    from jaxpivot.fit.trials import simulate_trials
    from jaxpivot.pivot.params import ObjectParams

    warnings.simplefilter("ignore", FitWarning)
    true = ObjectParams.paper()
    start = true.replace(mu=true.mu * 1.5, sigma_k=true.sigma_k * 0.7)
    err = lambda mu, sk: max(abs(mu / true.mu - 1), abs(sk / true.sigma_k - 1))  # noqa: E731

    rows = []
    for n in (8, 100) + (() if args.quick else (10_000,)):
        trials = simulate_trials(true, n, seed=n)
        reps = args.repeats if n <= 100 else max(1, args.repeats // 2)
        res, first, ours = timed(lambda t=trials: fit_friction(t, start), reps)
        row = dict(
            case=f"{n} trials",
            first=first,
            ours=ours,
            err=err(res.params.mu, res.params.sigma_k),
            iters=res.n_iter,
        )
        if n <= 100:
            (p, nfev), _, base = timed(lambda t=trials: scipy_fit(t, start), reps)
            row.update(base=base, base_err=err(*p), nfev=nfev)
        rows.append(row)
        if n <= 100:  # ours without the grid and multi-start (like the baseline: LM from start)
            res, first, ours = timed(lambda t=trials: fit_friction(t, start, init="start"), reps)
            rows.append(
                dict(
                    row,
                    case=f"{n} trials, init=start",
                    first=first,
                    ours=ours,
                    err=err(res.params.mu, res.params.sigma_k),
                    iters=res.n_iter,
                )
            )
    batch = simulate_trials(true, 8, seed=1, batch=1000)
    res, first, ours = timed(lambda: fit_friction_batch(batch, start), max(1, args.repeats // 2))
    e = np.maximum(abs(res.params.mu / true.mu - 1), abs(res.params.sigma_k / true.sigma_k - 1))
    row = dict(
        case="1000 objects x 8 (batch)",
        first=first,
        ours=ours,
        err=float(np.median(e)),
        iters=int(res.n_iter.max()),
    )
    # baseline: scipy object by object on the first 50, scaled to 1000
    t0 = time.perf_counter()
    errs = []
    for i in range(50):
        one = type(batch)(*(a[i] for a in batch.arrays()))
        p, _ = scipy_fit(one, start)
        errs.append(err(*p))
    row.update(base=(time.perf_counter() - t0) * 20, base_err=float(np.median(errs)), nfev="-")
    rows.append(row)

    print(
        f"{'case':26s} {'ours warm s':>11s} {'1st call s':>10s} {'scipy s':>9s} {'ratio':>6s}"
        f" {'err ours':>9s} {'err scipy':>9s}  notes"
    )
    for r in rows:
        base = f"{r['base']:9.3f}" if "base" in r else f"{'-':>9s}"
        ratio = f"{r['base'] / r['ours']:6.1f}" if "base" in r else f"{'-':>6s}"
        berr = f"{100 * r['base_err']:8.2f}%" if "base" in r else f"{'-':>9s}"
        note = f"LM iterations {r['iters']}" + (f", scipy nfev {r['nfev']}" if "nfev" in r else "")
        if "batch" in r["case"]:
            note = f"LM iterations <= {r['iters']}; err = median; scipy: 50 objects x 20"
        print(
            f"{r['case']:26s} {r['ours']:11.3f} {r['first']:10.2f} {base} {ratio}"
            f" {100 * r['err']:8.2f}% {berr}  {note}"
        )


if __name__ == "__main__":
    main()
