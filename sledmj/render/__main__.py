"""``python -m sledmj.render``: see :mod:`sledmj.cli.render`."""

from sledmj.cli.render import main

raise SystemExit(main())
