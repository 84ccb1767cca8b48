"""``python -m jaxpivot.cli`` is the ``jaxpivot`` command."""

from jaxpivot.cli import console

console()
