"""``python -m qpucm`` is the ``qpucm`` command."""

import sys

from .cli import main

sys.exit(main())
