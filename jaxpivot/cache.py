"""The persistent XLA compilation cache: opt-in for library users, on for the command line.

Compiling jaxpivot's kernels (the swing, the stop model, the action solvers) costs seconds per
kernel and batch shape, far more than running them; a process that plans once and exits pays
it every time. JAX can keep compiled programs on disk; :func:`enable_compilation_cache` turns
that on for jaxpivot's folder. Importing ``jaxpivot`` never does it (JAX's configuration is the
application's); the ``jaxpivot`` command and the test suite call it.

Why a stale entry cannot give a wrong answer: JAX keys every entry by a hash of the compiled
program itself (the lowered StableHLO module, which holds every constant and static option),
the compile options, the XLA flags and the jax/jaxlib versions and backend. A change to
jaxpivot's numerics changes the module and so the key; an old entry is then never looked up.
The folder is also per jaxpivot, jax and jaxlib version (``jaxpivot-X-jax-Y-jaxlib-Z``), so
an upgrade starts a fresh folder instead of mixing entries.

Every compilation is cached (no minimum compile time): a cold plan's many small kernels cost
as much together as a large one. Beside XLA's entries, the ``kernels`` folder keeps the stop
model's compiled executables whole (``jaxpivot.kernels.store``), so that a process with
the cache filled does not even trace them; those entries are keyed by the versions, the
machine, the source of the pivot side's modules and the call's shapes and options.
"""

from __future__ import annotations

import importlib
import os
import sys
import warnings
from pathlib import Path

from jaxpivot.errors import CacheWarning, InvalidInputError

__all__ = ["DEFAULT_CACHE_DIR", "cache_folder", "enable_compilation_cache", "kernel_folder"]

DEFAULT_CACHE_DIR = Path.home() / ".cache" / "jaxpivot" / "xla"
"""The cache's root unless ``JAXPIVOT_XLA_CACHE`` or ``path`` says otherwise."""

ENV_CACHE = "JAXPIVOT_XLA_CACHE"
_OFF = ("", "0", "off", "no", "none", "false")
_KERNELS: list[Path | None] = [None]


def kernel_folder() -> Path | None:
    """Where compiled kernels are stored (``jaxpivot.kernels.store``): the ``kernels``
    folder of the cache :func:`enable_compilation_cache` turned on; None while it is off."""
    return _KERNELS[0]


def cache_folder(root) -> Path:
    """The version-keyed folder under ``root`` that this install's entries go to (the versions
    read from the installed distributions, so that JAX need not be imported)."""
    from jaxpivot._version import __version__

    return Path(root) / (f"jaxpivot-{__version__}-jax-{_version('jax')}"
                         f"-jaxlib-{_version('jaxlib')}")  # fmt: skip


def _version(name: str) -> str:
    """The installed version of ``name``: its distribution's, else the module's own."""
    import importlib.metadata

    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - an unusual install
        return importlib.import_module(name).__version__


def _usable(where: Path) -> str:
    """'' if folder ``where`` exists or can be made, and can be written; else why not."""
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return exc.strerror or str(exc)
    if not os.access(where, os.W_OK | os.X_OK):
        return "the folder is not writable"
    return ""


def enable_compilation_cache(path=None, *, defer: bool = False) -> Path | None:
    """Turn on JAX's persistent compilation cache in jaxpivot's folder; returns the folder.

    Args:
        path: the cache's root folder (created if missing). Default: ``$JAXPIVOT_XLA_CACHE``,
            else ``~/.cache/jaxpivot/xla``. The value ``"off"`` (also in the environment
            variable; or ``0``, ``no``, ``none``, ``false``, empty) leaves the cache off and
            returns None.
        defer: do not import JAX. If it is not imported yet, the settings go to the
            environment variables JAX reads when it is imported (``JAX_COMPILATION_CACHE_DIR``,
            ...; child processes inherit them): the command line checks its inputs before it
            pays for JAX's import.

    The entries go to the version-keyed :func:`cache_folder` of the root. This changes JAX's
    global configuration for the process (``jax_compilation_cache_dir`` and the minimum
    compile time / entry size to cache, both 0), so a library calls it only at a user's
    request.

    Raises:
        InvalidInputError: a folder given by ``path`` or ``$JAXPIVOT_XLA_CACHE`` cannot be
            created or written (a file, a read-only folder). The default folder that cannot be
            used is a :class:`~jaxpivot.errors.CacheWarning` instead, and the cache stays off
            (returns None): a read-only home must not stop a plan.
    """
    env = os.environ.get(ENV_CACHE)
    root = (env if env is not None else str(DEFAULT_CACHE_DIR)) if path is None else path
    if str(root).strip().lower() in _OFF:
        _KERNELS[0] = None
        return None
    where = cache_folder(Path(root).expanduser())
    why = _usable(where)
    if why:
        given = (f"{ENV_CACHE}={str(root)!r}" if path is None and env is not None
                 else f"the compilation cache folder {str(root)!r}")  # fmt: skip
        msg = f"{given} cannot be used: cannot create the compilation cache folder {where}: {why}"
        if path is None and env is None:
            warnings.warn(f"{msg}; running without the compilation cache (set {ENV_CACHE}=DIR "
                          f"or {ENV_CACHE}=off)", CacheWarning, stacklevel=2)  # fmt: skip
            _KERNELS[0] = None
            return None
        raise InvalidInputError(f"{msg}; give a writable folder, or {ENV_CACHE}=off to run "
                                f"without the cache")  # fmt: skip
    _configure(where, defer)
    _KERNELS[0] = where / "kernels"
    return where


_JAX_SETTINGS = (("jax_compilation_cache_dir", None),
                 ("jax_persistent_cache_min_compile_time_secs", 0.0),
                 ("jax_persistent_cache_min_entry_size_bytes", 0))  # fmt: skip


def _configure(where: Path, defer: bool) -> None:
    """Point JAX's persistent cache at ``where`` and cache every compilation: through
    ``jax.config``, or (``defer`` and JAX not imported yet) the environment JAX reads at its
    import."""
    values = [str(where) if v is None else v for _, v in _JAX_SETTINGS]
    jax = sys.modules.get("jax") if defer else importlib.import_module("jax")
    if jax is not None:
        for (name, _), value in zip(_JAX_SETTINGS, values, strict=True):
            jax.config.update(name, value)
        return
    for (name, _), value in zip(_JAX_SETTINGS, values, strict=True):
        os.environ[name.upper()] = str(value)
