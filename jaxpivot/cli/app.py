"""Command line: ``jaxpivot demo | plan | action | sweep | fit``.

Each sub-command lives in its own module ``jaxpivot.cli.<name>`` exposing
``add_parser(subparsers)`` and ``run(args) -> int``; this file only dispatches. Degrees are
accepted where a person types angles (options ending in ``-deg``). Exit codes: 0 success,
1 the task failed (infeasible, unreachable, no path), 2 bad usage or bad input.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from importlib.metadata import PackageNotFoundError, version

SUBCOMMANDS = ("demo", "plan", "action", "sweep", "fit")


def _version() -> str:
    """The installed distribution's version, as ``jaxpivot.__version__`` reads it (the CLI may
    not import the top-level facade)."""
    try:
        return version("jaxpivot")
    except PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
        return "0+unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxpivot",
        description="Plan an arm motion that pivots a grasped object to a wanted angle.",
    )
    parser.add_argument("--version", action="version", version=f"jaxpivot {_version()}",
                        help="print the installed version (jaxpivot X.Y.Z) and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"jaxpivot.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"jaxpivot.cli.{name}":
                raise
            continue
        p = module.add_parser(sub)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    from jaxpivot.cli._cache import enable_compilation_cache
    from jaxpivot.errors import JaxPivotError

    parser = build_parser()
    args = parser.parse_args(argv)
    enable_compilation_cache()
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except JaxPivotError as exc:
        print(f"jaxpivot {args.command}: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError) else 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
