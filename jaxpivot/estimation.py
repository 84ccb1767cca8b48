"""Friction coefficients from logged trials (paper sec. IV-C): nonlinear least squares.

The measured rest angles theta_f are fitted by the model's (``swing_core``) over the fitted
``ObjectParams`` fields (any of ``mu``, ``sigma_k``, ``sigma_k_static``, ``transmission``):
Levenberg-Marquardt on their logarithms (positivity), forward-mode Jacobians through the
rollout, an optional robust loss by IRLS weights, a coarse grid of starting points, and the
covariance ``s^2 (J^T W J)^-1`` mapped back from log space (delta method). Many objects or
bootstrap resamples are fitted in one batched call (``fit_friction_batch``, ``bootstrap``).

Identifiability: in the CREEP regime theta_f = theta* with G sin(theta* + alpha) = sigma_k (d0-d),
independent of mu and transmission; STATIC trials depend on nothing; sigma_k_static changes
theta_f only through the stick-or-reverse decision at a stop (a step, zero gradient). Such
coefficients get an infinite standard error and a :class:`~jaxpivot.errors.FitWarning`.
"""

from __future__ import annotations

import warnings
from typing import Any, NamedTuple

import numpy as np

from . import _lm
from ._x64 import x64
from .dynamics import Regime
from .errors import FitWarning, InvalidInputError
from .params import ObjectParams
from .trials import Trials, load_trials

FITTABLE = ("mu", "sigma_k", "sigma_k_static", "transmission")
_DEPENDS = {  # regimes in which theta_f varies smoothly with the coefficient
    "mu": (Regime.STICK,), "sigma_k": (Regime.STICK, Regime.CREEP),
    "transmission": (Regime.STICK,), "sigma_k_static": (),
}  # fmt: skip
_GRID_SPAN = {"mu": (0.1, 10.0), "sigma_k": (0.1, 10.0), "sigma_k_static": (0.2, 5.0),
              "transmission": (0.5, 1.5)}  # fmt: skip
_GRID_POINTS = {1: 17, 2: 9, 3: 5, 4: 4}
_GRID_TRIALS = 256  # the grid search uses at most this many trials (evenly spaced)
OPTIONS = dict(rtol=1e-4, max_steps=2000)  # integrator settings used by the fit


class FitResult(NamedTuple):
    """One object's fit. Units: SI (``ObjectParams``); residuals and sigma in rad."""

    params: ObjectParams  # fitted parameters (the fitted fields replaced)
    stderr: dict  # name -> standard error, same unit as the field (inf: not identified)
    covariance: np.ndarray  # (k, k) in the fields' units, order of ``fit``
    residuals: np.ndarray  # (n,) rad, model - measured
    predicted: np.ndarray  # (n,) rad, the fitted model's theta_f
    regimes: np.ndarray  # (n,) Regime codes at the fit
    converged: bool
    n_iter: int
    cost: float  # 1/2 sum rho(r^2) (rad^2 for the linear loss)
    sigma: float  # residual scale s, rad (the given noise_std where one was given)
    fit: tuple  # fitted field names
    warnings: tuple  # human-readable FitWarning messages

    def summary(self) -> str:
        lines = [f"{n} = {_value(self.params, n):.6g} +- {self.stderr[n]:.3g}" for n in self.fit]
        lines.append(f"residual rms {np.degrees(np.sqrt(np.mean(self.residuals**2))):.3g} deg, "
                     f"{self.n_iter} iterations, converged={self.converged}")  # fmt: skip
        return "\n".join(lines + list(self.warnings))


class BatchFitResult(NamedTuple):
    """Fits of B objects / resamples; fields as in ``FitResult`` with a leading axis B."""

    params: ObjectParams  # fitted fields have shape (B,)
    stderr: dict  # name -> (B,)
    covariance: np.ndarray  # (B, k, k)
    residuals: np.ndarray  # (B, n)
    predicted: np.ndarray  # (B, n)
    regimes: np.ndarray  # (B, n)
    converged: np.ndarray  # (B,)
    n_iter: np.ndarray  # (B,)
    cost: np.ndarray  # (B,)
    sigma: np.ndarray  # (B,)
    fit: tuple
    warnings: tuple  # per object: a tuple of messages

    def __len__(self) -> int:
        return len(self.cost)

    def __getitem__(self, i: int) -> FitResult:
        """The ``i``-th object's fit as a ``FitResult``."""
        fields = {f: _scalar(getattr(self.params, f), i) for f in _FIELDS}
        fields.update({n: float(_value(self.params, n)[i]) for n in self.fit})
        params = self.params.replace(**fields)
        return FitResult(
            params, {n: float(s[i]) for n, s in self.stderr.items()}, self.covariance[i],
            self.residuals[i], self.predicted[i], self.regimes[i], bool(self.converged[i]),
            int(self.n_iter[i]), float(self.cost[i]), float(self.sigma[i]), self.fit,
            self.warnings[i],
        )  # fmt: skip


