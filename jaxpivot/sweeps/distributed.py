"""A stored sweep filled by N processes joined with ``jax.distributed``.

Each process calls ``jax.distributed.initialize(coordinator, N, i)`` (the CPU collectives over
gloo), takes the chunks ``j`` with ``j % N == i`` (its shard; see
:func:`jaxpivot.sweeps.store.fill_chunks`), swings them on its own local devices and writes
them to the shared store; a global barrier (``multihost_utils.sync_global_devices``) ends the
run and an all-gather counts the chunks each process wrote. The store's chunks are the same
bytes however many processes wrote them.

On one machine :func:`launch` starts the N processes on the loopback address
(``python -m jaxpivot.sweeps.distributed STORE --coordinator 127.0.0.1:PORT ...``). On several
hosts start the same command on each host with the first host's address, the host's
``--process-id`` and a store path every host can write (a shared file system).
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from jaxpivot.errors import InvalidInputError, JaxPivotError

__all__ = ["DistributedSweepError", "free_port", "launch", "worker"]

MAX_PROCESSES = 64


class DistributedSweepError(JaxPivotError):
    """A worker process of a distributed sweep failed; the message holds its exit status and
    the end of its error output. The store keeps every chunk finished so far (resume it)."""


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` now (for the coordinator)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def worker(store, coordinator: str, num_processes: int, process_id: int, *,
           n_devices: int | None = None, timeout_s: int = 120) -> int:  # fmt: skip
    """One process of a distributed sweep: join, fill this process's chunks, wait for all.

    Returns the number of chunks all processes computed together.
    """
    import jax
    import numpy as np
    from jax.experimental import multihost_utils

    from jaxpivot.sweeps.store import fill_chunks

    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                               process_id=process_id,
                               initialization_timeout=timeout_s)  # fmt: skip
    try:
        part, parts = jax.process_index(), jax.process_count()
        mine = fill_chunks(store, part=part, parts=parts, n_devices=n_devices,
                           show_progress=part == 0)  # fmt: skip
        multihost_utils.sync_global_devices("jaxpivot sweep: every chunk written")
        counts = multihost_utils.process_allgather(np.array([mine], dtype=np.int64))
        return int(np.sum(counts))
    finally:
        jax.distributed.shutdown()


def _child_env() -> dict[str, str]:
    """The environment of a worker: this one, with this jaxpivot first on the path and the
    caller's persistent compilation cache, if it has one (the workers then compile the swing
    once for all of them and all runs)."""
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    if "jax" in sys.modules:
        import jax

        where = jax.config.jax_compilation_cache_dir
        if where and "JAX_COMPILATION_CACHE_DIR" not in env:
            env["JAX_COMPILATION_CACHE_DIR"] = str(where)
            env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = str(
                jax.config.jax_persistent_cache_min_compile_time_secs)
    return env


def launch(store, processes: int, *, n_devices: int | None = None,
           timeout_s: float = 3600.0) -> None:  # fmt: skip
    """Fill the (already created) store with ``processes`` local processes on 127.0.0.1.

    Raises:
        InvalidInputError: ``processes`` outside 1..MAX_PROCESSES.
        DistributedSweepError: a worker failed or the run passed ``timeout_s`` (the other
            workers are then stopped; finished chunks stay in the store).
    """
    if not (isinstance(processes, int) and 1 <= processes <= MAX_PROCESSES):
        raise InvalidInputError(f"processes must be an integer in 1..{MAX_PROCESSES}, "
                                f"got {processes!r}")  # fmt: skip
    address = f"127.0.0.1:{free_port()}"
    cmd = [sys.executable, "-m", "jaxpivot.sweeps.distributed", str(store),
           "--coordinator", address, "--num-processes", str(processes)]  # fmt: skip
    if n_devices is not None:
        cmd += ["--n-devices", str(n_devices)]
    logs = [tempfile.TemporaryFile() for _ in range(processes)]  # a pipe could fill and block
    procs = [subprocess.Popen(cmd + ["--process-id", str(i)], env=_child_env(),
                              stdout=subprocess.DEVNULL, stderr=logs[i],
                              stdin=subprocess.DEVNULL) for i in range(processes)]  # fmt: skip
    try:
        _wait_all(procs, logs, time.monotonic() + timeout_s)
    finally:
        for log in logs:
            log.close()


def _wait_all(procs, logs, deadline: float) -> None:
    """Wait for every worker; on the first failure (or the deadline) stop the others."""
    try:
        while True:
            codes = [p.poll() for p in procs]
            bad = [i for i, c in enumerate(codes) if c not in (None, 0)]
            if bad or time.monotonic() > deadline:
                i = bad[0] if bad else None
                for p in procs:
                    if p.poll() is None:
                        p.kill()
                if i is None:
                    raise DistributedSweepError("the distributed sweep passed its time limit; "
                                                "the store keeps its finished chunks")  # fmt: skip
                procs[i].wait()
                logs[i].seek(0)
                tail = logs[i].read().decode(errors="replace").strip().splitlines()[-5:]
                raise DistributedSweepError(f"sweep worker {i} exited with status {codes[i]}: "
                                            + " | ".join(tail))  # fmt: skip
            if all(c == 0 for c in codes):
                return
            time.sleep(0.05)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()


def main(argv: list[str] | None = None) -> int:
    """``python -m jaxpivot.sweeps.distributed STORE --coordinator HOST:PORT
    --num-processes N --process-id I [--n-devices K]``: one worker."""
    p = argparse.ArgumentParser(prog="python -m jaxpivot.sweeps.distributed",
                                description="one process of a distributed sweep")  # fmt: skip
    p.add_argument("store")
    p.add_argument("--coordinator", required=True, help="HOST:PORT of process 0")
    p.add_argument("--num-processes", type=int, required=True)
    p.add_argument("--process-id", type=int, required=True)
    p.add_argument("--n-devices", type=int, default=None)
    args = p.parse_args(argv)
    worker(args.store, args.coordinator, args.num_processes, args.process_id,
           n_devices=args.n_devices)  # fmt: skip
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
