"""Synthetic trial logs from known coefficients, for tests, benchmarks and studies of a fit.

Conditions are drawn at random like a robot's pivots at random poses; the rest angles are the
model's (``swing_core`` through the fits' fixed-size kernel, at the swing's default tolerances)
plus Gaussian camera noise.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxpivot._x64 import x64
from jaxpivot.fit import _lm
from jaxpivot.fit.trials import Trials
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams

_DEG = np.pi / 180


def simulate_trials(
    params: ObjectParams,
    n: int,
    seed: int = 0,
    noise_deg: float = 2.0,
    *,
    batch: int | None = None,
    theta0_deg=(-30.0, 30.0),
    omega_range=(8.0, 21.0),
    d_set=PAPER_FINGER_DISTANCES,
    g_p_range=(0.0, 9.81),
    alpha_deg=(-180.0, 180.0),
    object_id: str = "sim",
) -> Trials:
    """Synthetic trials from known coefficients, for tests and benchmarks.

    Conditions are drawn uniformly: theta0 in ``theta0_deg`` (deg), |omega0| in ``omega_range``
    (rad/s, the paper's upper bound 21) with a random sign, d from ``d_set`` (m, default the
    paper's five distances), g_p in ``g_p_range`` (m/s^2: the plane of rotation anywhere from
    horizontal to vertical) and alpha in ``alpha_deg``. theta_f is the model's rest angle plus
    Gaussian noise of ``noise_deg`` degrees (the paper's camera accuracy is about 2 deg).

    Default ranges and why: |omega0| of 8-21 rad/s because, with the paper's coefficients, a
    slower swing travels about 10 deg or less, a few times the camera noise, so it says little;
    gravity and alpha anywhere (random poses). About a quarter of the trials then end in creep
    (gravity beats the Coulomb level: theta_f depends on sigma_k but not on mu); none are static.

    Args:
        params: the true object (scalar fields).
        n: trials per log. seed: random seed. noise_deg: measurement noise std, deg.
        batch: if given, ``batch`` independent logs stacked to shape ``(batch, n)``.

    Example:
        >>> t = simulate_trials(ObjectParams.paper(), 8, seed=1)  # doctest: +SKIP
    """
    rng = np.random.default_rng(seed)
    shape = (n,) if batch is None else (batch, n)
    conds = _draw_conditions(rng, shape, theta0_deg, omega_range, d_set, g_p_range, alpha_deg)
    theta_f = _model_rest_angles(params, conds).reshape(shape)
    theta_f = theta_f + rng.normal(0.0, noise_deg * _DEG, shape)
    extra = {} if batch is not None else {"object": (object_id,) * n, "notes": ("simulated",) * n}
    return Trials(*conds, theta_f=theta_f, **extra)


def _draw_conditions(rng, shape, theta0_deg, omega_range, d_set, g_p_range, alpha_deg):
    """Random (theta0 rad, omega0 rad/s signed, d m, g_p m/s^2, alpha rad), each of ``shape``."""
    theta0 = rng.uniform(*theta0_deg, shape) * _DEG
    omega0 = rng.uniform(*omega_range, shape) * rng.choice([-1.0, 1.0], shape)
    d = rng.choice(np.asarray(d_set, float), shape)
    g_p = rng.uniform(*g_p_range, shape)
    alpha = rng.uniform(*alpha_deg, shape) * _DEG
    return theta0, omega0, d, g_p, alpha


@x64
def _model_rest_angles(params: ObjectParams, conds) -> np.ndarray:
    """The model's rest angles (1, N) at the swing's default tolerances (rtol 1e-6), through
    the fixed-size kernel of the fits (compiled once for every n and batch size)."""
    flat = tuple(np.reshape(x, (1, -1)) for x in conds)
    base = {
        f.name: (
            None
            if getattr(params, f.name) is None
            else np.atleast_1d(np.asarray(getattr(params, f.name), float))
        )
        for f in dataclasses.fields(params)
    }
    theta_f, _, _ = _lm.evaluate(
        np.log(base["mu"])[None], base, flat, np.ones_like(flat[0]), fit=("mu",), jac=False,
        rtol=1e-6, max_steps=4000,
    )
    return theta_f
