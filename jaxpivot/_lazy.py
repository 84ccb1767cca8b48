"""Lazy export tables for jaxpivot's packages, so that importing a package stays light.

A package lists its public names and the module defining each; a name's module is imported on
first access (PEP 562 ``__getattr__``) and the value cached on the package. Every package keeps
an ``if TYPE_CHECKING:`` block that mirrors its table for IDEs and type checkers; a test checks
that the two agree.
"""

from __future__ import annotations

import importlib
import sys
import warnings
from collections.abc import Callable
from typing import Any


def attach(
    package: str, exports: dict[str, str], moved: dict[str, str] | None = None
) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for ``package``.

    Args:
        package: the package's ``__name__``.
        exports: public name -> absolute name of the module that defines it.
        moved: names the package used to export -> the package that exports them now. They
            still resolve, with a ``DeprecationWarning`` that names the new place; they are
            not in ``__all__`` or ``dir()``.
    """
    moved = moved or {}

    def __getattr__(name: str) -> Any:
        if name in moved:
            warnings.warn(f"{package}.{name} moved to {moved[name]}.{name}; import it from "
                          f"there", DeprecationWarning, stacklevel=2)  # fmt: skip
            return getattr(importlib.import_module(moved[name]), name)
        try:
            module = exports[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__, sorted(exports)
