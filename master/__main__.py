"""``python -m master``: the ``semiactive-ftc`` command line."""

import sys

from .app.cli import main

sys.exit(main())
