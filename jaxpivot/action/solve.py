"""The optimal pivoting action (paper sec. III-B, IV-B): a finger distance and an initial velocity.

Given the object, the initial angle ``theta0``, the wanted angle ``theta_d`` (rad) and the
gravity at the pivoting pose (``g_p`` in m/s^2, ``alpha`` in rad), find a finger distance ``d``
(m) from the allowed set and an initial angular velocity ``omega0`` (rad/s, ``|omega0| <=
omega_max``, signed towards ``theta_d - theta0``) whose rest angle lies within ``delta`` (rad) of
``theta_d`` (the reward of eq. 5). Methods:

* ``"grid"``: every (d, omega0) of a fine grid in one batched call; the centre of the widest
  contiguous success interval in omega0 over all d.
* ``"refine"`` (default): a coarse grid, then Newton's method on omega0 per d (derivative by
  ``jax.jvp`` through the swing, bisection where theta_f(omega0) jumps) so that theta_f hits
  theta_d, and the band edges theta_d +- delta; the d with the widest margin wins.
* ``"robust"``: among refine's success intervals, the action with the highest Monte Carlo
  probability of success under :class:`ActionNoise` (see :mod:`jaxpivot.action.robust`).
* ``"qlearning"``: the paper's tabular Q-learning (see :mod:`jaxpivot.action.qlearning`).

``margin`` is in rad/s: how far omega0 may move either way and still land within delta (the
success interval is ``interval``, signed like omega0). For ``grid`` it is measured to the last
grid success on each side; for ``refine`` and ``robust`` to the refined band edges.

Example:
    >>> a = solve_action(ObjectParams.paper(), np.deg2rad(24), 0.0, 9.7, np.deg2rad(-169))
    >>> a.d, a.omega0, a.feasible  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial

import jax
import numpy as np

from jaxpivot._x64 import x64
from jaxpivot.action import _search
from jaxpivot.action.robust import ActionNoise  # noqa: F401  (re-exported)
from jaxpivot.action.types import (
    SWING_OPTS,
    Action,
    Actions,
    _real,
    check_options,
    check_task,
    finger_distances,
    omega_grid,
)
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.params import (
    PAPER_OMEGA_MAX,
    PAPER_TOLERANCE,
    ObjectParams,
)

METHODS = ("refine", "grid", "robust", "qlearning")


# ---------------------------------------------------------------------------------------------
# jitted cores (built once per shape and option set)


@partial(jax.jit, static_argnames=("method", "swing_opts", "max_iter"))
def _search_jit(
    params, theta0, theta_d, g_p, alpha, d_set, omegas, delta, *, method, swing_opts, max_iter
):
    opts = dict(swing_opts)
    if method == "grid":
        per_d = _search.grid_core(params, theta0, theta_d, g_p, alpha, d_set, omegas, delta, opts)
    else:
        per_d = _search.refine_core(
            params, theta0, theta_d, g_p, alpha, d_set, omegas, delta, opts, max_iter
        )
    return _search.choose(per_d, omegas), per_d


def _flatten_tasks(params, theta0, theta_d, g_p, alpha):
    arrays = [
        _real(n, v)
        for n, v in (("theta0", theta0), ("theta_d", theta_d), ("g_p", g_p), ("alpha", alpha))
    ]
    leaves = [np.asarray(x, float) for x in jax.tree_util.tree_leaves(params)]
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrays), *(x.shape for x in leaves))
    except ValueError as exc:
        raise InvalidInputError(f"task arrays and params do not broadcast: {exc}") from exc
    T = int(np.prod(shape))
    Tp = 1 if T == 1 else max(8, 1 << (T - 1).bit_length())  # few compiled shapes
    flat = lambda x: np.pad(np.broadcast_to(x, shape).reshape(-1), (0, Tp - T), mode="edge")  # noqa: E731
    # batches always get (Tp,) leaves: one compiled shape for scalar and array params alike
    p = params if Tp == 1 else jax.tree_util.tree_map(flat, params)
    valid = np.all([np.isfinite(np.broadcast_to(a, shape)) for a in arrays], axis=0).reshape(-1)
    return p, [flat(a) for a in arrays], shape, T, valid


def run_search(
    params, theta0, theta_d, g_p, alpha, d, *, method, omega_max, delta, step, max_iter=16
):
    """Run grid or refine on flat (T,) tasks; returns (chosen dict, per_d dict) of numpy."""
    omegas = omega_grid(omega_max, step)
    out = _search_jit(
        params,
        theta0,
        theta_d,
        g_p,
        alpha,
        d,
        omegas,
        np.float64(delta),
        method=method,
        swing_opts=SWING_OPTS,
        max_iter=int(max_iter),
    )
    return jax.device_get(out)


DEFAULT_STEPS = {"grid": 0.05, "refine": 1.5}


@x64
def solve_actions(
    params: ObjectParams,
    theta0,
    theta_d,
    g_p,
    alpha,
    *,
    method: str = "refine",
    d_set=None,
    d_range=None,
    n_d: int = 9,
    omega_max: float = PAPER_OMEGA_MAX,
    delta: float = PAPER_TOLERANCE,
    grid_step: float | None = None,
    noise=None,
    seed: int = 0,
    n_samples: int = 64,
    **qlearning_options,
) -> Actions:
    """Actions for many tasks at once (arrays broadcast like numpy, params fields too).

    Tasks with NaN inputs get ``status`` 2 and ``feasible`` False; nothing raises per task.
    Options (d_set, omega_max, delta) are validated and raise :class:`InvalidInputError`.
    ``grid_step`` (rad/s) is the omega0 grid spacing (grid 0.05, refine's coarse grid 1.5).
    """
    if method not in METHODS:
        raise InvalidInputError(f"method must be one of {METHODS}, got {method!r}")
    if not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be an ObjectParams, got {type(params).__name__}")
    check_options(omega_max, delta)
    d = finger_distances(params, d_set, d_range, n_d)
    if method != "qlearning":
        d = np.pad(d, (0, -d.size % 5), mode="edge")  # D a multiple of 5: fewer compiled shapes
    p, (t0, td, gp, al), shape, T, valid = _flatten_tasks(params, theta0, theta_d, g_p, alpha)
    prob = None
    if method == "qlearning":
        from jaxpivot.action.qlearning import learn_batch

        res = learn_batch(
            p, t0, td, gp, al, d, omega_max=omega_max, delta=delta, seed=seed, **qlearning_options
        )
        chosen = res.chosen
    else:
        step = grid_step or DEFAULT_STEPS["grid" if method == "grid" else "refine"]
        chosen, per_d = run_search(
            p,
            t0,
            td,
            gp,
            al,
            d,
            method="grid" if method == "grid" else "refine",
            omega_max=omega_max,
            delta=delta,
            step=step,
        )
        if method == "robust":
            from jaxpivot.action.robust import robust_choice

            chosen, prob = robust_choice(
                p,
                t0,
                td,
                gp,
                al,
                d,
                per_d,
                chosen,
                noise=noise,
                seed=seed,
                n_samples=n_samples,
                delta=delta,
            )
    s = np.where(np.asarray(td) >= np.asarray(t0), 1.0, -1.0)
    cut = lambda x: np.asarray(x)[:T].reshape(shape)  # noqa: E731
    ok = cut(chosen["ok"]).astype(bool) & valid.reshape(shape)
    w, lo, hi = chosen["omega"], chosen["lo"], chosen["hi"]
    ends = np.sort(np.stack([s * lo, s * hi]), axis=0)
    return Actions(
        d=cut(d[chosen["index"]]),
        omega0=cut(s * w),
        theta_f=cut(np.asarray(td) + s * chosen["e"]),
        feasible=ok,
        margin=np.where(ok, cut(chosen["margin"]), 0.0),
        interval_lo=np.where(ok, cut(ends[0]), np.nan),
        interval_hi=np.where(ok, cut(ends[1]), np.nan),
        status=np.where(valid.reshape(shape), np.where(ok, 0, 1), 2),
        theta0=cut(t0),
        theta_d=cut(td),
        method=method,
        delta=float(delta),
        success_probability=None if prob is None else cut(prob),
    )


def _reason(a: Actions, params, d, omega_max) -> str:
    err = float(a.theta_f.reshape(-1)[0] - a.theta_d.reshape(-1)[0])
    w = float(a.omega0.reshape(-1)[0])
    td, tf = float(a.theta_d.reshape(-1)[0]), float(a.theta_f.reshape(-1)[0])
    msg = (
        f"no finger distance in {np.round(d, 5).tolist()} m with |omega0| <= {omega_max:g} rad/s "
        f"brings the object within delta={a.delta:g} rad of theta_d={td:.4f} rad; nearest "
        f"theta_f={tf:.4f} rad (error {err:+.4f} rad, {math.degrees(err):+.2f} deg) at "
        f"d={float(a.d.reshape(-1)[0]):g} m, omega0={w:.3f} rad/s"
    )
    if abs(abs(w) - omega_max) < 1e-9 and err * math.copysign(1.0, w) < 0:
        msg += "; the object stops short even at omega_max: a larger omega_max may help"
    return msg


@x64
def solve_action(
    params: ObjectParams,
    theta0,
    theta_d,
    g_p,
    alpha,
    *,
    method: str = "refine",
    d_set=None,
    d_range=None,
    n_d: int = 9,
    omega_max: float = PAPER_OMEGA_MAX,
    delta: float = PAPER_TOLERANCE,
    grid_step: float | None = None,
    noise=None,
    seed: int = 0,
    n_samples: int = 64,
    **qlearning_options,
) -> Action:
    """The pivoting action for one task (angles rad, g_p m/s^2); see the module docstring.

    Raises :class:`InvalidInputError` on NaN inputs, d >= d0 in the set, omega_max <= 0 or
    delta <= 0. An infeasible task returns ``feasible=False`` with the nearest theta_f and a
    ``reason``; call ``.raise_if_infeasible()`` to turn that into an exception.

    Args:
        method: "refine" (default), "grid", "robust" or "qlearning".
        d_set: allowed finger distances, m (default the paper's five); or ``d_range=(lo, hi)``
            searched at ``n_d`` values. omega_max: rad/s. delta: tolerance, rad.
        noise: :class:`ActionNoise` (robust; default ActionNoise()). seed: robust and qlearning.
        n_samples: Monte Carlo samples per candidate (robust).
        qlearning_options: see :func:`jaxpivot.action.qlearning.learn` (omega_step, epsilon, ...).
    """
    if not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be an ObjectParams, got {type(params).__name__}")
    check_task(theta0, theta_d, g_p, alpha)
    for name, x in zip(("params",), (params,), strict=True):
        if any(np.ndim(v) for v in jax.tree_util.tree_leaves(x)):
            raise InvalidInputError(f"{name} must have scalar fields here (use solve_actions)")
    if method == "qlearning":
        from jaxpivot.action.qlearning import learn

        check_options(omega_max, delta)
        d = finger_distances(params, d_set, d_range, n_d)
        return learn(
            params,
            theta0,
            theta_d,
            g_p,
            alpha,
            d_set=d,
            omega_max=omega_max,
            delta=delta,
            seed=seed,
            **qlearning_options,
        ).action
    a = solve_actions(
        params,
        theta0,
        theta_d,
        g_p,
        alpha,
        method=method,
        d_set=d_set,
        d_range=d_range,
        n_d=n_d,
        omega_max=omega_max,
        delta=delta,
        grid_step=grid_step,
        noise=noise,
        seed=seed,
        n_samples=n_samples,
    )
    out = a.action(0)
    if not out.feasible:
        out = dataclasses.replace(
            out, reason=_reason(a, params, finger_distances(params, d_set, d_range, n_d), omega_max)
        )
    return out
