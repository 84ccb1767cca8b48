"""Running the integrator's lanes to the end (for ``jaxpivot.pivot.dynamics``).

A batched ``lax.while_loop`` over :func:`jaxpivot.pivot._integrator.step` costs as many
iterations as its slowest lane needs. :func:`run` packs the stragglers into smaller batches,
:func:`run_chunked` runs large batches in cache-sized chunks, :func:`run_traced` records every
iteration (for plotting one swing).

``step_fn(state, lanes) -> state`` maps an ``_integrator.State`` to the next one with the
per-lane constants ``lanes`` (an ``_integrator.Lanes``); every array is 1-D, one entry per lane.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxpivot.pivot._integrator import Lanes, State, live


def _loop(step_fn, st: State, c: Lanes, max_steps, budget=None) -> State:
    """Iterate until no lane is live (or ``budget`` iterations)."""

    def cond(carry):
        st, it = carry
        more = jnp.any(live(st, max_steps))
        return more if budget is None else more & (it < budget)

    def body(carry):
        st, it = carry
        return step_fn(st, c), it + 1

    return jax.lax.while_loop(cond, body, (st, jnp.asarray(0, jnp.int32)))[0]


COMPACT_AFTER = 8  # iterations on the full batch before the stragglers are packed together
COMPACT_SHARE = 8  # the packed batch is 1/8 of the one above
MIN_PACK = 64  # no packing into batches smaller than this: the plain loop instead


def run(step_fn, st: State, c: Lanes, max_steps, size, budget=COMPACT_AFTER,
        share=COMPACT_SHARE) -> State:
    """Run all lanes to the end, packing stragglers into smaller batches (recursively).

    A batched while loop costs as many iterations as its slowest lane needs. After ``budget``
    iterations the unfinished lanes are gathered into a batch ``1/share`` the size, which is
    run the same way (so its own stragglers are packed again), and scattered back; repeated
    while more than that many remain.

    Each packing level is one more copy of the step in the compiled program (compile time
    grows with the copies): with ``share`` = 8 a chunk of ``CHUNK`` lanes has two levels and
    a batch under 8 ``MIN_PACK`` = 512 lanes one. Measured on the rollout benchmark's random
    swings (lane-steps executed / the steps the lanes need): 1.68 with share 8, 1.75 with
    share 4 (three levels), 2.8 without packing.
    """
    cap = size // share
    if cap < MIN_PACK:
        return _loop(step_fn, st, c, max_steps)
    st = _loop(step_fn, st, c, max_steps, budget=budget)

    def cond(st):
        return jnp.any(live(st, max_steps))

    def body(st):
        (idx,) = jnp.nonzero(live(st, max_steps), size=cap, fill_value=size)
        gather = lambda x: jnp.take(x, idx, mode="clip")  # noqa: E731
        sub, subc = jax.tree_util.tree_map(gather, st), jax.tree_util.tree_map(gather, c)
        sub = sub._replace(n=jnp.where(idx >= size, max_steps, sub.n))  # padding: not live
        sub = run(step_fn, sub, subc, max_steps, cap, budget, share)
        return jax.tree_util.tree_map(lambda x, y: x.at[idx].set(y, mode="drop"), st, sub)

    return jax.lax.while_loop(cond, body, st)


CHUNK = 2048  # lanes per chunk: keeps the loop's working set in cache


def run_chunked(step_fn, st: State, c: Lanes, max_steps, size, *, pack: bool = True,
                chunk: int = CHUNK) -> State:  # fmt: skip
    """Run large batches chunk by chunk (``lax.map``): same result, better cache use.

    ``pack=False``: each chunk in one plain loop (no packing of stragglers): one copy of the
    step in the program, for callers whose lanes finish together (the stop's final swings).
    ``chunk``: lanes per chunk (a chunk with no live lane costs nothing: a padded batch).
    """
    width = int(chunk)
    if not pack:
        one = lambda s, c_, n: _loop(step_fn, s, c_, max_steps)  # noqa: E731
    else:
        one = lambda s, c_, n: run(step_fn, s, c_, max_steps, n)  # noqa: E731
    if size <= 2 * width:
        return one(st, c, size)
    n_chunks = -(-size // width)
    pad = n_chunks * width - size

    def split(x):
        x = jnp.concatenate([x, jnp.broadcast_to(x[:1], (pad,))]) if pad else x
        return x.reshape(n_chunks, width)

    st_c, c_c = jax.tree_util.tree_map(split, st), jax.tree_util.tree_map(split, c)
    out = jax.lax.map(lambda sc: one(sc[0], sc[1], width), (st_c, c_c))
    return jax.tree_util.tree_map(lambda x: x.reshape(-1)[:size], out)


_TRACED = ("t", "theta", "omega")  # the State fields run_traced records


def run_traced(step_fn, st: State, c: Lanes, max_steps):
    """Like ``run`` without packing, recording (t, theta, omega) after every iteration.

    Returns the final state and three arrays of shape (lanes, max_steps + 1); past a lane's
    last iteration they repeat its final state.
    """
    steps = jnp.arange(max_steps + 1)
    init = tuple(
        jnp.broadcast_to(getattr(st, k)[:, None], getattr(st, k).shape + (max_steps + 1,))
        for k in _TRACED
    )

    def cond(carry):
        i, st, _ = carry
        return jnp.any(live(st, max_steps)) & (i < max_steps)

    def body(carry):
        i, st, bufs = carry
        new = step_fn(st, c)
        rec = steps[None, :] >= i + 1
        bufs = tuple(
            jnp.where(rec, getattr(new, k)[:, None], b) for k, b in zip(_TRACED, bufs, strict=True)
        )
        return i + 1, new, bufs

    _, st, bufs = jax.lax.while_loop(cond, body, (jnp.asarray(0, jnp.int32), st, init))
    return st, bufs
