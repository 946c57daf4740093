"""``python -m sledmj.templates``: the command line of :mod:`sledmj.cli.templates`."""

import sys

from sledmj.cli.templates import main

if __name__ == "__main__":
    sys.exit(main())
