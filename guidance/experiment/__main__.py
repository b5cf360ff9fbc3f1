"""``python -m guidance.experiment experiment FILE ...`` / ``... report DB DIR``."""

import sys

from guidance.experiment.cli import main

if __name__ == "__main__":
    sys.exit(main())
