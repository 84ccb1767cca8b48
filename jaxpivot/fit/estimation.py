"""Friction coefficients from logged trials (paper sec. IV-C): nonlinear least squares.

The measured rest angles theta_f are fitted by the model's, each trial by its kind's model
(``jaxpivot.fit._predict``; a log may mix both): an impulsive trial (``omega0``) by
``swing_core``; a stop-model trial (``t_brake``, ``v_perp``, ...) by ``stop_core`` in a gripper
braking along a line to rest, which models the stop's velocity transfer itself (``transmission``
plays no part there). Fitted: any of the ``ObjectParams`` fields ``mu``, ``sigma_k``,
``sigma_k_static``, ``transmission``, by
Levenberg-Marquardt on their logarithms (positivity), forward-mode Jacobians through the
rollout, an optional robust loss by IRLS weights, a coarse grid of starting points, and the
covariance ``s^2 (J^T W J)^-1`` mapped back from log space (delta method). Many objects or
bootstrap resamples are fitted in one batched call (``fit_friction_batch``, ``bootstrap``).

Identifiability: in the CREEP regime theta_f = theta* with G sin(theta* + alpha) = sigma_k (d0-d),
independent of mu and transmission; STATIC trials depend on nothing; sigma_k_static changes
theta_f only through the stick-or-reverse decision at a stop (a step, zero gradient);
stop-model trials do not depend on transmission. Such
coefficients get an infinite standard error and a :class:`~jaxpivot.errors.FitWarning`.
"""

from __future__ import annotations

import warnings
from typing import Any, NamedTuple

import numpy as np

import jaxpivot._checks as _checks
from jaxpivot._x64 import x64
from jaxpivot.errors import FitWarning, InvalidInputError
from jaxpivot.fit import _lm
from jaxpivot.fit.fitresult import _FIELDS, BatchFitResult, FitResult, Solution, _value, finish
from jaxpivot.fit.limits import MAX_ITER, MAX_RESAMPLES
from jaxpivot.fit.trials import Trials, load_trials
from jaxpivot.pivot.params import ObjectParams

FITTABLE = _lm.FITTABLE  # the fields a fit may estimate
_GRID_SPAN = {  # factors around the start spanned by the coarse grid
    "mu": (0.1, 10.0),
    "sigma_k": (0.1, 10.0),
    "sigma_k_static": (0.2, 5.0),
    "transmission": (0.5, 1.5),
}
_GRID_POINTS = {1: 17, 2: 9, 3: 5, 4: 4}
_GRID_TRIALS = 256  # the grid search uses at most this many trials (evenly spaced)
OPTIONS = dict(rtol=1e-4, max_steps=200)  # integrator settings used by the fit (normal swings
# take <= 20 steps at this tolerance; the cap bounds the cost of a rare stuck lane)


def check_fit(fit) -> tuple:
    """Validate the names to fit (a sequence or a comma-separated string)."""
    if isinstance(fit, str):
        fit = tuple(s.strip() for s in fit.split(",") if s.strip())
    fit = tuple(fit)
    bad = [n for n in fit if n not in FITTABLE]
    if bad or not fit or len(set(fit)) != len(fit):
        raise InvalidInputError(f"fit must be distinct names from {FITTABLE}, got {fit!r}")
    return fit


def prepare(params: ObjectParams, fit: tuple, B: int):
    """Base fields as a dict of (B,) float arrays (None kept), and the start z0 (B, k)."""
    if not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be an ObjectParams, got {type(params).__name__}")
    if "sigma_k_static" in fit and params.sigma_k_static is None:
        params = params.replace(sigma_k_static=params.sigma_k)
    base = {}
    for f in _FIELDS:
        v = getattr(params, f)
        if v is None:
            base[f] = None
            continue
        v = np.asarray(v, float).reshape(-1)
        if v.size not in (1, B):
            raise InvalidInputError(f"params.{f} has {v.size} values for {B} problems")
        base[f] = np.broadcast_to(v, (B,)).copy()
    for n in fit:
        if not np.all(base[n] > 0):
            raise InvalidInputError(f"the starting {n} must be > 0 to be fitted, got {base[n]!r}")
    z0 = np.stack([np.log(base[n]) for n in fit], axis=1)
    return base, z0


