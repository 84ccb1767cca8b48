"""Synthetic trial logs from known coefficients, for tests, benchmarks and studies of a fit.

Conditions are drawn at random like a robot's pivots at random poses; the rest angles are the
model's (impulsive trials: ``swing_core``; stop-model trials: ``stop_core`` in the braking
gripper; both through the fits' fixed-size kernel, at the swing's default tolerances) plus
Gaussian camera noise.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxpivot._x64 import x64
from jaxpivot.errors import InvalidInputError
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
    kind: str = "impulse",
    v_perp_range=(1.0, 2.4),
    v_radial_range=(0.0, 0.0),
    omega_g_range=(-2.0, 2.0),
    t_brake_range=(0.05, 0.3),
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

    Stop-model trials (``kind="stop"``, see ``jaxpivot.fit.trials``): the same conditions
    without omega0, and |v_perp| in ``v_perp_range`` (m/s, random sign; with the paper's object
    the impulsive limit omega = (m r / J) v_perp = 8.9 v_perp rad/s, so the default 1-2.4 m/s
    matches omega_range), v_radial in ``v_radial_range`` (m/s), omega_g in ``omega_g_range``
    (rad/s; exp2's waypoint leaves the gripper turning at -1.96 rad/s) and t_brake in
    ``t_brake_range`` (s; Baxter needs >= 0.24 s to stop from exp2's speed), all uniform.
    The impulsive conditions are drawn first, so a seed gives the same theta0, d, g_p and
    alpha for both kinds. With the defaults and the paper's object (1000 trials, seed 0): 54 %
    end sticking, 22 % creep and 24 % never move (a gentle braking at a tight grip stays below
    static friction: theta_f = theta0, informative only as an inequality); the median swing is
    13 deg.

    Args:
        params: the true object (scalar fields).
        n: trials per log. seed: random seed. noise_deg: measurement noise std, deg.
        batch: if given, ``batch`` independent logs stacked to shape ``(batch, n)``.
        kind: ``"impulse"`` (default) or ``"stop"``.

    Example:
        >>> t = simulate_trials(ObjectParams.paper(), 8, seed=1)  # doctest: +SKIP
    """
    if kind not in ("impulse", "stop"):
        raise InvalidInputError(f"kind must be 'impulse' or 'stop', got {kind!r}")
    rng = np.random.default_rng(seed)
    shape = (n,) if batch is None else (batch, n)
    conds = _draw_conditions(rng, shape, theta0_deg, omega_range, d_set, g_p_range, alpha_deg)
    stop = {}
    if kind == "stop":
        conds = (conds[0], np.full(shape, np.nan), *conds[2:])
        stop = _draw_stop(rng, shape, v_perp_range, v_radial_range, omega_g_range, t_brake_range)
    theta_f = _model_rest_angles(params, (*conds, *stop.values())).reshape(shape)
    theta_f = theta_f + rng.normal(0.0, noise_deg * _DEG, shape)
    extra = {} if batch is not None else {"object": (object_id,) * n, "notes": ("simulated",) * n}
    return Trials(*conds, theta_f=theta_f, **extra, **stop)


def _draw_conditions(rng, shape, theta0_deg, omega_range, d_set, g_p_range, alpha_deg):
    """Random (theta0 rad, omega0 rad/s signed, d m, g_p m/s^2, alpha rad), each of ``shape``."""
    theta0 = rng.uniform(*theta0_deg, shape) * _DEG
    omega0 = rng.uniform(*omega_range, shape) * rng.choice([-1.0, 1.0], shape)
    d = rng.choice(np.asarray(d_set, float), shape)
    g_p = rng.uniform(*g_p_range, shape)
    alpha = rng.uniform(*alpha_deg, shape) * _DEG
    return theta0, omega0, d, g_p, alpha


def _draw_stop(rng, shape, v_perp_range, v_radial_range, omega_g_range, t_brake_range) -> dict:
    """Random stop-model quantities {v_perp m/s signed, v_radial m/s, omega_g rad/s, t_brake s}."""
    lo, hi = (float(v) for v in t_brake_range)
    if not 0 < lo <= hi:
        raise InvalidInputError(f"t_brake_range must be 0 < lo <= hi s, got {t_brake_range!r}")
    return {
        "v_perp": rng.uniform(*v_perp_range, shape) * rng.choice([-1.0, 1.0], shape),
        "v_radial": rng.uniform(*v_radial_range, shape),
        "omega_g": rng.uniform(*omega_g_range, shape),
        "t_brake": rng.uniform(lo, hi, shape),
    }


@x64
def _model_rest_angles(params: ObjectParams, conds) -> np.ndarray:
    """The model's rest angles (1, N) at the swing's default tolerances (rtol 1e-6), through
    the fixed-size kernel of the fits (compiled once for every n and batch size); ``conds``:
    5 (impulsive) or 9 arrays (``_predict.CONDITIONS``)."""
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
