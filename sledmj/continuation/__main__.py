"""``python -m sledmj.continuation``: see :mod:`sledmj.cli.continuation`."""

from sledmj.cli.continuation import main

raise SystemExit(main())
