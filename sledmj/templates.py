"""``python -m sledmj.templates``: the command line of :mod:`sledmj.data.templates`."""

import sys

from sledmj.data.templates import main

if __name__ == "__main__":
    sys.exit(main())
