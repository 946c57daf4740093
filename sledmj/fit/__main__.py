"""``python -m sledmj.fit``: see :mod:`sledmj.cli.fit`."""

from sledmj.cli.fit import main

raise SystemExit(main())
