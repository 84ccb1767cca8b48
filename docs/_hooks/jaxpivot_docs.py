"""MkDocs hook: the pages that are generated from the code, so they cannot drift from it.

Two markers, each alone on a line of a page, are expanded before the Markdown is rendered:

* ``<!-- api: PACKAGE -->`` becomes the API reference of one package: every public name of its
  lazy ``_EXPORTS`` table (the names ``import PACKAGE`` offers), grouped by the module that
  defines it, each rendered by mkdocstrings from its docstring. A name that another package
  defines (a re-export) is a link to that package's page instead, so each object is rendered
  once. A plain module (``jaxpivot.cache``) is rendered from its ``__all__``.
* ``<!-- rosmsgs: -->`` becomes the definitions of the two ``jaxpivot_msgs`` message types that
  a bag stores (``jaxpivot.task.rosbag.MSG_DEFS``), one code block each.
* ``<!-- cli: -->`` becomes the ``--help`` text of ``jaxpivot`` and of each sub-command, taken
  from the argparse parser the command line builds (``jaxpivot.cli.app.build_parser``; that
  imports no JAX, Pinocchio or matplotlib).

The checkout's own source is documented: the repository root is put first on ``sys.path``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

_MARKER = re.compile(r"^<!-- (api|cli|rosmsgs): ?([\w.]*) -->$", re.MULTILINE)

# the API pages: package -> page (relative to docs/api/)
API_PAGES = {
    "jaxpivot": "jaxpivot.md",
    "jaxpivot.pivot": "pivot.md",
    "jaxpivot.sweeps": "sweeps.md",
    "jaxpivot.kernels": "kernels.md",
    "jaxpivot.action": "action.md",
    "jaxpivot.fit": "fit.md",
    "jaxpivot.arm": "arm.md",
    "jaxpivot.path": "path.md",
    "jaxpivot.timing": "timing.md",
    "jaxpivot.task": "task.md",
    "jaxpivot.sim": "sim.md",
    "jaxpivot.viewer": "viewer.md",
    "jaxpivot.study": "study.md",
    "jaxpivot.cache": "cache.md",
    "jaxpivot.errors": "errors.md",
}


def exports(package: str) -> dict[str, str]:
    """Public name -> defining module: the package's ``_EXPORTS``, else a module's ``__all__``,
    else the classes and functions a module defines."""
    module = importlib.import_module(package)
    table = getattr(module, "_EXPORTS", None)
    if table is not None:
        return dict(table)
    names = getattr(module, "__all__", None)
    if names is None:  # the classes and functions the module defines itself
        names = [
            n
            for n, v in vars(module).items()
            if not n.startswith("_") and getattr(v, "__module__", None) == package
        ]
    return {name: package for name in names}


def _home(module: str) -> str:
    """The API package whose page renders objects of ``module`` (the longest prefix)."""
    owners = [p for p in API_PAGES
              if p != "jaxpivot" and (module == p or module.startswith(p + "."))]  # fmt: skip
    return max(owners, key=len) if owners else "jaxpivot"


def api_markdown(package: str) -> str:
    """The reference of ``package``: one section per defining module (its docstring, then its
    exported names), one entry per name."""
    by_module: dict[str, list[str]] = {}
    for name, module in sorted(exports(package).items()):
        by_module.setdefault(module, []).append(name)
    out: list[str] = []
    for module in sorted(by_module):
        names = by_module[module]
        home = _home(module)
        if home != package:  # defined elsewhere: link to where it is rendered
            links = ", ".join(f"[`{n}`]({API_PAGES[home]}#{module}.{n})" for n in names)
            out.append(f"- from `{module}`: {links}")
            continue
        if module != package:  # the module's own docstring, under a heading of its name
            out.append(
                f"::: {module}\n    options:\n      members: false\n"
                "      heading_level: 2\n      show_root_full_path: true\n"
            )
        for name in names:
            out.append(f"::: {module}.{name}\n")
    return "\n".join(out) + "\n"


def cli_markdown() -> str:
    """``jaxpivot --help`` and each sub-command's ``--help``, as code blocks (100 columns)."""
    from jaxpivot.cli.app import build_parser

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"
    try:
        parser = build_parser()
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        blocks = [("jaxpivot", parser)] + [(f"jaxpivot {n}", p) for n, p in sub.choices.items()]
        out = []
        for title, p in blocks:
            anchor = title.replace(" ", "-")
            out.append(f"## `{title}` {{#{anchor}}}\n\n```text\n{p.format_help().rstrip()}\n```\n")
        return "\n".join(out)
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old


def rosmsgs_markdown() -> str:
    """Each ``jaxpivot_msgs`` type of ``MSG_DEFS`` as a titled ``.msg`` code block."""
    from jaxpivot.task.rosbag import MSG_DEFS

    return "\n".join(
        f"`{name}`:\n\n```text\n{text.rstrip()}\n```\n" for name, text in MSG_DEFS.items()
    )


def on_page_markdown(markdown: str, page, config, files) -> str:  # the MkDocs hook API
    """Expand the markers of one page (MkDocs calls this for every page)."""

    def expand(match: re.Match) -> str:
        kind, arg = match.group(1), match.group(2)
        if kind == "api":
            return api_markdown(arg)
        if kind == "rosmsgs":
            return rosmsgs_markdown()
        return cli_markdown()

    return _MARKER.sub(expand, markdown)
