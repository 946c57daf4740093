"""``python -m sledmj.validate``: the command line of :mod:`sledmj.validation.validate`."""

import sys

from sledmj.validation.validate import main

if __name__ == "__main__":
    sys.exit(main())
