"""``python -m sledmj.survey``: see :mod:`sledmj.cli.survey`."""

from sledmj.cli.survey import main

raise SystemExit(main())
