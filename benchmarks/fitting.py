"""Benchmark: friction fitting (jaxpivot.fit.estimation) against scipy least_squares on rest_angle.

Run:  .venv/bin/python benchmarks/fitting.py [--repeats 5] [--quick] [--no-optimistix]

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

* optimistix (issue 12; optional, ``pip install optimistix`` or the ``bench`` extra):
  ``optimistix.LevenbergMarquardt`` on the same residuals (``swing_core`` at the fit's
  integrator settings, log parameters, same start, linear loss), jitted, ``jax.vmap``-ed over
  the objects for the batch; Cauchy termination at rtol = atol = 1e-6 (a step of about 1e-5 in
  log space, as our ``xtol``), at most 50 steps (our ``max_iter``). Compared with ours at
  ``init="start"``: time, iterations (median / max) and the largest relative difference of the
  fitted coefficients; "cost >" counts problems where one ends with a cost 1e-6 above the other.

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


def optimistix_fitter(start, opts, *, batched):
    """A jitted optimistix LM fit of (mu, sigma_k) from ``start``: (z0, conds, meas) -> (z,
    steps, result code); vmapped over a leading object axis when ``batched``. None if absent."""
    try:
        import optimistix as optx
    except ImportError:
        return None
    import jax
    import jax.numpy as jnp

    from jaxpivot.pivot.dynamics import swing_core

    def resid(z, data):
        conds, meas = data
        e = jnp.exp(z)
        return swing_core(start.replace(mu=e[0], sigma_k=e[1]), *conds, **opts).theta_f - meas

    solver = optx.LevenbergMarquardt(rtol=1e-6, atol=1e-6)

    def one(z0, conds, meas):
        sol = optx.least_squares(resid, solver, z0, args=(conds, meas), max_steps=50,
                                 throw=False)
        return sol.value, sol.stats["num_steps"], sol.result._value

    return jax.jit(jax.vmap(one) if batched else one)


def optimistix_rows(trials_list, batch, start, repeats):
    """Ours (init="start") vs optimistix on the single logs and the batch, same run."""
    import jax
    import jax.numpy as jnp

    from jaxpivot.fit.estimation import OPTIONS, fit_friction, fit_friction_batch

    rows = []
    z0 = np.log([start.mu, start.sigma_k])
    for name, trials, batched in [*((f"{len(t)} trials", t, False) for t in trials_list),
                                  ("1000 objects x 8 (batch)", batch, True)]:
        fitter = optimistix_fitter(start, OPTIONS, batched=batched)
        with jax.enable_x64(True):
            conds = tuple(jnp.asarray(a) for a in trials.arrays()[:5])
            meas = jnp.asarray(trials.theta_f)
            zz = jnp.asarray(np.broadcast_to(z0, (*trials.shape[:-1], 2)))

            def run(fitter=fitter, zz=zz, conds=conds, meas=meas):
                return [np.asarray(o) for o in jax.block_until_ready(fitter(zz, conds, meas))]

            reps = repeats if not batched else max(2, repeats // 2)
            (z, steps, code), first, t_opt = timed(run, reps)
            ours = fit_friction_batch if batched else fit_friction
            res, _, t_ours = timed(lambda ours=ours, t=trials: ours(t, start, init="start"), reps)
            ref = np.stack([np.asarray(res.params.mu), np.asarray(res.params.sigma_k)], -1)
            rel = np.abs(np.exp(z) / ref - 1).reshape(-1, 2).max(-1)
            cost_opt, cost_ours = (_costs(start, zc, conds, meas) for zc in (z, np.log(ref)))
        rows.append(dict(case=name, ours=t_ours, opt=t_opt, first=first,
                         it_ours=np.atleast_1d(res.n_iter), it_opt=np.atleast_1d(steps),
                         failed=int(np.sum(np.atleast_1d(code) != 0)), rel=rel,
                         opt_worse=int(np.sum(cost_opt > cost_ours * (1 + 1e-6))),
                         ours_worse=int(np.sum(cost_ours > cost_opt * (1 + 1e-6)))))
    return rows


def _costs(start, z, conds, meas):
    """1/2 sum r^2 (rad^2) per problem at log parameters z (..., 2), the fit's model."""
    import jax
    import jax.numpy as jnp

    from jaxpivot.fit.estimation import OPTIONS
    from jaxpivot.pivot.dynamics import swing_core

    def one(zc, c, m):
        p = start.replace(mu=jnp.exp(zc[0]), sigma_k=jnp.exp(zc[1]))
        return 0.5 * jnp.sum((swing_core(p, *c, **OPTIONS).theta_f - m) ** 2)

    flat = lambda a: jnp.reshape(jnp.asarray(a), (-1, meas.shape[-1]))  # noqa: E731
    return np.asarray(jax.vmap(one)(jnp.reshape(z, (-1, 2)), tuple(flat(c) for c in conds),
                                    flat(meas)))


def print_optimistix(rows) -> None:
    print("\nLevenberg-Marquardt: ours (init='start') vs optimistix.LevenbergMarquardt")
    print(f"{'case':26s} {'ours s':>8s} {'optx s':>8s} {'optx/ours':>9s} {'optx 1st s':>10s}"
          f" {'iters ours':>10s} {'iters optx':>10s} {'rel diff med/max':>16s}"
          f" {'cost >: optx/ours':>17s} {'optx unconverged':>16s}")
    for r in rows:
        it = lambda a: f"{int(np.median(a))}/{int(np.max(a))}"  # noqa: E731
        print(f"{r['case']:26s} {r['ours']:8.3f} {r['opt']:8.3f} {r['opt'] / r['ours']:9.1f}"
              f" {r['first']:10.1f} {it(r['it_ours']):>10s} {it(r['it_opt']):>10s}"
              f" {np.median(r['rel']):7.1e}/{np.max(r['rel']):<8.1e}"
              f" {r['opt_worse']:>8d}/{r['ours_worse']:<8d} {r['failed']:>16d}")
    print("iterations: median/max; optx 1st = its compile + first call; rel diff = the larger "
          "relative difference of mu, sigma_k between the two fits; cost > = problems where that "
          "fit ends with a cost 1e-6 above the other's.")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="skip the 10,000-trial case")
    ap.add_argument("--no-optimistix", action="store_true",
                    help="skip the optimistix comparison (slow: minutes for the batch)")
    ap.add_argument("--optimistix-only", action="store_true", help="only that comparison")
    args = ap.parse_args()

    from jaxpivot.errors import FitWarning
    from jaxpivot.fit.estimation import fit_friction, fit_friction_batch
    from jaxpivot.fit.synthetic import simulate_trials
    from jaxpivot.pivot.params import ObjectParams

    warnings.simplefilter("ignore", FitWarning)
    true = ObjectParams.paper()
    start = true.replace(mu=true.mu * 1.5, sigma_k=true.sigma_k * 0.7)
    err = lambda mu, sk: max(abs(mu / true.mu - 1), abs(sk / true.sigma_k - 1))  # noqa: E731

    optx_rows = None
    if not args.no_optimistix:
        if optimistix_fitter(start, {}, batched=False) is None:
            print("note: optimistix is not installed (pip install optimistix, or the 'bench' "
                  "extra): its comparison is skipped")
        else:
            logs = [simulate_trials(true, n, seed=n) for n in (8, 100)]
            optx_rows = optimistix_rows(logs, simulate_trials(true, 8, seed=1, batch=1000),
                                        start, args.repeats)
            if args.optimistix_only:
                print_optimistix(optx_rows)
                return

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

    if optx_rows is not None:
        print_optimistix(optx_rows)


if __name__ == "__main__":
    main()
