"""Command line: ``jaxpivot demo | plan | action | sweep | fit | replay | view | study``.

Each sub-command lives in its own module ``jaxpivot.cli.<name>`` exposing
``add_parser(subparsers)`` and ``run(args) -> int``; this file only dispatches. Degrees are
accepted where a person types angles (options ending in ``-deg``). Exit codes: 0 success,
1 the task failed (infeasible, unreachable, no path), 2 bad usage or bad input. A bad option
value is reported on one line (argparse's ``PROG: error: argument --opt: ...``) and ``main``
returns the exit code instead of raising ``SystemExit``, so it can be called in-process.
Errors reading or writing a file (``OSError``) are one line too (exit 2); a Ctrl-C is
"interrupted", exit 130 (:mod:`jaxpivot.cli._interrupt`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import warnings
from collections.abc import Iterator

from jaxpivot._version import __version__
from jaxpivot.cli import _interrupt
from jaxpivot.cli._common import one_line_errors

SUBCOMMANDS = ("demo", "plan", "action", "sweep", "fit", "replay", "view", "study")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxpivot",
        description="Plan an arm motion that pivots a grasped object to a wanted angle.",
    )
    parser.add_argument("--version", action="version", version=f"jaxpivot {__version__}",
                        help="print the installed version (jaxpivot X.Y.Z) and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"jaxpivot.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"jaxpivot.cli.{name}":
                raise
            continue
        p = one_line_errors(module.add_parser(sub), name)
        p.set_defaults(_run=module.run)
    return one_line_errors(parser, "")


def main(argv: list[str] | None = None) -> int:
    """Run ``jaxpivot ARGV`` in this process and return its exit code (never raises).

    A Ctrl-C gives "interrupted" on stderr and 130, at any moment (see
    :mod:`jaxpivot.cli._interrupt`); the caller's SIGINT handler is put back on return.
    """
    with _interrupt.installed():
        return run_argv(argv)


def run_argv(argv: list[str] | None) -> int:
    """The command ``argv`` (``sys.argv[1:]`` for None) and its exit code, with its errors,
    warnings and a ``KeyboardInterrupt`` reported on one line each; the caller installs the
    SIGINT handling (:func:`main`, :func:`jaxpivot.cli.console`)."""
    from jaxpivot.errors import JaxPivotError

    command = "jaxpivot"
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help (0) or a bad option, already reported (2)
            return exc.code if isinstance(exc.code, int) else 2
        if not getattr(args, "_run", None):
            parser.print_help()
            return 2
        command = f"jaxpivot {args.command}"
        with _one_line_warnings(command):
            from jaxpivot.cache import enable_compilation_cache

            enable_compilation_cache(defer=True)  # JAX is imported once the inputs are read
            code = int(args._run(args) or 0)
        _interrupt.check()  # an interrupt that a library swallowed: the command did not finish
        return code
    except JaxPivotError as exc:
        print(f"{command}: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError) else 1
    except BrokenPipeError:  # stdout closed early (``| head``): stop quietly
        sys.stdout = open(os.devnull, "w")  # the interpreter closes it at exit
        return 1
    except OSError as exc:  # a file that could not be written or read: one line, not a trace
        print(f"{command}: error: {_os_error(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _interrupt.ignore()  # a second Ctrl-C while we report the first is not a traceback
        print("interrupted", file=sys.stderr)
        return _interrupt.INTERRUPTED


@contextlib.contextmanager
def _one_line_warnings(command: str) -> Iterator[None]:
    """Within the block, jaxpivot's own warnings (the classes of :mod:`jaxpivot.errors`: a
    scene value that looks like radians, a cache folder that cannot be used) print as one
    line, ``jaxpivot CMD: warning: ...``, when they are shown; others as Python shows them."""
    with warnings.catch_warnings():
        previous = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None) -> None:
            if getattr(category, "__module__", "") == "jaxpivot.errors":
                print(f"{command}: warning: {message}", file=sys.stderr)
            else:
                previous(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        yield


def _os_error(exc: OSError) -> str:
    """``exc`` on one line: what failed, on which path."""
    what = exc.strerror or str(exc) or type(exc).__name__
    paths = [p for p in (exc.filename, exc.filename2) if p is not None]
    return f"{what}: " + " -> ".join(repr(str(p)) for p in paths) if paths else what


if __name__ == "__main__":  # pragma: no cover
    from jaxpivot.cli import console

    console()
