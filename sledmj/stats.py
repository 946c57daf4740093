"""``python -m sledmj.stats``: the command line of :mod:`sledmj.data.stats`."""

import sys

from sledmj.data.stats import main

if __name__ == "__main__":
    sys.exit(main())
