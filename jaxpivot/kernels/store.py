"""Compiled kernels kept on disk, so that a process with the cache filled neither traces nor
lowers them again.

With the persistent compilation cache filled, XLA's compilation is skipped, but JAX still
traces the Python function and lowers it to StableHLO to compute the cache's key: for the stop
kernel ~0.5 s of tracing and ~0.3 s of lowering and hashing per process (its program is 4,300
lines). :func:`call` runs a jitted function through an executable serialised by an earlier
process instead (``jax.experimental.serialize_executable``), loaded in ~0.2 s.

It is on only where :func:`jaxpivot.cache.enable_compilation_cache` turned the persistent
cache on (the ``kernels`` folder beside XLA's entries); otherwise :func:`call` is the jitted
function itself.

**Why a stale entry can never give a wrong answer.** An entry's key is a SHA-256 of everything
the executable depends on: the versions of jaxpivot, jax, jaxlib, numpy and Python, the backend
(platform, its version, the device kind, the CPU's feature flags), ``XLA_FLAGS``, the jax
settings that change a trace (x64, dtype and rank promotion, matmul precision, debug checks),
the source text of every module the kernel can be built from (``jaxpivot/*.py``,
``jaxpivot/kernels/*.py``, the pivot physics ``jaxpivot/pivot/*.py``, the action search
``jaxpivot/action/*.py`` and the fits ``jaxpivot/fit/*.py``, which import nothing else of
jaxpivot: tests/test_layers.py enforces it), the kernel's name, the
arguments' pytree structure, shapes, dtypes and weak types, and the static options. Any change
gives another key; an old entry is then never looked up. An entry that cannot be read or whose
executable fails its first run (on the caller's arguments, before its results are used) is
deleted and the jitted function runs instead.

An executable that XLA's persistent cache loaded does not serialise completely on this jaxlib
(a later load fails to run: "Function ... not found"), so a new entry is loaded back and run
once before it is kept. One that fails is compiled once more with a no-op compile option
(``_FRESH``: a key XLA's cache has not seen, so a fresh compilation) and that one is kept;
where that fails too, a marker stops later processes from trying again for that key (they
trace as before).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import platform
import sys
import threading
from pathlib import Path

import jax
import numpy as np

from jaxpivot.cache import kernel_folder

_LOCK = threading.Lock()
_LOADED: dict[tuple, object] = {}  # (name, signature, static) -> jax.stages.Compiled
_BUILDING: dict[tuple, threading.Lock] = {}  # the same keys: held while one is loaded or built
# a compile option at its default value: the same executable, under another key of XLA's cache
_FRESH = {"xla_embed_ir_in_executable": False}
_TRACE_SETTINGS = ("jax_enable_x64", "jax_numpy_dtype_promotion", "jax_numpy_rank_promotion",
                   "jax_default_matmul_precision", "jax_enable_checks", "jax_debug_nans",
                   "jax_debug_infs", "jax_disable_jit")  # fmt: skip


@functools.lru_cache(maxsize=1)
def _sources_digest() -> str:
    """SHA-256 of the source of every module a stored kernel can be built from."""
    pkg = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    folders = ("kernels", "pivot", "action", "fit")
    for path in sorted([*pkg.glob("*.py"), *(p for f in folders for p in (pkg / f).glob("*.py"))]):
        h.update(str(path.relative_to(pkg)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def _platform() -> tuple:
    """The software and machine an executable is compiled for (module docstring)."""
    import jaxlib

    from jaxpivot._version import __version__

    dev = jax.devices()[0]
    flags = ""
    try:  # the CPU's feature flags (XLA compiles for the host's instruction set)
        text = Path("/proc/cpuinfo").read_text()
        flags = next((ln for ln in text.splitlines() if ln.startswith(("flags", "Features"))), "")
    except OSError:
        pass
    return (__version__, jax.__version__, jaxlib.__version__, np.__version__, sys.version,
            platform.machine(), dev.platform, dev.client.platform_version, dev.device_kind,
            hashlib.sha256(flags.encode()).hexdigest(), os.environ.get("XLA_FLAGS", ""),
            _sources_digest())  # fmt: skip


def signature(args: tuple) -> tuple:
    """The arguments' pytree structure and per-leaf (shape, dtype, weak type)."""
    leaves, tree = jax.tree_util.tree_flatten(args)
    avals = []
    for x in leaves:
        a = jax.typeof(x)
        avals.append((tuple(a.shape), str(a.dtype), bool(getattr(a, "weak_type", False))))
    return tree, tuple(avals)


def _settings() -> tuple:
    """This thread's values of the jax settings that change a trace."""
    return tuple(str(getattr(jax.config, name)) for name in _TRACE_SETTINGS)


