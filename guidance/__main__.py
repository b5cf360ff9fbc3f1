"""``python -m guidance``: the same entry point as the ``guidance`` command."""

import sys

from guidance.cli import main

sys.exit(main())
