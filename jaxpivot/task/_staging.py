"""The output folder of a plan: which files are jaxpivot's, and putting them in place safely.

:func:`check_output` says whether a path can take the files (not a file, a writable parent,
empty unless ``force``, replaceable); call it before the work. :func:`output_lock` keeps a
second process off the same output. :func:`staged_folder` writes everything into a temporary
sibling and swaps it into place at the end, so a failure never leaves half-written outputs and
no stale jaxpivot file of an earlier run survives beside the new ones; :func:`staged_new` does
the same for a new folder beside it (the ROS bag). Files that jaxpivot did not write are kept;
folders honour the umask. Re-exported by :mod:`jaxpivot.task.output`.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import stat
from collections.abc import Callable, Iterator
from pathlib import Path

from jaxpivot.errors import OutputPathError

__all__ = ["PLAN_FILES", "check_output", "is_plan_file", "output_lock", "staged_folder",
           "staged_new"]

PLAN_FILES = re.compile(r"plan\.json|trajectory_\d+\.(json|csv)|(joints|speed|swing)\.png"
                        r"|replay\.json|replay_pivot\d+\.png|replay\.html|release_map\.png")
"""Names of the files :func:`~jaxpivot.task.output.write_plan` writes (and replaces as a
whole), with those a MuJoCo replay of the plan adds (``jaxpivot replay``) and the 3D replay
page (``replay.html``, written by ``jaxpivot plan`` and ``jaxpivot view`` with
:mod:`jaxpivot.viewer`) and the demo's release map (``release_map.png``,
:mod:`jaxpivot.study.robustness`): a new plan makes an old replay stale."""

_STAGE_PREFIX = ".jaxpivot-"


def is_plan_file(name: str) -> bool:
    """True for a file name :func:`~jaxpivot.task.output.write_plan` writes."""
    return PLAN_FILES.fullmatch(name) is not None


# ---------------------------------------------------------------------------------------------
# the output folder


def check_output(out, *, force: bool = False) -> Path:
    """Check that folder ``out`` can take a run's files, before any work is done.

    Usable: ``out`` does not exist (its nearest existing ancestor is a writable folder), or it
    is an empty folder, or (with ``force``) a non-empty folder whose jaxpivot files will be
    replaced. Nothing is created. Returns ``Path(out)``.

    Raises:
        OutputPathError: ``out`` is an existing file; its parent is a file or not writable;
            it is a non-empty folder and ``force`` is False; it is a folder that cannot be
            replaced (not writable itself, a kept sub-folder not writable, or a sticky parent
            such as /tmp where it belongs to someone else).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputPathError(f"output folder {str(out)!r} is an existing file; give a folder "
                              f"path (new, or an empty folder)")  # fmt: skip
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputPathError(f"output folder {str(out)!r}: {str(parent)!r} is a file, "
                              f"not a folder")  # fmt: skip
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"output folder {str(out)!r}: cannot write in {str(parent)!r}")
    if out.is_dir():
        if any(out.iterdir()) and not force:
            raise OutputPathError(f"output folder {str(out)!r} is not empty; use --force "
                                  f"(force=True) to replace its jaxpivot files")  # fmt: skip
        _check_replaceable(out, parent)
    return out


def _check_replaceable(out: Path, parent: Path) -> None:
    """A folder that the swap can replace: the old one is renamed away in ``parent``, its kept
    entries moved into the new one and its jaxpivot files deleted (needs write access to it
    and to each kept sub-folder, whose ``..`` changes)."""
    why = ""
    if not any(out.iterdir()):
        return  # nothing to move or delete in it: the parent's write access is enough
    if not os.access(out, os.W_OK | os.X_OK):
        why = f"cannot write in {str(out)!r} (its permissions)"
    else:
        for entry in out.iterdir():
            if not is_plan_file(entry.name) and entry.is_dir() and not entry.is_symlink() \
                    and not os.access(entry, os.W_OK):
                why = f"the sub-folder {str(entry)!r} it keeps is not writable"
                break
    st = parent.stat()
    if not why and st.st_mode & stat.S_ISVTX and os.geteuid() not in (0, st.st_uid,
                                                                      out.stat().st_uid):
        why = f"{str(parent)!r} is sticky (like /tmp) and the folder belongs to someone else"
    if why:
        raise OutputPathError(f"output folder {str(out)!r} cannot be replaced: {why}; give "
                              f"another --out or fix the permissions")  # fmt: skip


@contextlib.contextmanager
def staged_folder(out, *, force: bool = False,
                  owned: Callable[[Path], bool] = lambda p: is_plan_file(p.name),
                  before_swap: Callable[[], None] | None = None,
                  ) -> Iterator[Path]:  # fmt: skip
    """Write into a temporary sibling of ``out``, swapped into place when the block ends.

    ``with staged_folder(out) as tmp: ...write into tmp...``. On success ``out`` holds
    exactly the files written into ``tmp`` plus the entries of the old ``out`` that ``owned``
    rejects (files jaxpivot did not write); on an exception ``out`` is left as it was and the
    temporary folder is removed. ``force``: as in :func:`check_output`. ``before_swap``:
    called after the block, before the swap; if it raises, nothing is swapped (the command
    line's last check for a Ctrl-C). The folder honours the umask (as ``mkdir`` does).
    """
    out = check_output(out, force=force)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _new_folder(out.parent)
    try:
        yield tmp
        if before_swap is not None:
            before_swap()
        _swap(tmp, out, owned)
    finally:
        _remove(tmp)


