"""``python -m sledmj.validate``: the command line of :mod:`sledmj.cli.validate`."""

import sys

from sledmj.cli.validate import main

if __name__ == "__main__":
    sys.exit(main())
