"""The on-line loop's instantaneous station pivot (the paper's model, eq. 6's stop with a
motion along +-r_perp at the station, up to omega_max): the step
:func:`jaxpivot.sim.executor.execute_online` runs with ``stop_model="instantaneous"``.

Every run's action (d, omega0) from its reading to theta_d under its own estimate is chosen in
one batched :func:`jaxpivot.action.solve.solve_actions` call; the true object swings with the
executed action (``swing_flat``); the estimator adds an impulsive trial. Angles in rad.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxpivot.action.noise import executed_omega
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.sim.correction import _perturbed, swing_flat


@dataclasses.dataclass(eq=False)
class Instantaneous:
    """The instantaneous station pivot (eq. 6's stop, the paper's model): the action
    (d, omega0) by ``solve_actions`` for all runs at once, the swing of ``swing_flat``."""

    nominal: ObjectParams
    options: dict
    theta_d: float
    seed: int
    stop_model: str = "instantaneous"
    refused: tuple = ()
    act: object = None

    def choose(self, k, st, go, reading, mu, sk) -> np.ndarray:
        self.act = _actions(mu, sk, reading, self.theta_d, st, self.nominal, self.options,
                            self.seed + k)  # fmt: skip
        return np.asarray(self.act.feasible, bool)

    def execute(self, true_params, noise, e, th, ob, st) -> np.ndarray:
        return _swing(true_params, noise, e, th, ob, self.act, st)

    def record(self, rec, motion, k, go_ok) -> None:
        rec["d"][:, k] = np.where(go_ok, self.act.d, np.nan)
        rec["predicted"][:, k] = np.where(go_ok, self.act.theta_f, np.nan)
        motion[:, k] = go_ok

    def learn(self, est, mask, before, after, mu_out, sk_out, st) -> None:
        _update(est, mask, before, self.act, st, after, mu_out, sk_out)


def _actions(mu, sk, reading, theta_d, st, nominal, options, seed):
    """Every run's action at station ``st`` under its own estimate (one batched call)."""
    from jaxpivot.action.solve import solve_actions

    params = nominal.replace(mu=np.asarray(mu, float), sigma_k=np.asarray(sk, float))
    start = np.nan_to_num(reading, nan=theta_d + 1.0)  # dropped runs: any finite task
    return solve_actions(params, start, theta_d, st.g_p, st.alpha, seed=seed, **options)


def _swing(true_params, noise, e, theta_true, reading, act, st):
    """The true object's rest angle after the executed action (eq. 6's instantaneous stop, the
    motion along +-r_perp at the reading: phi 0 or pi), rad (n,); NaN where it is dropped."""
    omega0 = np.asarray(act.omega0, float)
    phi = np.where(omega0 >= 0, 0.0, math.pi)
    w = executed_omega(omega0, phi, e.speed, e.direction, np.nan_to_num(theta_true - reading))
    params = _perturbed(true_params, e.mu_factor, e.sigma_k_factor, noise.friction)
    tf, _ = swing_flat(params, np.nan_to_num(theta_true), w, np.asarray(act.d, float) + e.d,
                       st.g_p, st.alpha)  # fmt: skip
    return np.where(np.isfinite(theta_true), tf, np.nan)


def _update(est, mask, before, act, st, after, mu_out, sk_out) -> None:
    """Add each masked run's trial to its estimator; write the new mu, sigma_k in place."""
    for i in np.flatnonzero(mask):
        p = est[i].update(float(before[i]), float(act.omega0[i]), float(act.d[i]), st.g_p,
                          st.alpha, float(after[i]))  # fmt: skip
        mu_out[i], sk_out[i] = float(p.mu), float(p.sigma_k)
