"""``python -m jaxpivot`` is the ``jaxpivot`` command."""

from jaxpivot.cli import console

console()