_FIELDS = ("inertia", "mass", "r", "d0", "mu", "sigma_k", "sigma_k_static", "transmission")


def _value(params, name):
    v = params.static_coefficient if name == "sigma_k_static" else getattr(params, name)
    return np.asarray(v, dtype=float)


def _scalar(v, i):
    if v is None:
        return None
    v = np.asarray(v, float)
    return float(v.reshape(-1)[i] if v.size > 1 else v.reshape(-1)[0])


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


def _grid_start(z0, base, conds, meas, prob, fit, n_starts):
    """The n_starts best points of a coarse log grid around each start: (B * n_starts, k)."""
    B, k = z0.shape
    axes = [np.log(np.geomspace(*_GRID_SPAN[n], _GRID_POINTS[k])) for n in fit]
    offs = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, k)
    offs = np.concatenate([np.zeros((1, k)), offs])  # the start itself comes first
    n = meas.shape[1]
    if n > _GRID_TRIALS:
        sub = np.unique(np.linspace(0, n - 1, _GRID_TRIALS).round().astype(int))
        conds, meas = tuple(c[:, sub] for c in conds), meas[:, sub]
        prob = dict(prob, mask=prob["mask"][:, sub])
    zs = z0[:, None, :] + offs[None]
    costs = _lm.grid_costs(zs, base, conds, meas, prob, fit=fit, **OPTIONS)
    # ties (a coefficient the data do not see) go to the point nearest the start
    costs = costs * (1.0 + 1e-9 * np.sum(offs**2, axis=1))[None]
    best = np.argsort(costs, axis=1, kind="stable")[:, :n_starts]
    return np.take_along_axis(zs, best[..., None], axis=1).reshape(-1, k)


def solve(trials: Trials, params, fit, *, loss="linear", f_scale=None, noise_std=None,
          mask=None, z0=None, prior_mean=None, prior_prec=None, init="grid", n_starts=1,
          max_iter=50, xtol=1e-5, ftol=1e-10, robust_start=True):  # fmt: skip
    """Run the batched fit on trials of shape (B, n); returns the raw arrays (numpy dict)."""
    if loss not in _lm.LOSSES:
        raise InvalidInputError(f"loss must be one of {_lm.LOSSES}, got {loss!r}")
    arrays = [np.atleast_2d(np.asarray(a, float)) for a in trials.arrays()]
    conds, meas = tuple(arrays[:5]), arrays[5]
    B, n = meas.shape
    k = len(fit)
    base, z_start = prepare(params, fit, B)
    z_start = z_start if z0 is None else np.asarray(z0, float).reshape(B, k)
    prob = dict(
        mask=np.ones((B, n)) if mask is None else np.asarray(mask, float).reshape(B, n),
        sigma=np.full(B, 1.0 if noise_std is None else float(noise_std)),
        f_scale=np.full(B, float(np.deg2rad(4.0) if f_scale is None else f_scale)),
        prior_mean=z_start if prior_mean is None else np.asarray(prior_mean, float).reshape(B, k),
        prior_prec=np.zeros((B, k)) if prior_prec is None
        else np.broadcast_to(np.asarray(prior_prec, float), (B, k)).copy(),
        loss=loss,
    )  # fmt: skip
    # robust first pass: a trial that lands in another regime or branch at a wrong estimate
    # (creep instead of a stop, one more turn) has a residual of tens of degrees and traps a
    # least-squares fit at a step of the cost; soft_l1 first, then the requested loss
    pre = dict(prob, loss="soft_l1") if robust_start and loss in ("linear", "huber") else None
    if init == "grid":
        zs = _grid_start(z_start, base, conds, meas, pre or prob, fit, n_starts)
    elif init == "start":
        zs, n_starts = z_start, 1
    else:
        raise InvalidInputError(f"init must be 'grid' or 'start', got {init!r}")
    rep = (lambda x: np.repeat(x, n_starts, axis=0)) if n_starts > 1 else (lambda x: x)
    args = ({f: (None if v is None else rep(v)) for f, v in base.items()},
            tuple(rep(c) for c in conds), rep(meas))  # fmt: skip
    reps = lambda pr: {key: (rep(v) if isinstance(v, np.ndarray) else v) for key, v in pr.items()}  # noqa: E731
    opts = dict(fit=fit, xtol=float(xtol), ftol=float(ftol), **OPTIONS)
    if pre is not None:
        zs = _lm.lm_solve(zs, *args, reps(pre), max_iter=min(int(max_iter), 20), **opts)["z"]
    out = _lm.lm_solve(zs, *args, reps(prob), max_iter=int(max_iter), **opts)
    if n_starts > 1:  # keep each problem's best start
        best = np.argmin(out["cost"].reshape(B, n_starts), axis=1) + np.arange(B) * n_starts
        out = {key: v[best] for key, v in out.items()}
    out.update(mask=prob["mask"], meas=meas, sigma_given=noise_std, base=base,
               prior_prec=prob["prior_prec"], loss=loss, f_scale=prob["f_scale"][:, None],
               sig=prob["sigma"][:, None])  # fmt: skip
    return out


