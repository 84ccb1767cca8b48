"""``python -m jaxpivot.cli`` is the ``jaxpivot`` command."""

import sys

from jaxpivot.cli.app import main

sys.exit(main())
