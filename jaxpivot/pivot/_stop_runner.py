"""Running the stop's forced phase to the end (for ``jaxpivot.pivot.stop``).

* ``settle_held``: lanes that static friction holds at every grid node from their release to
  the end of the motion (the STUCK state's test, applied to all nodes at once) are DONE before
  the loop starts.
* ``run``: lanes sorted by their start, in chunks of ``CHUNK`` lanes (``lax.map``), each chunk
  in a ``while_loop`` until its lanes are DONE (at most ``n_iter`` iterations): a chunk of late
  releases needs few iterations and the working set stays in cache. The stop kernel's own
  calls (``stop._run_lanes``) are one such chunk, sorted and cut on the host, so its program
  holds one plain loop.

Arrays are 1-D, one entry per lane; see ``jaxpivot.pivot._stop_integrator`` for the records.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxpivot.pivot._stop_integrator import (
    DONE,
    STUCK,
    Lanes,
    State,
    Table,
    _Field,
    step,
    torque_cs,
)

CHUNK = 1024  # lanes per chunk: keeps the loop's working set in cache (measured: 512-2048)
MIN_CHUNK, SPLIT = 256, 8  # small batches: at least SPLIT chunks of at least MIN_CHUNK lanes
# (so a batch of at most MIN_CHUNK lanes, one call of the stop kernel, runs in one loop)


def _held(cs, sn, start, rows, tau_n, tau_e, c: Lanes):
    """Lanes (L,) that static friction holds at every grid node after ``start`` up to tau_e
    (the lanes' ends, (L, 1)):
    |T(theta0, node)| <= Cthr there, exactly the test the STUCK state applies node by node,
    so such a lane never moves before the arm is at rest. rows, tau_n: ``Table.node_rows``,
    ``Table.node_tau``."""
    col = lambda x: x[:, None]  # noqa: E731
    k2 = col(c.k * c.k)
    ct, st = col(c.ct), col(c.st)
    gx, gy, ax, ay = (rows[None, :, i] for i in range(4))
    ex, ey = gx - k2 * (ct * ax - st * ay), gy - k2 * (st * ax + ct * ay)
    f = _Field(ex, ey, col(c.k) * rows[None, :, 4], col(c.k) * rows[None, :, 5],
               col(c.J) * k2 * rows[None, :, 6])  # fmt: skip
    cl = _Lanes2D(*(col(x) for x in c))
    T = torque_cs(col(cs), col(sn), f, cl)
    after = (tau_n[None, :] > col(start)) & (tau_n[None, :] <= tau_e)
    return jnp.all((jnp.abs(T) <= cl.Cthr) | ~after, axis=1)


_Lanes2D = Lanes  # the same record, with (L, 1) columns


HELD_CHUNK = 256  # lanes per chunk of the held test; a chunk without a STUCK lane is skipped


def _held_throughout(cs, sn, start, stuck, tab: Table, c: Lanes):
    """``_held`` for the ``stuck`` lanes (bool, L; False elsewhere), in chunks of
    ``HELD_CHUNK`` lanes: a chunk with no stuck lane (a call's padding, lanes released
    sliding) skips the (lanes x nodes) test."""
    rows, tau_n = tab.node_rows, tab.node_tau
    size = cs.shape[0]
    n_chunks = -(-size // HELD_CHUNK)
    pad = n_chunks * HELD_CHUNK - size

    def split(x):
        x = jnp.concatenate([x, jnp.broadcast_to(x[:1], (pad,))]) if pad else x
        return x.reshape((n_chunks, HELD_CHUNK))

    parts = jax.tree_util.tree_map(split, (cs, sn, start, stuck, c))

    def chunk(a):
        held = lambda: _held(a[0], a[1], a[2], rows, tau_n, a[4].tau_end[:, None], a[4])  # noqa: E731
        return jax.lax.cond(jnp.any(a[3]), held, lambda: jnp.zeros(a[3].shape, bool)) & a[3]

    return jax.lax.map(chunk, parts).reshape(-1)[:size]


def settle_held(st: State, tab: Table, c: Lanes) -> State:
    """``st`` with the STUCK lanes that stay held up to their end (``Lanes.tau_end``) marked
    DONE there."""
    held = _held_throughout(st.cs, st.sn, st.tau, st.mode == STUCK, tab, c)
    return st._replace(mode=jnp.where(held, DONE, st.mode).astype(jnp.int32),
                       tau=jnp.where(held, c.tau_end, st.tau))  # fmt: skip


def _loop(st: State, tab: Table, c: Lanes, S: int, n_iter: int) -> State:
    """Iterate until every lane is DONE, at most ``n_iter`` times."""

    def cond(carry):
        st, i = carry
        return jnp.any(st.mode != DONE) & (i < n_iter)

    def body(carry):
        st, i = carry
        return step(st, tab, c, S), i + 1

    return jax.lax.while_loop(cond, body, (st, jnp.asarray(0, jnp.int32)))[0]


def run(st: State, tab: Table, c: Lanes, S: int, n_iter: int) -> State:
    """All lanes to tau_e (at most ``n_iter`` iterations each).

    Lanes are sorted by their start and run in chunks of ``CHUNK`` lanes (fewer, down to
    ``MIN_CHUNK``, so that a batch has at least ``SPLIT`` chunks) with ``lax.map``, each until
    its own lanes are done: a chunk of late releases needs few iterations, and the working set
    stays in cache. The result is in the original order.
    """
    size = st.theta.shape[0]
    chunk = min(CHUNK, max(MIN_CHUNK, -(-size // SPLIT)))
    if size <= chunk:
        return _loop(st, tab, c, S, n_iter)
    order = jnp.argsort(st.tau)
    n_chunks = -(-size // chunk)
    pad = n_chunks * chunk - size
    idx = jnp.concatenate([order, jnp.broadcast_to(order[-1:], (pad,))]) if pad else order

    def split(x):
        return jnp.take(x, idx, axis=0).reshape((n_chunks, chunk) + x.shape[1:])

    chunks = jax.tree_util.tree_map(split, (st, c))
    out = jax.lax.map(lambda sc: _loop(sc[0], tab, sc[1], S, n_iter), chunks)
    inverse = jnp.zeros(size, jnp.int32).at[order].set(jnp.arange(size, dtype=jnp.int32))
    return jax.tree_util.tree_map(lambda x: jnp.take(x.reshape(-1)[: size + pad], inverse), out)
