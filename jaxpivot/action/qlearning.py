"""The paper's tabular Q-learning of the pivoting action (sec. IV-B, VI-A), batched in JAX.

Setting: a one-step (bandit-like) episode. The state is the task; an action is a pair (d,
omega) from ``d_set x {0, omega_step, ..., omega_max}``; the reward after the swing is eq. (5),
1 if ``|theta_f - theta_d| <= delta`` else 0. As in the paper the velocity is always positive:
a negative rotation is learned in the mirrored reference ``theta -> -theta``, which maps
``(theta0, omega0, alpha, theta_d)`` to ``(-theta0, -omega0, -alpha, -theta_d)`` with the same
dynamics. The update of a terminal one-step episode is ``Q <- Q + lr (r - Q)``.

Policy: epsilon-greedy with random tie-breaking, with optimistic initial values (``q_init``
just below the reward 1): untried actions look better than tried failures, so the greedy
policy tries every action once before repeating one, and a success (Q rises above q_init)
becomes greedy at once. Learning stops when the greedy action is a success and has not changed
for ``patience`` episodes, or after ``max_episodes``.

Batching: each JAX call runs ``batch`` episodes per task, all chosen from the Q table at the
start of the call and applied in order afterwards (delayed updates). Greedy slots in one call
take distinct actions among those tied for the maximum (what sequential episodes would do
while they fail); with a unique maximum they all take it. Because rewards are deterministic,
the updates of repeated actions are applied exactly (``r + (1-lr)^n (Q - r)``). ``batch=1``
is the sequential algorithm. Seeded (``jax.random``) and reproducible.
"""

from __future__ import annotations

import dataclasses
import time
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxpivot._x64 import x64
from jaxpivot.action.methods import QLearning, resolve_method
from jaxpivot.action.types import (
    SWING_OPTS,
    Action,
    Choice,
    check_options,
    check_task,
    finger_distances,
    omega_grid,
)
from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.dynamics import swing_core
from jaxpivot.pivot.params import PAPER_OMEGA_MAX, PAPER_TOLERANCE, ObjectParams


def mirror(theta0, theta_d, alpha):
    """The positive-velocity reference: returns (s, s theta0, s theta_d, s alpha), s = +-1."""
    s = np.where(np.asarray(theta_d) >= np.asarray(theta0), 1.0, -1.0)
    return s, s * theta0, s * theta_d, s * alpha


def _lanes(params, shape):
    def one(x):
        x = jnp.asarray(x)
        return jnp.broadcast_to(x.reshape(x.shape + (1,) * (len(shape) - x.ndim)), shape)

    return jax.tree_util.tree_map(one, params)


class _Consts(NamedTuple):
    """What every episode reads: the mirrored tasks (T,), the action grid and the options."""

    params: object  # ObjectParams, leaves scalar or (T,)
    theta0: jax.Array  # rad
    theta_d: jax.Array  # rad
    g_p: jax.Array  # m/s^2
    alpha: jax.Array  # rad
    d_set: jax.Array  # (D,) m
    omegas: jax.Array  # (W,) rad/s
    epsilon: jax.Array
    learning_rate: jax.Array
    q_init: jax.Array
    delta: jax.Array  # rad
    patience: jax.Array  # episodes
    max_episodes: jax.Array


class _LearnState(NamedTuple):
    """Q-learning state of T tasks over A = D W actions.

    ``Q`` (T, A); ``key`` the PRNG key; ``theta_f`` (T, A) the last rest angle seen per action
    (NaN: untried), ``visits`` (T, A); per task (T,): ``episode``, ``first_success`` and
    ``greedy`` (-1: none yet), ``stable_since`` (episode of the last greedy change), ``done``.
    """

    Q: jax.Array
    key: jax.Array
    theta_f: jax.Array
    visits: jax.Array
    episode: jax.Array
    first_success: jax.Array
    greedy: jax.Array
    stable_since: jax.Array
    done: jax.Array


