"""``python -m sledmj.simulate``: the command line of :mod:`sledmj.cli.simulate`."""

import sys

from sledmj.cli.simulate import main

if __name__ == "__main__":
    sys.exit(main())
