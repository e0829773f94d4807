"""``python -m stiffjax.cli``: the ``stiffjax`` console script."""

import sys

from .main import main

sys.exit(main())
