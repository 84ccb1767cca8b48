"""On-line friction estimation between the segments of a split path (paper secs. III-B, V-B.3).

``OnlineEstimator`` keeps a Gaussian prior on the logarithms of the fitted coefficients and,
after each observed trial, recomputes the maximum a posteriori estimate from all trials so far
(Levenberg-Marquardt warm-started at the last estimate, with a coarse grid of alternatives;
a "refit with a prior", which is an iterated EKF that re-linearises every past trial). The
posterior covariance is the Laplace approximation ``(J^T J / s^2 + P)^-1`` in log space.

``propose_next`` picks, for the situation of the next pivot (theta0, g_p, alpha), the finger
distance and speed that most increase the information (D-optimal: max log det of the
posterior information, i.e. the largest predictive variance of theta_f relative to the noise)
over a grid of candidates evaluated in one batched call.

Planner use, between segments:

    est = OnlineEstimator(ObjectParams.paper())
    prop = est.propose_next(theta0, g_p, alpha, theta_d=theta_d)  # d, omega0 to execute
    ...execute, observe theta_f...
    est.update(theta0, prop.omega0, prop.d, g_p, alpha, theta_f)
    params = est.params  # for the next action choice
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

import jaxpivot._checks as _checks
from jaxpivot._x64 import x64
from jaxpivot.errors import FitWarning, InvalidInputError
from jaxpivot.fit import _lm
from jaxpivot.fit.estimation import OPTIONS, _value, check_fit, finish, prepare, solve
from jaxpivot.fit.limits import MAX_ITER
from jaxpivot.fit.trials import NUMERIC, Trials
from jaxpivot.pivot.dynamics import Regime, rest_angle
from jaxpivot.pivot.params import (
    PAPER_FINGER_DISTANCES,
    PAPER_OMEGA_MAX,
    PAPER_TOLERANCE,
    ObjectParams,
)

_NOISE = float(np.deg2rad(2.0))  # rad, the paper's camera accuracy


class Proposal(NamedTuple):
    """The next trial to run and what the current estimate expects of it."""

    d: float  # finger distance, m
    omega0: float  # initial angular velocity, rad/s (signed)
    theta_f: float  # predicted rest angle, rad
    theta_f_std: float  # predictive standard deviation of theta_f (parameters only), rad
    gain: float  # expected information gain, log det ratio (nats)
    n_candidates: int  # candidates considered (after the overshoot filter)


class OnlineEstimator:
    """Recursive (trial-by-trial) estimate of friction coefficients with uncertainty.

    Args:
        params: the object and the prior's centre (the starting coefficients).
        fit: fields to estimate (``jaxpivot.fit.estimation.FITTABLE``).
        prior_std: prior standard deviation of log(coefficient) (about the relative
            uncertainty): a float for all, or a dict per name. Default 0.7 (a factor 2).
        noise_std: measurement noise of theta_f, rad (default 2 deg, the paper's camera).
        loss: ``"linear"`` or a robust loss (``"huber"``, ...), scale ``f_scale`` rad.
    """

    def __init__(
        self,
        params: ObjectParams,
        fit=("mu", "sigma_k"),
        prior_std=0.7,
        noise_std=_NOISE,
        loss="linear",
        f_scale=None,
        max_iter=30,
    ):
        self.fit = check_fit(fit)
        _, z = prepare(params, self.fit, 1)
        std = np.array(
            [prior_std[n] if isinstance(prior_std, dict) else prior_std for n in self.fit], float
        )
        if not np.all(std > 0) or not np.all(np.isfinite(std)):
            raise InvalidInputError(f"prior_std must be positive and finite, got {prior_std!r}")
        if not noise_std > 0:
            raise InvalidInputError(f"noise_std must be > 0 rad, got {noise_std!r}")
        self._prior = params
        self._z_prior = z[0]
        self._prec = 1.0 / std**2
        self._z = z[0].copy()
        self._cov_z = np.diag(std**2)
        self.noise_std, self.loss, self.f_scale, self.max_iter = (
            float(noise_std),
            loss,
            f_scale,
            _checks.integer("max_iter", max_iter, 1, MAX_ITER),
        )
        self._rows: list[tuple[float, ...]] = []
        self.history: list[ObjectParams] = [self.params]
        self.warnings: tuple = ()

    # -- state ------------------------------------------------------------------------------
    @property
    def params(self) -> ObjectParams:
        """Current estimate (the prior's object with the fitted fields replaced)."""
        return self._prior.replace(
            **{n: float(np.exp(v)) for n, v in zip(self.fit, self._z, strict=True)}
        )

    @property
    def covariance(self) -> np.ndarray:
        """Posterior covariance (k, k) in the fields' units (delta method from log space)."""
        p = np.exp(self._z)
        return self._cov_z * np.outer(p, p)

    @property
    def stderr(self) -> dict:
        """Posterior standard deviation per fitted field, in its unit."""
        return {
            n: float(s) for n, s in zip(self.fit, np.sqrt(np.diag(self.covariance)), strict=True)
        }

    @property
    def n_trials(self) -> int:
        return len(self._rows)

    @property
    def trials(self) -> Trials | None:
        """The trials seen so far (or None)."""
        if not self._rows:
            return None
        cols = np.array(self._rows, float).T
        return Trials(**dict(zip(NUMERIC, cols, strict=True)))

    # -- updates ----------------------------------------------------------------------------
    @x64
    def update(self, theta0, omega0, d, g_p, alpha, theta_f_measured, *, v_perp=None,
               v_radial=0.0, omega_g=0.0, t_brake=None) -> ObjectParams:  # fmt: skip
        """Add one observed trial (rad, rad/s, m, m/s^2, rad, rad) and re-estimate.

        A stop-model trial (``jaxpivot.fit.trials``) passes ``omega0=None`` and ``t_brake`` (s,
        > 0), ``v_perp`` (m/s), optionally ``v_radial`` (m/s) and ``omega_g`` (rad/s).
        Returns the new estimate (also ``.params``); ``.stderr`` and ``.covariance`` follow.
        """
        self._rows.append(self._row(theta0, omega0, d, g_p, alpha, theta_f_measured,
                                    (v_perp, v_radial, omega_g, t_brake)))  # fmt: skip
        trials = self.trials
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FitWarning)
            out = solve(
                trials,
                self.params,
                self.fit,
                loss=self.loss,
                f_scale=self.f_scale,
                noise_std=self.noise_std,
                prior_mean=self._z_prior[None],
                prior_prec=self._prec[None],
                init="grid",
                n_starts=2,
                max_iter=self.max_iter,
            )
            res = finish(out, self.fit)
        self._z = np.asarray(out.lm.z[0], float)
        cov_z = res.covariance[0] / np.outer(np.exp(self._z), np.exp(self._z))
        self._cov_z = cov_z if np.all(np.isfinite(cov_z)) else self._cov_z
        self.warnings = res.warnings[0]
        self.history.append(self.params)
        return self.params

    def _row(self, theta0, omega0, d, g_p, alpha, theta_f, stop) -> tuple[float, ...]:
        """A checked trial in ``trials.NUMERIC`` order (NaN for the fields of the other kind)."""
        stop_trial = stop[3] is not None
        if stop_trial == (omega0 is not None) or stop_trial != (stop[0] is not None):
            raise InvalidInputError(
                "a trial is impulsive (omega0) or stop-model (omega0=None, t_brake and v_perp), "
                f"got omega0={omega0!r}, v_perp={stop[0]!r}, t_brake={stop[3]!r}"
            )
        vals = (theta0, np.nan if stop_trial else omega0, d, g_p, alpha, theta_f,
                *(stop if stop_trial else (np.nan,) * 4))  # fmt: skip
        row = tuple(float(v) for v in vals)
        used = (row[0], *row[2:6], *(row[6:] if stop_trial else row[1:2]))  # this kind's fields
        if not all(np.isfinite(used)):
            raise InvalidInputError(f"trial values must be finite, got {row!r}")
        if not 0 < row[2] < float(np.max(self._prior.d0)):
            raise InvalidInputError(f"finger distance d={row[2]!r} m must be in (0, d0)")
        if row[3] < 0:
            raise InvalidInputError(f"g_p must be >= 0 m/s^2, got {row[3]!r}")
        if stop_trial and not row[-1] > 0:
            raise InvalidInputError(f"t_brake must be > 0 s, got {row[-1]!r}")
        return row

    # -- predictions ------------------------------------------------------------------------
    def predict(self, theta0, omega0, d, g_p, alpha):
        """Rest angle (rad) under the current estimate; broadcasts like ``rest_angle``."""
        return rest_angle(self.params, theta0, omega0, d, g_p, alpha)

    @x64
    def _jacobian(self, conds):
        base, z = prepare(self.params, self.fit, 1)
        conds = tuple(
            np.atleast_1d(np.asarray(c, float))[None] for c in np.broadcast_arrays(*conds)
        )
        th, J, reg = _lm.evaluate(
            z, base, conds, np.ones_like(conds[0]), fit=self.fit, jac=True, **OPTIONS
        )
        return th[0], J[0], reg[0]

    def predict_std(self, theta0, omega0, d, g_p, alpha):
        """(theta_f, its standard deviation from the coefficients' uncertainty), rad, (n,)."""
        th, J, _ = self._jacobian((theta0, omega0, d, g_p, alpha))
        return th, np.sqrt(np.einsum("ni,ij,nj->n", J, self._cov_z, J))

    def propose_next(
        self,
        theta0,
        g_p,
        alpha,
        *,
        theta_d=None,
        d_set=PAPER_FINGER_DISTANCES,
        omega_range=(1.0, PAPER_OMEGA_MAX),
        n_omega=21,
        overshoot=PAPER_TOLERANCE,
    ) -> Proposal:
        """The (d, omega0) for the next trial that most reduces the uncertainty (D-optimal).

        Args:
            theta0: current object angle, rad. g_p (m/s^2), alpha (rad): gravity at the pose
                where the next pivot happens.
            theta_d: optional goal angle, rad. Then omega0 turns towards it (sign) and
                candidates predicted to pass it by more than ``overshoot`` rad are dropped
                (all dropped: the least overshooting one is taken).
            d_set: candidate finger distances, m (below d0). omega_range: (lo, hi) magnitudes
                of omega0, rad/s, with ``n_omega`` values (the paper uses up to 21 rad/s).

        The candidates (len(d_set) * n_omega) are simulated in one batched call with the
        forward-mode Jacobian; the gain of a candidate with sensitivity g (log space) is
        log(1 + g Sigma g^T / noise^2), Sigma the current posterior covariance. Candidates
        whose outcome is not close to linear over the posterior (near a bifurcation) are
        skipped while others remain (see ``_linear_enough``).
        """
        d_set = np.asarray(d_set, float).ravel()
        if d_set.size == 0 or np.any(d_set <= 0) or np.any(d_set >= float(np.max(self._prior.d0))):
            raise InvalidInputError(f"d_set must be non-empty, in (0, d0), got {d_set!r}")
        lo, hi = (float(v) for v in omega_range)
        if not 0 <= lo <= hi:
            raise InvalidInputError(f"omega_range must be 0 <= lo <= hi rad/s, got {omega_range!r}")
        sign = 1.0 if theta_d is None or theta_d >= theta0 else -1.0
        dd, ww = np.meshgrid(d_set, sign * np.linspace(lo, hi, int(n_omega)), indexing="ij")
        dd, ww = dd.ravel(), ww.ravel()
        th, J, reg = self._jacobian((theta0, ww, dd, g_p, alpha))
        var = np.einsum("ni,ij,nj->n", J, self._cov_z, J)
        gain = np.log1p(var / self.noise_std**2)
        valid = np.isin(reg, [int(Regime.STICK), int(Regime.CREEP)]) & np.isfinite(gain)
        linear = valid & self._linear_enough(th, J, reg, (theta0, ww, dd, g_p, alpha))
        valid = linear if np.any(linear) else valid
        if theta_d is not None:
            valid = _not_past_goal(valid, sign * (th - theta_d), overshoot)
        if not np.any(valid):
            raise InvalidInputError("no candidate trial simulates to a rest angle")
        i = int(np.argmax(np.where(valid, gain, -np.inf)))
        return Proposal(
            float(dd[i]), float(ww[i]), float(th[i]), float(np.sqrt(var[i])), float(gain[i]),
            int(valid.sum()),
        )

    @x64
    def _linear_enough(self, th, J, reg, conds):
        """Candidates whose outcome stays linear in the coefficients over +-1 posterior sigma.

        The information gain is a linearisation; near a bifurcation (a swing that ends near the
        unstable top and may fall either way, or that switches regime) it is huge and false,
        and such trials are slow to simulate and fit. Each candidate is re-simulated at the
        2k sigma points z +- sqrt(l_i) v_i of the posterior; it is kept if every one ends in
        the same regime and within 25 % (plus the noise) of the linear prediction.
        """
        lam, vec = np.linalg.eigh(self._cov_z)
        deltas = (np.sqrt(np.maximum(lam, 0.0)) * vec).T  # (k, k) rows: principal sigma steps
        deltas = np.concatenate([deltas, -deltas])
        base, _ = prepare(self.params, self.fit, len(deltas))
        z = self._z[None] + deltas
        conds = tuple(
            np.broadcast_to(np.asarray(c, float), th.shape)[None].repeat(len(z), 0) for c in conds
        )
        th_s, _, reg_s = _lm.evaluate(
            z, base, conds, np.ones_like(conds[0]), fit=self.fit, jac=False, **OPTIONS
        )
        lin = th[None] + deltas @ J.T
        ok = np.all(reg_s == reg[None], 0)
        return ok & np.all(np.abs(th_s - lin) <= 0.25 * np.abs(lin - th[None]) + self.noise_std, 0)

    def __repr__(self) -> str:
        body = ", ".join(
            f"{n}={_value(self.params, n):.4g}+-{s:.2g}" for n, s in self.stderr.items()
        )
        return f"OnlineEstimator({body}, n_trials={self.n_trials})"


def _not_past_goal(valid, past, overshoot):
    """Candidates that pass the goal by at most ``overshoot`` rad (``past``: signed distance
    beyond the goal, rad); if none, the least overshooting valid ones."""
    keep = valid & (past <= overshoot)
    if not np.any(keep):
        keep = valid & (past <= np.min(np.where(valid, past, np.inf)))
    return keep
