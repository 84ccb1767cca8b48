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

import os
from pathlib import Path

from jaxpivot.errors import InvalidInputError

__all__ = ["DEFAULT_CACHE_DIR", "cache_folder", "enable_compilation_cache", "kernel_folder"]

DEFAULT_CACHE_DIR = Path.home() / ".cache" / "jaxpivot" / "xla"
"""The cache's root unless ``JAXPIVOT_XLA_CACHE`` or ``path`` says otherwise."""

_OFF = ("", "0", "off", "no", "none", "false")
_KERNELS: list[Path | None] = [None]


def kernel_folder() -> Path | None:
    """Where compiled kernels are stored (``jaxpivot.kernels.store``): the ``kernels``
    folder of the cache :func:`enable_compilation_cache` turned on; None while it is off."""
    return _KERNELS[0]


def cache_folder(root) -> Path:
    """The version-keyed folder under ``root`` that this install's entries go to."""
    import jax
    import jaxlib

    from jaxpivot._version import __version__

    return Path(root) / f"jaxpivot-{__version__}-jax-{jax.__version__}-jaxlib-{jaxlib.__version__}"


def enable_compilation_cache(path=None) -> Path | None:
    """Turn on JAX's persistent compilation cache in jaxpivot's folder; returns the folder.

    Args:
        path: the cache's root folder (created if missing). Default: ``$JAXPIVOT_XLA_CACHE``,
            else ``~/.cache/jaxpivot/xla``. The value ``"off"`` (also in the environment
            variable; or ``0``, ``no``, ``none``, ``false``, empty) leaves the cache off and
            returns None.

    The entries go to the version-keyed :func:`cache_folder` of the root. This changes JAX's
    global configuration for the process (``jax_compilation_cache_dir`` and the minimum
    compile time / entry size to cache, both 0), so a library calls it only at a user's
    request. Raises InvalidInputError when the folder cannot be created.
    """
    root = os.environ.get("JAXPIVOT_XLA_CACHE", str(DEFAULT_CACHE_DIR)) if path is None else path
    if str(root).strip().lower() in _OFF:
        _KERNELS[0] = None
        return None
    import jax

    where = cache_folder(Path(root).expanduser())
    try:
        where.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        msg = f"cannot create the compilation cache folder {where}: {exc}"
        raise InvalidInputError(msg) from exc
    jax.config.update("jax_compilation_cache_dir", str(where))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    _KERNELS[0] = where / "kernels"
    return where
