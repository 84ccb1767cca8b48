"""The optimal pivoting action (paper sec. III-B, IV-B): a finger distance and an initial velocity.

Given the object, the initial angle ``theta0``, the wanted angle ``theta_d`` (rad) and the
gravity at the pivoting pose (``g_p`` in m/s^2, ``alpha`` in rad), find a finger distance ``d``
(m) from the allowed set and an initial angular velocity ``omega0`` (rad/s, ``|omega0| <=
omega_max``, signed towards ``theta_d - theta0``) whose rest angle lies within ``delta`` (rad) of
``theta_d`` (the reward of eq. 5). Methods (objects owning their options, in
:mod:`jaxpivot.action.methods`; their names stand for the default objects):

* :class:`Grid` / ``"grid"``: every (d, omega0) of a fine grid in one batched call; the centre
  of the widest contiguous success interval in omega0 over all d.
* :class:`Refine` / ``"refine"`` (default): a coarse grid, then Newton's method on omega0 per d
  (derivative by ``jax.jvp`` through the swing, bisection where theta_f(omega0) jumps) so that
  theta_f hits theta_d, and the band edges theta_d +- delta; the d with the widest margin wins.
* :class:`Robust` / ``"robust"``: among refine's success intervals, the action with the highest
  Monte Carlo probability of success under a :class:`NoiseModel` (see
  :mod:`jaxpivot.action.robust`).
* :class:`QLearning` / ``"qlearning"``: the paper's tabular Q-learning (see
  :mod:`jaxpivot.action.qlearning`).

``margin`` is in rad/s: how far omega0 may move either way and still land within delta (the
success interval is ``interval``, signed like omega0). For ``grid`` it is measured to the last
grid success on each side; for ``refine`` and ``robust`` to the refined band edges.

Example:
    >>> a = solve_action(ObjectParams.paper(), np.deg2rad(24), 0.0, 9.7, np.deg2rad(-169))
    >>> a.d, a.omega0, a.feasible  # doctest: +SKIP
    >>> solve_action(P, t0, td, g, al, method=Robust(n_samples=128))  # doctest: +SKIP
    >>> solve_action(P, t0, td, g, al, method="robust", n_samples=128)  # the same
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from typing import NamedTuple

import jax
import numpy as np

import jaxpivot._checks as _checks
from jaxpivot._x64 import x64
from jaxpivot.action import _search
from jaxpivot.action.methods import Grid, Method, QLearning, Robust, resolve_method
from jaxpivot.action.types import (
    COARSE_MULTIPLE,
    SWING_OPTS,
    Action,
    Actions,
    ActionStatus,
    Choice,
    _real,
    check_options,
    check_task,
    finger_distances,
    omega_grid,
    valid_tasks,
)
from jaxpivot.errors import InvalidInputError
from jaxpivot.kernels import store as _kernel_store
from jaxpivot.pivot.batching import pad_lanes, padded_length
from jaxpivot.pivot.params import PAPER_OMEGA_MAX, PAPER_TOLERANCE, ObjectParams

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


class _Tasks(NamedTuple):
    """Tasks flattened and padded to a few lane counts (:mod:`jaxpivot.pivot.batching`)."""

    params: ObjectParams  # leaves scalar (one task) or (Tp,)
    theta0: np.ndarray  # (Tp,) rad
    theta_d: np.ndarray  # (Tp,) rad
    g_p: np.ndarray  # (Tp,) m/s^2
    alpha: np.ndarray  # (Tp,) rad
    shape: tuple[int, ...]  # the tasks' broadcast shape S
    count: int  # T = prod(S)
    valid: np.ndarray  # (T,) bool: ActionStatus.INVALID_INPUT where False

    @property
    def lanes(self):
        return self.params, self.theta0, self.theta_d, self.g_p, self.alpha

    def cut(self, x) -> np.ndarray:
        """The first T lanes of ``x`` in the tasks' shape."""
        return np.asarray(x)[: self.count].reshape(self.shape)


