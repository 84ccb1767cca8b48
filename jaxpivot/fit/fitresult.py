"""Results of friction fits and their uncertainty (used by ``jaxpivot.fit.estimation``).

``FitResult`` / ``BatchFitResult`` hold the fitted ``ObjectParams``, standard errors, covariance
and residuals. ``covariance`` turns the final Jacobian into ``s^2 (J^T W J)^-1`` in log space,
inverting only the block of coefficients the trials identify, and ``finish`` maps a
:class:`Solution` back to the fields' units (delta method) and writes the ``FitWarning`` texts.

Implausible residuals: two angles differ by at most pi modulo a turn, and the camera's error is
about 2 deg, so a fit whose RMS residual exceeds ``IMPLAUSIBLE_RMS`` = pi rad (180 deg) cannot be
explained by measurement error of angles in radians: the log is most likely written in degrees
in the radian columns (``theta_f`` instead of ``theta_f_deg``), or its angles are on another
branch than the swing. Such a fit gets a warning saying so.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from jaxpivot.fit import _lm
from jaxpivot.pivot.dynamics import Regime
from jaxpivot.pivot.params import PARAM_FIELDS, ObjectParams

IMPLAUSIBLE_RMS = float(np.pi)  # rad: RMS residual beyond which a fit is flagged (see above)

_DEPENDS = {  # regimes in which theta_f varies smoothly with the coefficient
    "mu": (Regime.STICK,),
    "sigma_k": (Regime.STICK, Regime.CREEP),
    "transmission": (Regime.STICK,),
    "sigma_k_static": (),
}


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
        lines.append(
            f"residual rms {np.degrees(np.sqrt(np.mean(self.residuals**2))):.3g} deg, "
            f"{self.n_iter} iterations, converged={self.converged}"
        )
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
            params,
            {n: float(s[i]) for n, s in self.stderr.items()},
            self.covariance[i],
            self.residuals[i],
            self.predicted[i],
            self.regimes[i],
            bool(self.converged[i]),
            int(self.n_iter[i]),
            float(self.cost[i]),
            float(self.sigma[i]),
            self.fit,
            self.warnings[i],
        )


_FIELDS = PARAM_FIELDS


def _value(params, name):
    v = params.static_coefficient if name == "sigma_k_static" else getattr(params, name)
    return np.asarray(v, dtype=float)


def _scalar(v, i):
    if v is None:
        return None
    v = np.asarray(v, float)
    return float(v.reshape(-1)[i] if v.size > 1 else v.reshape(-1)[0])


class Solution(NamedTuple):
    """The batched fit's raw outcome for B problems, as ``estimation.solve`` returns it."""

    lm: _lm.LMResult  # fitted log-parameters, residuals, Jacobian, regimes, cost, iterations
    prob: _lm.Problems  # mask, noise and loss scales, prior
    data: _lm.Data  # base fields, conditions, measured theta_f (rad)
    sigma_given: float | None  # the noise_std given (rad), or None (estimated)

    def take(self, idx) -> Solution:
        return Solution(self.lm.take(idx), self.prob.take(idx), self.data.take(idx),
                        self.sigma_given)


def covariance(sol: Solution, fit):
    """Log-space covariance (B, k, k), residual scale s (B,) and per-coefficient information."""
    r, J, mask = sol.lm.r, sol.lm.J, sol.prob.mask
    sig, fsc = sol.prob.sigma[:, None], sol.prob.f_scale[:, None]
    _, w = _lm.rho(sol.prob.loss, ((r / sig) / (fsc / sig)) ** 2)
    w = np.asarray(w) * mask
    B, n, k = J.shape
    A = np.einsum("bn,bni,bnj->bij", w, J, J)
    dof = mask.sum(axis=1) - (k if sol.sigma_given is None else 0)
    if sol.sigma_given is None:
        with np.errstate(invalid="ignore", divide="ignore"):
            s2 = np.where(dof > 0, np.sum(w * r**2, axis=1) / np.maximum(dof, 1), np.nan)
    else:
        s2 = np.full(B, float(sol.sigma_given) ** 2)
    info = A / s2[:, None, None] + np.stack([np.diag(p) for p in sol.prob.prior_prec])
    scale = np.sqrt(np.maximum(np.diagonal(info, axis1=1, axis2=2), 1e-300))
    corr = info / (scale[:, :, None] * scale[:, None, :])
    cov = np.full((B, k, k), np.nan)
    col = np.sqrt(np.maximum(np.diagonal(A, axis1=1, axis2=2), 0.0)) / np.sqrt(s2)[:, None]
    seen = col >= 1.0  # one sigma of noise moves the coefficient by less than e^1
    seen |= sol.prob.prior_prec > 0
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


