"""The command line: ``jaxpivot demo | plan | action | sweep | fit``.

One module per sub-command (``add_parser(subparsers)``, ``run(args) -> int``); ``app``
dispatches. The CLI is an application on top of the library: it alone turns on JAX's
persistent compilation cache.

This package's own import is light (``sys`` and :mod:`jaxpivot.cli._interrupt`): the
``jaxpivot`` program, :func:`console`, takes over Ctrl-C before it imports anything else, so
that a Ctrl-C in its first moments is "interrupted" too, not a traceback from an import.
"""

from __future__ import annotations

import sys

from jaxpivot.cli import _interrupt

__all__ = ["console", "main"]


def main(argv: list[str] | None = None) -> int:
    """Run ``jaxpivot ARGV`` in this process and return its exit code (never raises); see
    :func:`jaxpivot.cli.app.main`."""
    from jaxpivot.cli.app import main as run

    return run(argv)


def console() -> None:
    """The ``jaxpivot`` program (and ``python -m jaxpivot``): the command on ``sys.argv``,
    then exit with its code. Ctrl-C is handled from the first line (:mod:`._interrupt`):
    "interrupted", exit 130; once the command is over a Ctrl-C is ignored (it used to print a
    traceback from the interpreter's exit). An interrupted command exits at once, without
    waiting for the kernels still compiling on background threads (:func:`._interrupt.abandon`)."""
    with _interrupt.installed(restore=False):
        try:
            from jaxpivot.cli.app import run_argv

            code = run_argv(None)
            _interrupt.ignore()
        except KeyboardInterrupt:  # in the imports, or between the command's end and ignore()
            _interrupt.ignore()
            print("interrupted", file=sys.stderr)
            code = _interrupt.INTERRUPTED
    if code == _interrupt.INTERRUPTED:
        _interrupt.abandon(code)
    sys.exit(code)
