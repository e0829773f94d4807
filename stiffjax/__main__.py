"""``python -m stiffjax``: the ``stiffjax`` command line (:mod:`stiffjax.cli`)."""

import sys

from .cli.main import main

sys.exit(main())