def _flatten_tasks(params, theta0, theta_d, g_p, alpha) -> _Tasks:
    names = ("theta0", "theta_d", "g_p", "alpha")
    arrays = [_real(n, v) for n, v in zip(names, (theta0, theta_d, g_p, alpha), strict=True)]
    leaves = [np.asarray(x, float) for x in jax.tree_util.tree_leaves(params)]
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrays), *(x.shape for x in leaves))
    except ValueError as exc:
        raise InvalidInputError(f"task arrays and params do not broadcast: {exc}") from exc
    T = int(np.prod(shape))
    Tp = 1 if T == 1 else padded_length(T, minimum=8, power_of_two=True)  # few compiled shapes
    flat = lambda x: pad_lanes(np.broadcast_to(x, shape).reshape(-1), Tp)  # noqa: E731
    # batches always get (Tp,) leaves, one task scalar leaves (a (1,) leaf, as an estimator's
    # coefficients come, is one too): one compiled shape for scalar and array params alike
    one = lambda x: np.asarray(x, float).reshape(())  # noqa: E731
    p = jax.tree_util.tree_map(one if Tp == 1 else flat, params)
    valid = valid_tasks(*arrays, shape).reshape(-1)
    return _Tasks(p, *(flat(a) for a in arrays), shape, T, valid)


def run_search(params, theta0, theta_d, g_p, alpha, d, *, method, omega_max, delta):
    """Run ``method`` (:class:`Grid` or :class:`Refine`) on flat (T,) tasks.

    Returns (:class:`Choice`, :class:`PerDistance`) of numpy arrays.
    """
    grid = isinstance(method, Grid)
    # refine's coarse grid only brackets the roots: its length is rounded up (COARSE_MULTIPLE)
    omegas = omega_grid(omega_max, method.grid_step, multiple=1 if grid else COARSE_MULTIPLE)
    args = (params, theta0, theta_d, g_p, alpha, d, omegas, np.float64(delta))
    static = {"method": "grid" if grid else "refine", "swing_opts": SWING_OPTS,
              "max_iter": 0 if grid else int(method.max_iter)}  # fmt: skip
    return jax.device_get(_kernel_store.call(_search_jit, "action-search", args, static,
                                             probe=_kernel_store.nan_theta0))  # fmt: skip


def _choose(method: Method, tasks: _Tasks, d, omega_max, delta, seed):
    """(Choice (Tp,), success probability (Tp,) or None) of ``method`` for the flat tasks."""
    if isinstance(method, QLearning):
        from jaxpivot.action.qlearning import learn_batch

        res = learn_batch(
            *tasks.lanes, d, omega_max=omega_max, delta=delta, seed=seed, method=method
        )
        return res.chosen, None
    search = method.search() if isinstance(method, Robust) else method
    chosen, per_d = run_search(*tasks.lanes, d, method=search, omega_max=omega_max, delta=delta)
    if not isinstance(method, Robust):
        return chosen, None
    from jaxpivot.action.robust import robust_choice

    return robust_choice(*tasks.lanes, d, per_d, chosen, method=method, seed=seed, delta=delta)


def _actions(chosen: Choice, prob, tasks: _Tasks, d, name: str, delta) -> Actions:
    """The :class:`Actions` record of a choice: signed velocities, the tasks' shape, status."""
    s = np.where(np.asarray(tasks.theta_d) >= np.asarray(tasks.theta0), 1.0, -1.0)
    cut = tasks.cut
    valid = tasks.valid.reshape(tasks.shape)
    ok = cut(chosen.ok).astype(bool) & valid
    ends = np.sort(np.stack([s * chosen.lo, s * chosen.hi]), axis=0)
    status = np.where(ok, ActionStatus.FEASIBLE, ActionStatus.INFEASIBLE)
    return Actions(
        d=cut(d[chosen.index]),
        omega0=cut(s * chosen.omega),
        theta_f=cut(np.asarray(tasks.theta_d) + s * chosen.e),
        feasible=ok,
        margin=np.where(ok, cut(chosen.margin), 0.0),
        interval_lo=np.where(ok, cut(ends[0]), np.nan),
        interval_hi=np.where(ok, cut(ends[1]), np.nan),
        status=np.where(valid, status, ActionStatus.INVALID_INPUT).astype(int),
        theta0=cut(tasks.theta0),
        theta_d=cut(tasks.theta_d),
        method=name,
        delta=float(delta),
        success_probability=None if prob is None else cut(prob),
    )


def _check_params(params, *, scalar: bool = False) -> None:
    if not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be an ObjectParams, got {type(params).__name__}")
    if scalar and any(np.ndim(v) for v in jax.tree_util.tree_leaves(params)):
        raise InvalidInputError("params must have scalar fields here (use solve_actions)")