def _grid_start(z0, data: _lm.Data, prob: _lm.Problems, fit, n_starts):
    """The n_starts best points of a coarse log grid around each start: (B * n_starts, k)."""
    B, k = z0.shape
    axes = [np.log(np.geomspace(*_GRID_SPAN[n], _GRID_POINTS[k])) for n in fit]
    offs = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, k)
    offs = np.concatenate([np.zeros((1, k)), offs])  # the start itself comes first
    n = data.meas.shape[1]
    if n > _GRID_TRIALS:
        sub = np.unique(np.linspace(0, n - 1, _GRID_TRIALS).round().astype(int))
        data = data._replace(conds=tuple(c[:, sub] for c in data.conds), meas=data.meas[:, sub])
        prob = prob._replace(mask=prob.mask[:, sub])
    zs = z0[:, None, :] + offs[None]
    costs = _lm.grid_costs(zs, data, prob, fit=fit, **OPTIONS)
    # ties (a coefficient the data do not see) go to the point nearest the start
    costs = costs * (1.0 + 1e-9 * np.sum(offs**2, axis=1))[None]
    best = np.argsort(costs, axis=1, kind="stable")[:, :n_starts]
    return np.take_along_axis(zs, best[..., None], axis=1).reshape(-1, k)


def _retry_trapped(out: _lm.LMResult, zs, data: _lm.Data, prob: _lm.Problems, opts,
                   max_iter) -> _lm.LMResult:
    """Refit the problems with a residual beyond 4 sigma: soft_l1 first, then the loss.

    A trial that lands in another regime or branch at a wrong estimate (creep instead of a
    stop, one more turn) has a residual of tens of degrees and can trap a least-squares fit at
    a step of the cost. Such problems are refitted from their start with soft_l1 and then the
    requested loss; the lower cost wins. Others are not touched (no extra swings).
    """
    k = zs.shape[1]
    dof = np.maximum(prob.mask.sum(-1) - k, 1.0)
    s = np.sqrt(np.sum(prob.mask * out.r**2, -1) / dof)
    scale = np.maximum(s, 0.5 * prob.f_scale)
    bad = np.nonzero(np.max(np.abs(out.r) * prob.mask, -1) > 4.0 * scale)[0]
    if bad.size == 0:
        return out
    d, sub = data.take(bad), prob.take(bad)
    z1 = _lm.lm_solve(zs[bad], d, sub._replace(loss="soft_l1"), max_iter=min(int(max_iter), 20),
                      **opts).z
    again = _lm.lm_solve(z1, d, sub, max_iter=int(max_iter), **opts)
    better = again.cost < out.cost[bad]
    return out.put(bad[better], again.take(better))


def _problems(B, n, k, z_start, *, loss, f_scale, noise_std, mask, prior_mean,
              prior_prec) -> _lm.Problems:
    """The LM settings of B problems from ``solve``'s options (defaults filled in)."""
    if loss not in _lm.LOSSES:
        raise InvalidInputError(f"loss must be one of {_lm.LOSSES}, got {loss!r}")
    return _lm.Problems(
        mask=np.ones((B, n)) if mask is None else np.asarray(mask, float).reshape(B, n),
        sigma=np.full(B, 1.0 if noise_std is None else float(noise_std)),
        f_scale=np.full(B, float(np.deg2rad(4.0) if f_scale is None else f_scale)),
        prior_mean=z_start if prior_mean is None else np.asarray(prior_mean, float).reshape(B, k),
        prior_prec=np.zeros((B, k))
        if prior_prec is None
        else np.broadcast_to(np.asarray(prior_prec, float), (B, k)).copy(),
        loss=loss,
    )


def solve(
    trials: Trials,
    params,
    fit,
    *,
    loss="linear",
    f_scale=None,
    noise_std=None,
    mask=None,
    z0=None,
    prior_mean=None,
    prior_prec=None,
    init="grid",
    n_starts=1,
    max_iter=50,
    xtol=1e-5,
    ftol=1e-10,
    robust_start=True,
) -> Solution:
    """Run the batched fit on trials of shape (B, n) (or (n,): one problem), each trial by its
    kind's model (``_predict``): LM from each start (the grid's
    ``n_starts`` best, or ``z0`` / the params), the trapped ones retried, the best start kept."""
    _check_settings(len(fit), init, n_starts, max_iter, (xtol, ftol), (f_scale, noise_std))
    conds = tuple(np.atleast_2d(np.asarray(a, float)) for a in trials.conditions())
    meas = np.atleast_2d(np.asarray(trials.theta_f, float))
    B, n = meas.shape
    k = len(fit)
    base, z_start = prepare(params, fit, B)
    z_start = z_start if z0 is None else np.asarray(z0, float).reshape(B, k)
    prob = _problems(B, n, k, z_start, loss=loss, f_scale=f_scale, noise_std=noise_std,
                     mask=mask, prior_mean=prior_mean, prior_prec=prior_prec)
    data = _lm.Data(base, conds, meas)
    if init == "grid":
        zs = _grid_start(z_start, data, prob, fit, n_starts)
    else:  # "start" (checked above)
        zs, n_starts = z_start, 1
    data_s, prob_s = (data.repeat(n_starts), prob.repeat(n_starts)) if n_starts > 1 else (
        data, prob)
    opts = dict(fit=fit, xtol=float(xtol), ftol=float(ftol), **OPTIONS)
    out = _lm.lm_solve(zs, data_s, prob_s, max_iter=int(max_iter), **opts)
    if robust_start and loss in ("linear", "huber"):
        out = _retry_trapped(out, zs, data_s, prob_s, opts, max_iter)
    if n_starts > 1:  # keep each problem's best start
        best = np.argmin(out.cost.reshape(B, n_starts), axis=1) + np.arange(B) * n_starts
        out = out.take(best)
    return Solution(out, prob, data, noise_std)


