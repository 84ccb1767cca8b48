"""Compile the stop model's kernels ahead, on background threads, while the caller plans.

A fresh process spends most of its first plan compiling: the stop kernel once per lane bucket
(a plan uses two, 256 and 2048 lanes, on tables of 1024 samples) and the traced final swing,
each 1-3 s of XLA compilation on one core. Those programs depend only on shapes that are known
before the first path is planned, and XLA compiles without holding Python's lock, so
:func:`compile_ahead` starts each compilation on a thread of its own: they run beside each
other and beside the path planning and the timing law, on the other cores.

The threads compile exactly the programs the calls later run (same functions, shapes, dtypes
and options): the results are the same with or without it. A caller that reaches a kernel
still being compiled waits for that compilation instead of starting a second one (``_pending``).
Compiling ahead adds no work when its guess is right; a table of more than 1024 samples
(braking longer than ~1 s) needs a kernel of its own, compiled when it is used.

``jaxpivot.plan_task`` calls it under the braking stop model (``compile_ahead=False`` turns it
off); library users whose first call is ``stop_swing`` can call it themselves.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import Future

import jax
import numpy as np

from jaxpivot.errors import InvalidInputError
from jaxpivot.kernels import pending as _pending
from jaxpivot.pivot._stop_kernels import compiled, stop_key
from jaxpivot.pivot.batching import BUCKETS, TABLE_MIN
from jaxpivot.pivot.params import ObjectParams

__all__ = ["AheadOfTime", "compile_ahead"]


@dataclasses.dataclass(frozen=True)
class AheadOfTime:
    """The compilations started by :func:`compile_ahead`: ``keys`` (what each compiles) and
    their ``futures`` (done when compiled; ``wait`` re-raises a failure)."""

    keys: tuple
    futures: tuple[Future, ...]

    def done(self) -> bool:
        """True once every compilation has finished."""
        return all(f.done() for f in self.futures)

    def wait(self) -> None:
        """Block until all are compiled; raise the first failure."""
        for f in self.futures:
            f.result()


def compile_ahead(params: ObjectParams, *, lanes=BUCKETS[-1:], table_size: int = TABLE_MIN,
                  trace: bool = True, **options) -> AheadOfTime:  # fmt: skip
    """Start compiling the stop model for ``params``' structure on background threads.

    Args:
        params: the object whose stops will be computed (its pytree structure and dtypes are
            part of each program; the values are not).
        lanes: lane buckets (``jaxpivot.pivot.batching.lane_bucket`` values) to compile for.
        table_size: forcing-table samples K (a ``table_bucket`` value, default 1024).
        trace: also compile ``stop_trace``'s traced final swing.
        **options: the stop options the calls will use (``stop_swing``'s; default theirs).

    Returns:
        :class:`AheadOfTime`; a kernel already compiled or being compiled is not started again.

    Raises:
        InvalidInputError: params not an ObjectParams, a lane count or table size that is not
            a bucket, or an unknown option.
    """
    from jaxpivot.pivot import stop
    from jaxpivot.pivot.batching import lane_bucket, table_bucket

    if not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be an ObjectParams, got {type(params).__name__}")
    lanes = tuple(int(n) for n in np.atleast_1d(lanes))
    bad = [n for n in lanes if n < 1 or lane_bucket(n) != n]
    if bad:
        raise InvalidInputError(f"lanes {bad} are not lane buckets (256, 2048, then powers of 2)")
    if int(table_size) < 2 or table_bucket(table_size) != int(table_size):
        raise InvalidInputError(f"table_size {table_size!r} is not a table bucket "
                                f"({TABLE_MIN} * 4^k)")  # fmt: skip
    opts = stop._options(options)
    jobs = {stop_key(n, table_size, opts): _stop_job(stop, params, n, int(table_size), opts)
            for n in lanes}  # fmt: skip
    if trace:
        jobs[stop.trace_key(opts)] = _trace_job(params, opts)
    keys = tuple(jobs)
    return AheadOfTime(keys, tuple(_pending.submit(k, job) for k, job in jobs.items()))


def _stop_job(stop, params, lanes: int, K: int, opts: dict):
    """Compile (and run once, on lanes that are all padding: no step is taken) the stop kernel
    of ``lanes`` lanes on a K-sample table, as ``stop_swing`` calls it."""
    from jaxpivot.pivot.forcing import Forcing

    def job():
        with jax.enable_x64(True):
            zeros2 = np.zeros((K, 2))
            forcing = Forcing(t0=0.0, dt=1e-3, gravity=zeros2, accel=zeros2, omega=zeros2,
                              omega_dot=np.zeros(K))  # fmt: skip
            d = 0.5 * float(np.min(np.asarray(params.d0, float)))
            leaves, tree = jax.tree_util.tree_flatten(params)
            lane = [np.nan, d, 0.0, 1.0, 0.0, np.inf, *(np.ravel(x)[0] for x in leaves)]
            flat = [np.full(1, v, np.float64) for v in lane]  # one padding lane, as called
            out = stop.padded_call(tree, flat, forcing, opts, lanes)
            compiled(lanes, K, opts)
            return jax.block_until_ready(out)

    return job


def _trace_job(params, opts: dict):
    """Compile (and run once) the traced final swing of ``stop_trace``."""
    from jaxpivot.pivot.dynamics import swing

    def job():
        d = 0.5 * float(np.min(np.asarray(params.d0, float)))
        res = swing(params.replace(transmission=1.0), 0.0, 0.0, d, 9.81, 0.0, trace=True,
                    rtol=opts["rtol"], atol=opts["atol"], max_steps=opts["max_steps"])  # fmt: skip
        return jax.block_until_ready(res)

    return job
