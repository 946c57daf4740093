"""``python -m sledmj.data fetch|where``: see :mod:`sledmj.cli.data`."""

from sledmj.cli.data import main

if __name__ == "__main__":
    raise SystemExit(main())
