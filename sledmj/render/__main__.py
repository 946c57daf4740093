"""``python -m sledmj.render``."""

from sledmj.render.core import main

raise SystemExit(main())