def _check_settings(k: int, init, n_starts, max_iter, tols, scales) -> None:
    """InvalidInputError for a start rule, start count (at most the coarse grid's points for
    ``k`` fitted fields), iteration cap, tolerance (xtol, ftol: finite, >= 0) or scale
    (f_scale, noise_std: rad, finite, > 0, or None) the fit cannot take."""
    if init not in ("grid", "start"):
        raise InvalidInputError(f"init must be 'grid' or 'start', got {init!r}")
    points = 1 + _GRID_POINTS[k] ** k
    _checks.integer(f"n_starts (the coarse grid has {points} points for {k} fitted field"
                    f"{'s' if k > 1 else ''})", n_starts, 1, points)  # fmt: skip
    _checks.integer("max_iter", max_iter, 1, MAX_ITER)
    for name, v in (("xtol", tols[0]), ("ftol", tols[1])):
        _checks.positive(name, v, "a finite tolerance >= 0", zero=True)
    for name, v in (("f_scale", scales[0]), ("noise_std", scales[1])):
        if v is not None:
            _checks.positive(name, v, "a finite angle > 0 rad or None")


def _as_trials(trials, params) -> Trials:
    return load_trials(trials, params if np.ndim(params.d0) == 0 else None)


@x64
def fit_friction_batch(
    trials_batch,
    params: ObjectParams,
    *,
    fit=("mu", "sigma_k"),
    loss="linear",
    f_scale=None,
    noise_std=None,
    mask=None,
    init="start",
    n_starts=1,
    max_iter=50,
    xtol=1e-5,
    ftol=1e-10,
) -> BatchFitResult:
    """Fit B objects (or resamples) at once: one batched Levenberg-Marquardt.

    Args:
        trials_batch: ``Trials`` with arrays of shape (B, n) (``Trials.stack``).
        params: the start; fields scalar (shared) or of shape (B,) (one object each).
        mask: optional (B, n) 0/1 weights, to pad logs of unequal length.
        init: ``"start"`` (default: LM from ``params``) or ``"grid"`` (a coarse log grid of
            starts per object first; 10-80x the swings). Other options as ``fit_friction``.

    Returns:
        ``BatchFitResult``; ``result[i]`` is the ``FitResult`` of problem i. One summary
        ``FitWarning`` is emitted if any problem has warnings.
    """
    fit = check_fit(fit)
    if not isinstance(trials_batch, Trials) or trials_batch.theta0.ndim != 2:
        raise InvalidInputError("trials_batch must be a Trials of shape (B, n) (Trials.stack)")
    out = solve(
        trials_batch,
        params,
        fit,
        loss=loss,
        f_scale=f_scale,
        noise_std=noise_std,
        mask=mask,
        init=init,
        n_starts=n_starts,
        max_iter=max_iter,
        xtol=xtol,
        ftol=ftol,
    )
    res = finish(out, fit)
    flagged = sum(1 for m in res.warnings if m)
    if flagged:
        first = next(m for m in res.warnings if m)[0]
        warnings.warn(
            f"{flagged} of {len(res)} fits have warnings, e.g.: {first}", FitWarning, stacklevel=2
        )
    return res


