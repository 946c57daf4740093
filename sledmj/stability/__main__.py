"""``python -m sledmj.stability``: see :mod:`sledmj.cli.stability`."""

from sledmj.cli.stability import main

raise SystemExit(main())