def _identifiability(name, reg, counts, ntr):
    """Why coefficient ``name`` is not identified by trials ending in regimes ``reg``."""
    if name == "sigma_k_static":
        return "theta_f depends on it only through the stick-or-reverse decision at a stop"
    informative = int(np.sum(np.isin(reg, [int(x) for x in _DEPENDS[name]])))
    if informative == 0:
        return (f"every one of the {ntr} trials ends in {'/'.join(c for c in counts)}, where "
                f"theta_f does not depend on {name}")
    return f"{informative} of {ntr} trials depend on it, weakly"


def _implausible(r, mask) -> str | None:
    """The message for an RMS residual beyond ``IMPLAUSIBLE_RMS`` (r, mask: (n,)), or None."""
    used = (mask > 0) & np.isfinite(r)
    rms = float(np.sqrt(np.sum(np.where(used, r, 0.0) ** 2) / max(int(used.sum()), 1)))
    if not rms > IMPLAUSIBLE_RMS:
        return None
    return (f"the residual rms {np.degrees(rms):.4g} deg exceeds 180 deg, more than any two "
            f"angles can differ modulo a turn: the fit is meaningless. Is the log written in "
            f"degrees in radian columns (use theta0_deg, omega0_deg_s, alpha_deg, theta_f_deg), "
            f"or are its rest angles on another branch than the swing?")


def _messages(sol: Solution, fit, seen, cond, values):
    """FitWarning texts for each problem (tuple of tuples)."""
    regimes, mask = sol.lm.regime, sol.prob.mask > 0
    msgs = []
    for b in range(len(cond)):
        m = []
        reg = regimes[b][mask[b]]
        counts = {Regime(c).name: int(np.sum(reg == c)) for c in np.unique(reg)}
        ntr = int(mask[b].sum())
        implausible = _implausible(sol.lm.r[b], mask[b])
        if implausible:
            m.append(implausible)
        for j, name in enumerate(fit):
            if not seen[b, j]:
                m.append(
                    f"{name} is not identified by these trials "
                    f"({_identifiability(name, reg, counts, ntr)}); it stays near "
                    f"{values[name][b]:.4g} with an infinite standard error"
                )
        if np.isfinite(cond[b]) and cond[b] > 1e8:
            m.append(
                f"the fitted coefficients {fit} are nearly collinear (condition number "
                f"{cond[b]:.2g}): the trials cannot tell them apart"
            )
        bad = int(np.sum(np.isin(reg, [Regime.MAX_STEPS, Regime.INVALID, Regime.NOT_HELD])))
        if bad:
            m.append(f"{bad} trials did not simulate to a rest angle (MAX_STEPS/INVALID)")
        if not sol.lm.converged[b]:
            m.append(f"the fit did not converge in {int(sol.lm.n_iter[b])} iterations")
        if ntr <= len(fit) and sol.sigma_given is None:
            m.append(f"{ntr} trials for {len(fit)} coefficients: no residual scale, no errors")
        msgs.append(tuple(m))
    return tuple(msgs)


def finish(sol: Solution, fit) -> BatchFitResult:
    """Assemble a BatchFitResult from ``solve``'s outcome."""
    lm = sol.lm
    values = {n: np.exp(lm.z[:, j]) for j, n in enumerate(fit)}
    cov_z, s, seen, cond = covariance(sol, fit)
    pv = np.stack([values[n] for n in fit], axis=1)
    cov = cov_z * pv[:, :, None] * pv[:, None, :]
    stderr = {
        n: np.sqrt(np.abs(np.diagonal(cov, axis1=1, axis2=2)[:, j])) for j, n in enumerate(fit)
    }
    fields = dict(sol.data.base)
    fields.update(values)
    msgs = _messages(sol, fit, seen, cond, values)
    predicted = np.where(sol.prob.mask > 0, lm.r + sol.data.meas, np.nan)
    return BatchFitResult(
        ObjectParams(**fields), stderr, cov, lm.r, predicted, lm.regime, lm.converged,
        lm.n_iter, lm.cost, s, fit, msgs,
    )