def entry_key(name: str, args: tuple, static: dict) -> str:
    """The hex key of kernel ``name`` for these arguments and static options (module
    docstring): equal keys mean the same program on the same machine and software."""
    tree, avals = signature(args)
    text = repr((_platform(), _settings(), name, str(tree), avals, sorted(static.items())))
    return hashlib.sha256(text.encode()).hexdigest()


def call(fn, name: str, args: tuple, static: dict, probe=None):
    """``fn(*args, **static)`` (``fn`` jitted with ``static`` as its static arguments), through
    the stored executable when the kernel store is on (module docstring). ``probe(args)``:
    arguments of the same signature that are cheap to run (a loaded entry's check; default
    ``args`` themselves)."""
    return executable(fn, name, args, static, probe)(*args)


def executable(fn, name: str, args: tuple, static: dict, probe=None):
    """What :func:`call` runs for arguments of the signature of ``args``: the stored
    executable (loaded or built now) when the kernel store is on, else ``fn`` with its static
    arguments. A caller with many calls of one signature (``stop``'s chunks) looks it up once
    (the signature's key costs ~1 ms per lookup)."""
    folder = kernel_folder()
    leaves = jax.tree_util.tree_leaves(args)
    if (folder is None or jax.config.jax_disable_jit
            or any(isinstance(x, jax.core.Tracer) for x in leaves)):  # fmt: skip
        return functools.partial(fn, **static)
    tree, avals = signature(args)
    mem = (name, tree, avals, tuple(sorted(static.items())))
    with _LOCK:
        lock = _BUILDING.setdefault(mem, threading.Lock())
    with lock:  # one thread loads or compiles a kernel; the others wait for it
        exe = _LOADED.get(mem)
        if exe is None:
            exe = _load_or_build(fn, folder, name, args, static,
                                 args if probe is None else probe(args))  # fmt: skip
            _LOADED[mem] = exe
    return exe


def _load_or_build(fn, folder: Path, name: str, args: tuple, static: dict, probe: tuple):
    """The stored executable for this call (checked by running it on ``probe``), else one
    compiled now (and stored when it survives a reload)."""
    key = entry_key(name, args, static)
    path = folder / f"{name}-{key}.exe"
    exe = _load(path, probe)
    if exe is not None:
        return exe
    compiled = fn.lower(*args, **static).compile()
    if path.with_suffix(".skip").exists() or _store(path, compiled, probe):
        return compiled
    # XLA's persistent cache served it (its entry older than this store's): compile afresh
    # under a key XLA has not seen (a no-op option) and keep that one
    fresh = fn.lower(*args, **static).compile(compiler_options=_FRESH)
    if not _store(path, fresh, probe):
        _skip(path)
    return compiled


def _load(path: Path, args: tuple):
    """The executable stored at ``path`` after one checked run on ``args``; None (and the
    entry removed) when it is missing, unreadable or fails."""
    from jax.experimental import serialize_executable as se

    try:
        data = path.read_bytes()
    except OSError:  # no entry, or no folder to read it from (the store then cannot write)
        return None
    try:
        blob, in_tree, out_tree = pickle.loads(data)
        exe = se.deserialize_and_load(blob, in_tree, out_tree)
        jax.block_until_ready(exe(*args))
        return exe
    except Exception:  # a damaged or incomplete entry: never used, removed
        with contextlib.suppress(OSError):
            path.unlink(missing_ok=True)
        return None


def _store(path: Path, compiled, args: tuple) -> bool:
    """Serialise ``compiled`` to ``path`` (atomically) if it loads back and runs. False where it
    does not serialise or reload (see the module docstring); True otherwise, also where the
    folder cannot be written (nothing to retry)."""
    from jax.experimental import serialize_executable as se

    try:
        data = pickle.dumps(se.serialize(compiled))
    except Exception:  # e.g. "`LessThan` is not serializable" for an executable XLA's cache
        return False  # served
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}")
        tmp.write_bytes(data)
        if _load(tmp, args) is None:
            return False
        os.replace(tmp, path)
    except OSError:
        pass  # not storable here (no folder, a read-only one)
    return True


def _skip(path: Path) -> None:
    """Mark ``path``'s key as not storable (later processes trace as before)."""
    with contextlib.suppress(OSError):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.with_suffix(".skip").touch()


def nan_theta0(args: tuple) -> tuple:
    """A kernel's arguments (params, theta0, ...) with every theta0 NaN: lanes that run no
    step, the cheap ``probe`` of :func:`call` for the swing and stop kernels."""
    return (args[0], np.full_like(args[1], np.nan), *args[2:])


def forget() -> None:
    """Drop the executables loaded in this process (tests: a fresh process's state)."""
    with _LOCK:
        _LOADED.clear()
        _BUILDING.clear()