@x64
def fit_friction(
    trials,
    params: ObjectParams,
    *,
    fit=("mu", "sigma_k"),
    loss="linear",
    f_scale=None,
    noise_std=None,
    init="grid",
    n_starts=None,
    max_iter=50,
    xtol=1e-5,
    ftol=1e-10,
) -> FitResult:
    """Fit friction coefficients to logged trials by nonlinear least squares.

    Args:
        trials: a path to a trial log (see ``jaxpivot.fit.trials``: impulsive and/or
            stop-model trials) or a 1-D ``Trials``.
        params: the known object (inertia, mass, r, d0) and the starting coefficients.
        fit: fields to fit, from ``FITTABLE`` (or a comma-separated string).
        loss: ``"linear"`` (least squares), ``"huber"``, ``"soft_l1"`` or ``"cauchy"``.
        f_scale: robust loss scale, rad (default 4 deg, twice the paper's camera accuracy).
        noise_std: measurement noise, rad; ``None`` estimates it from the residuals.
        init: ``"grid"`` (default: a coarse log grid around ``params``, x0.1-x10 for mu and
            sigma_k, then LM from the ``n_starts`` best points; default 3 up to 64 trials,
            else 1) or ``"start"``. A problem left with a residual beyond 4 sigma is refitted
            from a soft_l1 solution (a trial in the wrong regime can trap least squares).
        max_iter: LM iteration cap. xtol: step size (in log space) for convergence.
            ftol: relative cost decrease for convergence.

    Returns:
        ``FitResult``; doubtful fits also emit a ``FitWarning`` per message.

    Example:
        >>> res = fit_friction("trials.csv", ObjectParams.paper(), loss="huber")  # doctest: +SKIP
        >>> res.params.mu, res.stderr["mu"]  # doctest: +SKIP
    """
    fit = check_fit(fit)
    t = _as_trials(trials, params)
    n_starts = (3 if len(t) <= 64 else 1) if n_starts is None else n_starts
    if t.theta0.ndim != 1:
        raise InvalidInputError("fit_friction takes one log; use fit_friction_batch for (B, n)")
    out = solve(
        t,
        params,
        fit,
        loss=loss,
        f_scale=f_scale,
        noise_std=noise_std,
        init=init,
        n_starts=n_starts,
        max_iter=max_iter,
        xtol=xtol,
        ftol=ftol,
    )
    res = finish(out, fit)[0]
    res = res._replace(params=params.replace(**{n: float(_value(res.params, n)) for n in fit}))
    for msg in res.warnings:
        warnings.warn(msg, FitWarning, stacklevel=2)
    return res


class BootstrapResult(NamedTuple):
    """Bootstrap of a fit: ``samples[name]`` (n,), ``std`` and 95 % ``interval`` per name."""

    point: FitResult
    samples: dict
    std: dict
    interval: dict
    fits: BatchFitResult


@x64
def bootstrap(
    trials,
    params: ObjectParams,
    *,
    n: int = 200,
    seed: int = 0,
    fit=("mu", "sigma_k"),
    loss="linear",
    **options: Any,
) -> BootstrapResult:
    """Refit ``n`` resamples (trials drawn with replacement) in one batched call.

    The resample fits start from the full-data fit. Returns the spread of the coefficients.
    ``n``: an integer in [2, MAX_RESAMPLES]; ``seed``: numpy's, an integer >= 0.
    """
    _checks.integer("n (bootstrap resamples)", n, 2, MAX_RESAMPLES)
    _checks.seed("seed", seed)
    fit = check_fit(fit)
    t = _as_trials(trials, params)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        point = fit_friction(t, params, fit=fit, loss=loss, **options)
        idx = np.random.default_rng(seed).integers(0, len(t), (n, len(t)))
        batch = t.select(idx)
        opts = {k: v for k, v in options.items() if k not in ("init", "n_starts")}
        fits = fit_friction_batch(batch, point.params, fit=fit, loss=loss, **opts)
    samples = {name: _value(fits.params, name) for name in fit}
    std = {k: float(np.std(v, ddof=1)) for k, v in samples.items()}
    interval = {k: tuple(np.percentile(v, [2.5, 97.5]).tolist()) for k, v in samples.items()}
    return BootstrapResult(point, samples, std, interval, fits)


@x64
def prediction_jacobian(trials, params: ObjectParams, fit=("mu", "sigma_k"), *, rtol=None):
    """theta_f (n,) rad, d theta_f / d p (n, k) in rad per unit of each field, regimes (n,).

    The forward-mode Jacobian the fit uses (converted from log space), for checks. It is the
    exact derivative of the integrator's result at tolerance ``rtol`` (default: the fit's
    1e-4, where sensitivities are good to a few per cent; they converge as rtol shrinks).
    """
    fit = check_fit(fit)
    t = _as_trials(trials, params)
    conds = tuple(np.asarray(a, float)[None] for a in t.conditions())
    base, z = prepare(params, fit, 1)
    th, J, reg = _lm.evaluate(
        z, base, conds, np.ones_like(conds[0]), fit=fit, jac=True,
        **dict(OPTIONS, rtol=rtol or OPTIONS["rtol"]),
    )
    return th[0], J[0] / np.exp(z[0])[None, :], reg[0]
