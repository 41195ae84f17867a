"""``python -m utpp.cli``: the ``utpp`` command line."""

import sys

from utpp.cli import main

sys.exit(main())