def covariance(out, fit):
    """Log-space covariance (B, k, k), residual scale s (B,) and per-coefficient information."""
    r, J, mask = out["r"], out["J"], out["mask"]
    sig, fsc = out["sig"], out["f_scale"]
    _, w = _lm.rho(out["loss"], ((r / sig) / (fsc / sig)) ** 2)
    w = np.asarray(w) * mask
    B, n, k = J.shape
    A = np.einsum("bn,bni,bnj->bij", w, J, J)
    dof = mask.sum(axis=1) - (k if out["sigma_given"] is None else 0)
    if out["sigma_given"] is None:
        with np.errstate(invalid="ignore", divide="ignore"):
            s2 = np.where(dof > 0, np.sum(w * r**2, axis=1) / np.maximum(dof, 1), np.nan)
    else:
        s2 = np.full(B, float(out["sigma_given"]) ** 2)
    info = A / s2[:, None, None] + np.stack([np.diag(p) for p in out["prior_prec"]])
    scale = np.sqrt(np.maximum(np.diagonal(info, axis1=1, axis2=2), 1e-300))
    corr = info / (scale[:, :, None] * scale[:, None, :])
    cov = np.full((B, k, k), np.nan)
    col = np.sqrt(np.maximum(np.diagonal(A, axis1=1, axis2=2), 0.0)) / np.sqrt(s2)[:, None]
    seen = col >= 1.0  # one sigma of noise moves the coefficient by less than e^1
    seen |= out["prior_prec"] > 0
    cond = np.full(B, np.inf)
    for b in range(B):  # k <= 4: cheap; only the identified block is inverted
        idx = np.nonzero(seen[b])[0]
        if idx.size and np.all(np.isfinite(corr[b])):
            sub = corr[b][np.ix_(idx, idx)]
            ev = np.linalg.eigvalsh(sub)
            cond[b] = ev[-1] / max(ev[0], 1e-300)
            inv = np.linalg.pinv(sub, rcond=1e-14) / np.outer(scale[b, idx], scale[b, idx])
            cov[b][np.ix_(idx, idx)] = inv
        cov[b][~seen[b], ~seen[b]] = np.inf
    return cov, np.sqrt(s2), seen, cond


def _messages(out, fit, seen, cond, cov, values):
    """FitWarning texts for each problem (tuple of tuples)."""
    regimes, mask = out["regime"], out["mask"] > 0
    msgs = []
    for b in range(len(cond)):
        m = []
        reg = regimes[b][mask[b]]
        counts = {Regime(c).name: int(np.sum(reg == c)) for c in np.unique(reg)}
        ntr = int(mask[b].sum())
        for j, name in enumerate(fit):
            if seen[b, j]:
                continue
            informative = int(np.sum(np.isin(reg, [int(x) for x in _DEPENDS[name]])))
            why = (f"every one of the {ntr} trials ends in "
                   f"{'/'.join(c for c in counts)}, where theta_f does not depend on {name}"
                   if informative == 0 else f"{informative} of {ntr} trials depend on it, weakly")
            if name == "sigma_k_static":
                why = "theta_f depends on it only through the stick-or-reverse decision at a stop"
            m.append(f"{name} is not identified by these trials ({why}); it stays near "
                     f"{values[name][b]:.4g} with an infinite standard error")
        if np.isfinite(cond[b]) and cond[b] > 1e8:
            m.append(f"the fitted coefficients {fit} are nearly collinear (condition number "
                     f"{cond[b]:.2g}): the trials cannot tell them apart")
        bad = int(np.sum(np.isin(reg, [Regime.MAX_STEPS, Regime.INVALID, Regime.NOT_HELD])))
        if bad:
            m.append(f"{bad} trials did not simulate to a rest angle (MAX_STEPS/INVALID)")
        if not out["converged"][b]:
            m.append(f"the fit did not converge in {int(out['n_iter'][b])} iterations")
        if ntr <= len(fit) and out["sigma_given"] is None:
            m.append(f"{ntr} trials for {len(fit)} coefficients: no residual scale, no errors")
        msgs.append(tuple(m))
    return tuple(msgs)


