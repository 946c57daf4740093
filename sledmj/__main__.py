"""``python -m sledmj``: list the tools; ``python -m sledmj <tool> ...`` runs one (:mod:`sledmj.cli`)."""

from sledmj.cli import main

raise SystemExit(main())
