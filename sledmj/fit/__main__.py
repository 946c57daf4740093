"""``python -m sledmj.fit``: see :mod:`sledmj.fit.cli`."""

from sledmj.fit.cli import main

raise SystemExit(main())
