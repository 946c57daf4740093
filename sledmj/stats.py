"""``python -m sledmj.stats``: the command line of :mod:`sledmj.cli.stats`."""

import sys

from sledmj.cli.stats import main

if __name__ == "__main__":
    sys.exit(main())
