"""Griffe extension: the Sphinx roles in jaxpivot's docstrings as links in the Markdown site.

The docstrings are Google style ("Args:", "Returns:", ...) with reStructuredText inline markup
(``:class:`Scene```, ``:func:`jaxpivot.task.scene.load_scene```). Markdown has no roles, so each
role becomes an *optional* cross-reference: a link when the named object is on the site, plain
code when it is not (a private module, a third-party name), never a broken link or a warning.
A relative name is resolved in the docstring owner's scope (its module's names and imports);
``~a.b.c`` shows ``c``, as in Sphinx. A paragraph ending in ``::`` (a literal block follows, which
Markdown shows as code already) ends in ``:``. Nothing in the source files is changed.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:class|func|meth|attr|mod|data|exc|obj):`(~?)([\w.]+)(?:\(\))?`")
# "text::" before an indented literal block: in Markdown the block is already code
LITERAL = re.compile(r"::\n(?=[ \t]*\n)")


def _resolve(obj: griffe.Object, name: str) -> str:
    """The full path of ``name`` as seen from ``obj`` (or ``name`` itself if unknown)."""
    if name.startswith("jaxpivot"):
        return name
    head, _, rest = name.partition(".")
    scope: Any = obj
    while scope is not None:
        try:
            full = scope.resolve(head)
        except Exception:  # griffe raises NameResolutionError (or an alias error) here
            scope = scope.parent
            continue
        return f"{full}.{rest}" if rest else full
    return name


def rewrite(obj: griffe.Object, text: str) -> str:
    """``text`` with each role replaced by an optional autorefs cross-reference, and the
    ``::`` that opens a literal block shown as ``:``."""

    def one(match: re.Match) -> str:
        tilde, name = match.group(1), match.group(2)
        shown = name.rsplit(".", 1)[-1] if tilde else name
        target = _resolve(obj, name)
        return f'<autoref identifier="{target}" optional><code>{shown}</code></autoref>'

    return LITERAL.sub(":\n", ROLE.sub(one, text))


class SphinxRoles(griffe.Extension):
    """Rewrite the roles of every docstring of a loaded package."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        stack: list[griffe.Object] = [pkg]
        while stack:
            obj = stack.pop()
            if obj.docstring is not None and ":" in obj.docstring.value:
                obj.docstring.value = rewrite(obj, obj.docstring.value)
            stack.extend(m for m in obj.members.values() if not m.is_alias)