@x64
def solve_actions(
    params: ObjectParams,
    theta0,
    theta_d,
    g_p,
    alpha,
    *,
    method: str | Method = "refine",
    d_set=None,
    d_range=None,
    n_d: int = 9,
    omega_max: float = PAPER_OMEGA_MAX,
    delta: float = PAPER_TOLERANCE,
    seed: int = 0,
    **options,
) -> Actions:
    """Actions for many tasks at once (arrays broadcast like numpy, params fields too).

    Tasks with NaN or infinite inputs or ``g_p < 0`` get ``status``
    ``ActionStatus.INVALID_INPUT`` (2) and ``feasible`` False; nothing raises per task. The
    method, its options and d_set, omega_max, delta are validated and raise
    :class:`InvalidInputError`. Arguments as for :func:`solve_action`.
    """
    m = resolve_method(method, **options)
    _checks.seed("seed", seed, None)
    _check_params(params)
    check_options(omega_max, delta)
    d = finger_distances(params, d_set, d_range, n_d)
    if not isinstance(m, QLearning):
        d = pad_lanes(d, padded_length(d.size, multiple=5))  # D: fewer compiled shapes
    tasks = _flatten_tasks(params, theta0, theta_d, g_p, alpha)
    chosen, prob = _choose(m, tasks, d, omega_max, delta, seed)
    return _actions(chosen, prob, tasks, d, m.name, delta)


def _reason(a: Actions, d, omega_max) -> str:
    err = float(a.theta_f.reshape(-1)[0] - a.theta_d.reshape(-1)[0])
    w = float(a.omega0.reshape(-1)[0])
    td, tf = float(a.theta_d.reshape(-1)[0]), float(a.theta_f.reshape(-1)[0])
    msg = (
        f"no finger distance in {np.round(d, 5).tolist()} m with |omega0| <= {omega_max:g} rad/s "
        f"brings the object within delta={a.delta:g} rad of theta_d={td:.4f} rad; nearest "
        f"theta_f={tf:.4f} rad (error {err:+.4f} rad, {math.degrees(err):+.2f} deg) at "
        f"d={float(a.d.reshape(-1)[0]):g} m, omega0={w if abs(w) >= 5e-4 else 0.0:.3f} rad/s"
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
    method: str | Method = "refine",
    d_set=None,
    d_range=None,
    n_d: int = 9,
    omega_max: float = PAPER_OMEGA_MAX,
    delta: float = PAPER_TOLERANCE,
    seed: int = 0,
    **options,
) -> Action:
    """The pivoting action for one task (angles rad, g_p m/s^2 >= 0); see the module docstring.

    Raises :class:`InvalidInputError` on NaN inputs, g_p < 0, d >= d0 in the set, omega_max <=
    0, delta <= 0, an unknown method or an option the method does not take. An infeasible task
    returns ``feasible=False`` with the nearest theta_f and a ``reason``; call
    ``.raise_if_infeasible()`` to turn that into an exception.

    Args:
        method: :class:`Refine` (default), :class:`Grid`, :class:`Robust`, :class:`QLearning`,
            or the name of one ("refine", "grid", "robust", "qlearning"), meaning its defaults.
        d_set: allowed finger distances, m (default the paper's five); or ``d_range=(lo, hi)``
            searched at ``n_d`` values. omega_max: rad/s. delta: tolerance, rad.
        seed: the random seed of Robust and QLearning (Refine and Grid are deterministic).
        options: fields of the method (e.g. ``grid_step``, ``noise``, ``n_samples``,
            ``epsilon``; see :mod:`jaxpivot.action.methods`), set on it; None keeps the default.
    """
    m = resolve_method(method, **options)
    _checks.seed("seed", seed, None)
    _check_params(params, scalar=True)
    check_task(theta0, theta_d, g_p, alpha)
    if isinstance(m, QLearning):
        from jaxpivot.action.qlearning import learn

        check_options(omega_max, delta)
        d = finger_distances(params, d_set, d_range, n_d)
        return learn(
            params, theta0, theta_d, g_p, alpha, d_set=d, omega_max=omega_max, delta=delta,
            seed=seed, method=m,
        ).action  # fmt: skip
    a = solve_actions(
        params, theta0, theta_d, g_p, alpha, method=m, d_set=d_set, d_range=d_range, n_d=n_d,
        omega_max=omega_max, delta=delta, seed=seed,
    )  # fmt: skip
    out = a.action(0)
    if not out.feasible:
        d = finger_distances(params, d_set, d_range, n_d)
        out = dataclasses.replace(out, reason=_reason(a, d, omega_max))
    return out