@contextlib.contextmanager
def output_lock(out) -> Iterator[Path]:
    """Hold the lock of output path ``out`` for the block (yields the lock file's path).

    The lock is ``fcntl.flock`` on the hidden file ``.<name>.lock`` beside ``out``, taken
    without waiting: a second process writing the same output (two ``jaxpivot plan`` runs on
    one ``--out``) fails at once with :class:`OutputPathError` instead of both reporting
    success over one folder. The kernel drops the lock when a process dies, so a killed run
    leaves no stale lock. Missing parent folders are made for the lock file and removed again
    when the block leaves them empty. The lock file is removed at the end (no-op where
    ``fcntl`` is missing: Windows)."""
    out = Path(os.path.abspath(out))
    created = _make_parents(out.parent)
    lock = out.parent / f".{out.name}.lock"
    fd = None
    try:
        fd = _take_lock(lock, out)
        yield lock
    finally:
        if fd is not None:
            with contextlib.suppress(OSError):
                os.unlink(lock)  # while still holding it: a waiting opener sees it gone
            os.close(fd)
        for folder in reversed(created):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if the run left it empty


def _make_parents(folder: Path) -> list[Path]:
    """Make ``folder`` and its missing ancestors; those made, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    missing.reverse()
    for f in missing:
        f.mkdir(exist_ok=True)
    return missing


def _take_lock(lock: Path, out: Path) -> int | None:
    """The descriptor of ``lock``, flock-ed; OutputPathError if another process holds it."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no lock
        return None
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputPathError(f"{str(out)!r} is being written by another jaxpivot process "
                                  f"(it holds {str(lock)!r}); wait for it to finish or give "
                                  f"another output path") from None  # fmt: skip
        try:
            if os.fstat(fd).st_ino == os.stat(lock).st_ino:
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)  # the holder removed it as we opened it: take the new one


@contextlib.contextmanager
def staged_new(path) -> Iterator[tuple[Path, Callable[[], None]]]:
    """Stage a new folder ``path`` (one that must not exist, like a ROS bag): yields
    ``(staging, commit)``. Write the folder at ``staging`` (not created: writers that create
    their folder, such as rosbags', want it so); ``commit()`` renames it to ``path``. On an
    exception in the block nothing is left: neither the staging nor a committed ``path``
    (an error after the commit, such as a failing swap of the plan folder, undoes it)."""
    path = Path(path)
    if path.exists():
        raise OutputPathError(f"{str(path)!r} exists; give a new folder")
    path.absolute().parent.mkdir(parents=True, exist_ok=True)
    tmp = _new_folder(path.absolute().parent)
    committed = []

    def commit() -> None:
        if path.exists():
            raise OutputPathError(f"{str(path)!r} appeared while jaxpivot worked; nothing "
                                  f"was written there")  # fmt: skip
        os.rename(tmp / path.name, path)
        committed.append(path)

    try:
        yield tmp / path.name, commit
    except BaseException:
        for p in committed:
            _remove(p)
        raise
    finally:
        _remove(tmp)


def _new_folder(parent: Path) -> Path:
    """A new, empty, hidden folder in ``parent`` with the umask's permissions (unlike
    ``tempfile.mkdtemp``, which makes it 0700: others could not open the output)."""
    for _ in range(100):
        tmp = parent / f"{_STAGE_PREFIX}{secrets.token_hex(4)}"
        try:
            tmp.mkdir(mode=0o777)
            return tmp
        except FileExistsError:
            continue
    raise OutputPathError(f"cannot make a temporary folder in {str(parent)!r}")  # pragma: no cover


def _remove(path: Path) -> None:
    """Remove a folder tree, even if a Ctrl-C lands during the removal (it is re-raised)."""
    try:
        shutil.rmtree(path, ignore_errors=True)
    except KeyboardInterrupt:
        shutil.rmtree(path, ignore_errors=True)
        raise


def _swap(new: Path, out: Path, owned: Callable[[Path], bool]) -> None:
    """Put folder ``new`` in the place of ``out``, keeping the old entries ``owned`` rejects."""
    check_output(out, force=True)  # it may have become a file while we worked
    if not out.exists():
        os.rename(new, out)
        return
    old = new.with_name(new.name + "-old")
    os.rename(out, old)
    try:
        os.rename(new, out)
    except OSError:  # put the old folder back: the caller sees the error, not a gap
        os.rename(old, out)
        raise
    for entry in sorted(old.iterdir()):
        if not owned(entry) and not (out / entry.name).exists():
            os.rename(entry, out / entry.name)
    shutil.rmtree(old, ignore_errors=True)