@partial(jax.jit, static_argnames=("batch", "swing_opts"))
def _step(consts: _Consts, st: _LearnState, *, batch, swing_opts) -> _LearnState:
    """``batch`` episodes for every task. consts: task arrays (T,) and the action grid."""
    Q, key = st.Q, st.key
    T, A = Q.shape
    W = consts.omegas.shape[0]
    key, k_tie, k_eps, k_rand = jax.random.split(key, 4)
    qmax = jnp.max(Q, axis=-1, keepdims=True)
    noisy = Q + 1e-9 * jax.random.uniform(k_tie, Q.shape)  # random tie-breaking
    _, top = jax.lax.top_k(noisy, batch)
    tied = jnp.take_along_axis(Q, top, axis=-1) == qmax
    greedy = jnp.where(tied, top, top[:, :1])
    explore = jax.random.uniform(k_eps, (T, batch)) < consts.epsilon
    a = jnp.where(explore, jax.random.randint(k_rand, (T, batch), 0, A), greedy)
    d, omega = consts.d_set[a // W], consts.omegas[a % W]
    col = lambda x: x[:, None]  # noqa: E731
    r = swing_core(
        _lanes(consts.params, (T, batch)),
        col(consts.theta0),
        omega,
        d,
        col(consts.g_p),
        col(consts.alpha),
        **dict(swing_opts),
    )
    thf = jnp.broadcast_to(r.theta_f, (T, batch))
    reward = (jnp.abs(thf - col(consts.theta_d)) <= consts.delta).astype(Q.dtype)
    live = ~st.done
    rows = jnp.broadcast_to(jnp.arange(T)[:, None], (T, batch))
    counts = jnp.zeros((T, A)).at[rows, a].add(col(live).astype(Q.dtype))
    r_a = jnp.zeros((T, A)).at[rows, a].max(reward)
    lr = consts.learning_rate
    Q_new = jnp.where(counts > 0, r_a + (1.0 - lr) ** counts * (Q - r_a), Q)
    seen = jnp.where(counts > 0, jnp.zeros((T, A)).at[rows, a].set(thf), st.theta_f)
    ep = st.episode
    first_b = jnp.argmax(reward > 0, axis=-1)
    got = live & (st.first_success < 0) & jnp.any(reward > 0, axis=-1)
    ep_new = ep + jnp.where(live, batch, 0)
    g_new = jnp.where(jnp.max(Q_new, axis=-1) > consts.q_init, jnp.argmax(Q_new, axis=-1), -1)
    changed = live & (g_new != st.greedy)
    stable_since = jnp.where(changed, ep_new, st.stable_since)
    done = st.done | ((g_new >= 0) & (ep_new - stable_since >= consts.patience))
    done = done | (ep_new >= consts.max_episodes)
    i32 = lambda x: x.astype(jnp.int32)  # noqa: E731  (argmax gives int64 under x64)
    return _LearnState(
        Q=Q_new,
        key=key,
        theta_f=seen,
        visits=st.visits + i32(counts),
        episode=i32(ep_new),
        first_success=i32(jnp.where(got, ep + first_b + 1, st.first_success)),
        greedy=i32(jnp.where(live, g_new, st.greedy)),
        stable_since=i32(stable_since),
        done=done,
    )


@dataclasses.dataclass(frozen=True)
class LearnResult:
    """Q-learning outcome for T tasks (flat arrays (T,) unless noted).

    ``chosen``: the greedy action as a :class:`Choice` (``index`` into d_set, ``omega``
    magnitude rad/s, ``e`` oriented error rad, ``margin``/``lo``/``hi`` from the known
    contiguous successes around it, ``ok``). ``q`` (T, D, W) the table; ``episodes`` used
    (= rollouts); ``first_success`` / ``stable`` episode counts (-1: never); ``time_*`` wall
    seconds after the first call was compiled (at the end of the call that saw the event).
    """

    chosen: Choice
    q: np.ndarray
    episodes: np.ndarray
    first_success: np.ndarray
    stable: np.ndarray
    time_first_success: np.ndarray
    time_stable: np.ndarray
    wall_time: float
    omegas: np.ndarray


def _constants(params, t0, td, g_p, al, d_set, omegas, delta, method: QLearning, budget):
    """The arrays every call of :func:`_step` reads (tasks already mirrored)."""
    return _Consts(
        params=params,
        theta0=jnp.asarray(t0),
        theta_d=jnp.asarray(td),
        g_p=jnp.asarray(g_p),
        alpha=jnp.asarray(al),
        d_set=jnp.asarray(d_set),
        omegas=jnp.asarray(omegas),
        epsilon=jnp.float64(method.epsilon),
        learning_rate=jnp.float64(method.learning_rate),
        q_init=jnp.float64(method.q_init),
        delta=jnp.float64(delta),
        patience=jnp.int32(method.patience),
        max_episodes=jnp.int32(budget),
    )


def _initial_state(T: int, A: int, q_init: float, seed: int) -> _LearnState:
    """The learning state before the first episode: every Q at the optimistic ``q_init``."""
    neg = jnp.full((T,), -1, jnp.int32)
    return _LearnState(
        Q=jnp.full((T, A), q_init, jnp.float64),
        key=jax.random.PRNGKey(int(seed)),
        theta_f=jnp.full((T, A), jnp.nan, jnp.float64),
        visits=jnp.zeros((T, A), jnp.int32),
        episode=jnp.zeros((T,), jnp.int32),
        first_success=neg,
        greedy=neg,
        stable_since=jnp.zeros((T,), jnp.int32),
        done=jnp.zeros((T,), bool),
    )


def _run_to_end(run, init):
    """Step ``run`` from ``init()`` until every task is done (compiled and warmed first).

    Returns (final state, time of the first success (T,), time the greedy action last changed
    (T,), wall time), times in s from the start of the clock.
    """
    jax.block_until_ready(run(init()))  # compile (and warm) outside the clock
    st = init()
    T = st.episode.shape[0]
    t_first, t_stable = np.full(T, np.nan), np.full(T, np.nan)
    last_stable = np.zeros(T, int)
    start = time.perf_counter()
    while True:
        st = run(st)
        done, first, since = (np.asarray(x) for x in (st.done, st.first_success, st.stable_since))
        now = time.perf_counter() - start
        t_first = np.where(np.isnan(t_first) & (first >= 0), now, t_first)
        t_stable = np.where(since != last_stable, now, t_stable)
        last_stable = since
        if done.all():
            break
    return st, t_first, t_stable, time.perf_counter() - start


def learn_batch(
    params,
    theta0,
    theta_d,
    g_p,
    alpha,
    d_set,
    *,
    omega_max=PAPER_OMEGA_MAX,
    delta=PAPER_TOLERANCE,
    seed=0,
    method: QLearning | None = None,
) -> LearnResult:
    """Q-learning for flat (T,) tasks (already validated). See the module docstring.

    ``method``: the :class:`QLearning` options (default ``QLearning()``).
    """
    method = QLearning() if method is None else method
    omegas = omega_grid(omega_max, method.omega_step)
    d_set = np.asarray(d_set, float)
    A = d_set.size * omegas.size
    s, t0, td, al = mirror(np.asarray(theta0), np.asarray(theta_d), np.asarray(alpha))
    consts = _constants(
        params, t0, td, g_p, al, d_set, omegas, delta, method, method.episode_budget(A)
    )
    run = partial(_step, consts, batch=int(min(method.batch, A)), swing_opts=SWING_OPTS)
    init = partial(_initial_state, t0.shape[0], A, method.q_init, seed)
    st, t_first, t_stable, wall = _run_to_end(run, init)
    return _result(st, s, td, d_set, omegas, delta, t_first, t_stable, wall)


def _known_run(known, wi, ok):
    """Per task, the ends (lo, hi) of the run of known successes ``known`` (T, W) around ``wi``."""
    lo_i, hi_i = wi.copy(), wi.copy()
    W = known.shape[1]
    for t in range(known.shape[0]):
        if ok[t]:
            while lo_i[t] > 0 and known[t, lo_i[t] - 1]:
                lo_i[t] -= 1
            while hi_i[t] < W - 1 and known[t, hi_i[t] + 1]:
                hi_i[t] += 1
    return lo_i, hi_i


def _result(st, s, td, d_set, omegas, delta, t_first, t_stable, wall):
    Q, thf = np.asarray(st.Q), np.asarray(st.theta_f)
    T, _ = Q.shape
    D, W = d_set.size, omegas.size
    greedy = np.asarray(st.greedy)
    ok = greedy >= 0
    err = np.where(np.isfinite(thf), np.abs(thf - td[:, None]), np.inf)
    idx = np.where(ok, greedy, np.argmin(err, axis=-1))
    rows = np.arange(T)
    e = thf[rows, idx] - td  # mirrored frame: oriented error
    di, wi = idx // W, idx % W
    # margin from the known contiguous successes around the choice, at the chosen d
    lo_i, hi_i = _known_run((err <= delta).reshape(T, D, W)[rows, di], wi, ok)
    w = omegas[wi]
    chosen = Choice(
        index=di,
        omega=w,
        e=e,
        margin=np.where(ok, np.minimum(w - omegas[lo_i], omegas[hi_i] - w), 0.0),
        lo=omegas[lo_i],
        hi=omegas[hi_i],
        ok=ok,
    )
    since = np.asarray(st.stable_since)
    return LearnResult(
        chosen=chosen,
        q=Q.reshape(T, D, W),
        episodes=np.asarray(st.episode),
        first_success=np.asarray(st.first_success),
        stable=np.where(ok, since, -1),
        time_first_success=t_first,
        time_stable=np.where(ok, t_stable, np.nan),
        wall_time=wall,
        omegas=omegas,
    )


@dataclasses.dataclass(frozen=True)
class QLearningOutcome:
    """One task's Q-learning: the :class:`Action` and the learning record."""

    action: Action
    result: LearnResult


@x64
def learn(
    params: ObjectParams,
    theta0,
    theta_d,
    g_p,
    alpha,
    *,
    d_set=None,
    omega_max=PAPER_OMEGA_MAX,
    delta=PAPER_TOLERANCE,
    seed=0,
    method: QLearning | None = None,
    **options,
) -> QLearningOutcome:
    """Learn the action for one task (angles rad, g_p m/s^2, d_set m, omega_max rad/s).

    ``method``: a :class:`QLearning` (default ``QLearning()``); ``options`` set its fields:
    epsilon (0.1), omega_step (rad/s, 0.1), learning_rate (0.5), q_init (0.99), batch (32
    episodes per JAX call), max_episodes (2 |A| + patience), patience (100); any other option
    raises :class:`InvalidInputError`. ``action.info`` holds episodes_to_first_success,
    episodes_to_stable, time_to_first_success, time_to_stable (s), wall_time (s), n_actions.

    Example:
        >>> out = learn(ObjectParams.paper(), np.deg2rad(24), 0.0, 9.7, np.deg2rad(-169))
        >>> out.action.omega0, out.action.episodes  # doctest: +SKIP
    """
    m = resolve_method(QLearning() if method is None else method, **options)
    if not isinstance(m, QLearning):
        raise InvalidInputError(f"learn needs a QLearning method, got {m!r}")
    check_task(theta0, theta_d, g_p, alpha)
    check_options(omega_max, delta)
    d = finger_distances(params, d_set)
    arr = lambda x: np.asarray([float(x)])  # noqa: E731
    res = learn_batch(
        params, arr(theta0), arr(theta_d), arr(g_p), arr(alpha), d, omega_max=omega_max,
        delta=delta, seed=seed, method=m,
    )  # fmt: skip
    return QLearningOutcome(action=_action(res, d, theta0, theta_d, delta), result=res)


def _action(res: LearnResult, d, theta0, theta_d, delta) -> Action:
    """Task 0 of ``res`` as an :class:`Action` (signed omega0; info from the learning record)."""
    c = Choice(*(None if v is None else np.asarray(v).reshape(-1)[0] for v in res.chosen))
    s = 1.0 if theta_d >= theta0 else -1.0
    ends = sorted((s * float(c.lo), s * float(c.hi)))
    ep, ok = int(res.episodes[0]), bool(c.ok)
    theta_f = float(theta_d) + s * float(c.e)
    info = dict(
        episodes_to_first_success=int(res.first_success[0]),
        episodes_to_stable=int(res.stable[0]),
        time_to_first_success=float(res.time_first_success[0]),
        time_to_stable=float(res.time_stable[0]),
        wall_time=res.wall_time,
        n_actions=int(res.q[0].size),
        margin_is_lower_bound=True,
    )
    reason = "" if ok else (
        f"Q-learning found no action within delta={delta:g} rad in {ep} episodes over "
        f"{res.q[0].size} actions; nearest theta_f={theta_f:.4f} rad"
    )  # fmt: skip
    return Action(
        d=float(d[int(c.index)]),
        omega0=s * float(c.omega),
        theta_f=theta_f,
        feasible=ok,
        margin=float(c.margin),
        method="qlearning",
        theta0=float(theta0),
        theta_d=float(theta_d),
        delta=float(delta),
        interval=(ends[0], ends[1]),
        reason=reason,
        episodes=ep,
        rollouts=ep,
        info=info,
    )
