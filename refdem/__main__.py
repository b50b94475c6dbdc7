"""``python -m refdem``: the command line (see refdem.cli)."""

import sys

from .cli import main

sys.exit(main())
