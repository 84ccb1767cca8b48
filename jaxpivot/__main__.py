"""``python -m jaxpivot`` is the ``jaxpivot`` command."""

import sys

from jaxpivot.cli.app import main

sys.exit(main())
