"""Command line: ``jaxpivot demo | plan | action | sweep | fit | replay | view | study``.

Each sub-command lives in its own module ``jaxpivot.cli.<name>`` exposing
``add_parser(subparsers)`` and ``run(args) -> int``; this file only dispatches. Degrees are
accepted where a person types angles (options ending in ``-deg``). Exit codes: 0 success,
1 the task failed (infeasible, unreachable, no path), 2 bad usage or bad input. A bad option
value is reported on one line (argparse's ``PROG: error: argument --opt: ...``) and ``main``
returns the exit code instead of raising ``SystemExit``, so it can be called in-process.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from jaxpivot._version import __version__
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
    from jaxpivot.cache import enable_compilation_cache
    from jaxpivot.errors import JaxPivotError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a bad option, already reported by argparse (2)
        return exc.code if isinstance(exc.code, int) else 2
    enable_compilation_cache()
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except JaxPivotError as exc:
        print(f"jaxpivot {args.command}: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError) else 1
    except BrokenPipeError:  # stdout closed early (``| head``): stop quietly
        sys.stdout = open(os.devnull, "w")  # the interpreter closes it at exit
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
