"""The command line: ``jaxpivot demo | plan | action | sweep | fit``.

One module per sub-command (``add_parser(subparsers)``, ``run(args) -> int``); ``app``
dispatches. The CLI is an application on top of the library: it alone turns on JAX's
persistent compilation cache.
"""

from __future__ import annotations

from jaxpivot.cli.app import main

__all__ = ["main"]