def finish(out, fit) -> BatchFitResult:
    """Assemble a BatchFitResult from ``solve``'s arrays."""
    z = out["z"]
    values = {n: np.exp(z[:, j]) for j, n in enumerate(fit)}
    cov_z, s, seen, cond = covariance(out, fit)
    pv = np.stack([values[n] for n in fit], axis=1)
    cov = cov_z * pv[:, :, None] * pv[:, None, :]
    stderr = {n: np.sqrt(np.abs(np.diagonal(cov, axis1=1, axis2=2)[:, j])) for j, n in enumerate(fit)}
    base = out["base"]
    fields = dict(base)
    fields.update(values)
    msgs = _messages(out, fit, seen, cond, cov, values)
    predicted = np.where(out["mask"] > 0, out["r"] + out["meas"], np.nan)
    return BatchFitResult(
        ObjectParams(**fields), stderr, cov, out["r"], predicted, out["regime"],
        out["converged"], out["n_iter"], out["cost"], s, fit, msgs,
    )  # fmt: skip


def _as_trials(trials, params) -> Trials:
    return load_trials(trials, params if np.ndim(params.d0) == 0 else None)


@x64
def fit_friction_batch(trials_batch, params: ObjectParams, *, fit=("mu", "sigma_k"),
                       loss="linear", f_scale=None, noise_std=None, mask=None, init="start",
                       n_starts=1, max_iter=50, xtol=1e-5, ftol=1e-10) -> BatchFitResult:  # fmt: skip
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
    out = solve(trials_batch, params, fit, loss=loss, f_scale=f_scale, noise_std=noise_std,
                mask=mask, init=init, n_starts=n_starts, max_iter=max_iter, xtol=xtol, ftol=ftol)  # fmt: skip
    res = finish(out, fit)
    flagged = sum(1 for m in res.warnings if m)
    if flagged:
        first = next(m for m in res.warnings if m)[0]
        warnings.warn(f"{flagged} of {len(res)} fits have warnings, e.g.: {first}", FitWarning,
                      stacklevel=2)  # fmt: skip
    return res


@x64
def fit_friction(trials, params: ObjectParams, *, fit=("mu", "sigma_k"), loss="linear",
                 f_scale=None, noise_std=None, init="grid", n_starts=3, max_iter=50,
                 xtol=1e-5, ftol=1e-10) -> FitResult:  # fmt: skip
    """Fit friction coefficients to logged trials by nonlinear least squares.

    Args:
        trials: a path to a trial log (see ``jaxpivot.trials``) or a 1-D ``Trials``.
        params: the known object (inertia, mass, r, d0) and the starting coefficients.
        fit: fields to fit, from ``FITTABLE`` (or a comma-separated string).
        loss: ``"linear"`` (least squares), ``"huber"``, ``"soft_l1"`` or ``"cauchy"``.
        f_scale: robust loss scale, rad (default 4 deg, twice the paper's camera accuracy).
        noise_std: measurement noise, rad; ``None`` estimates it from the residuals.
        init: ``"grid"`` (default: a coarse log grid around ``params``, x0.1-x10 for mu and
            sigma_k, then LM from the ``n_starts`` best points) or ``"start"``.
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
    if t.theta0.ndim != 1:
        raise InvalidInputError("fit_friction takes one log; use fit_friction_batch for (B, n)")
    out = solve(Trials(*(a[None] for a in t.arrays())), params, fit, loss=loss, f_scale=f_scale,
                noise_std=noise_std, init=init, n_starts=n_starts, max_iter=max_iter,
                xtol=xtol, ftol=ftol)  # fmt: skip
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
def bootstrap(trials, params: ObjectParams, *, n: int = 200, seed: int = 0, fit=("mu", "sigma_k"),
              loss="linear", **options: Any) -> BootstrapResult:  # fmt: skip
    """Refit ``n`` resamples (trials drawn with replacement) in one batched call.

    The resample fits start from the full-data fit. Returns the spread of the coefficients.
    """
    fit = check_fit(fit)
    t = _as_trials(trials, params)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        point = fit_friction(t, params, fit=fit, loss=loss, **options)
        idx = np.random.default_rng(seed).integers(0, len(t), (n, len(t)))
        batch = Trials(*(a[idx] for a in t.arrays()))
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
    arrays = [np.asarray(a, float)[None] for a in t.arrays()]
    base, z = prepare(params, fit, 1)
    th, J, reg = _lm.evaluate(z, base, tuple(arrays[:5]), np.ones_like(arrays[0]), fit=fit,
                              jac=True, **dict(OPTIONS, rtol=rtol or OPTIONS["rtol"]))  # fmt: skip
    return th[0], J[0] / np.exp(z[0])[None, :], reg[0]
