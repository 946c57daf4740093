"""Where the recordings are: ``--data DIR``, else ``$SLEDMJ_DATA``, else a user cache folder."""

from __future__ import annotations

import os
from pathlib import Path

from sledmj.data.registry import PUBLISHED
from sledmj.errors import NoDataError

ENV_VAR = "SLEDMJ_DATA"


def cache_dir() -> Path:
    """The user cache folder ``python -m sledmj.data fetch`` downloads into."""
    import platformdirs

    return Path(platformdirs.user_cache_dir("sledmj")) / "sled-dogs"


def data_dir(data: str | Path | None = None) -> Path:
    """The recordings folder: ``data`` if given, else ``$SLEDMJ_DATA`` if set, else :func:`cache_dir`.

    The folder is not required to exist; :func:`published_paths` checks it.
    """
    if data is not None:
        return Path(data).expanduser()
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).expanduser()
    return cache_dir()


def data_source(data: str | Path | None = None) -> str:
    """How :func:`data_dir` chose its folder: ``"--data"``, ``"$SLEDMJ_DATA"`` or ``"cache"``."""
    if data is not None:
        return "--data"
    return f"${ENV_VAR}" if os.environ.get(ENV_VAR) else "cache"


def published_paths(data: str | Path | None = None) -> list[Path]:
    """Paths of both published recordings in the data folder.

    Raises:
        NoDataError: a file is missing; the message says where sledmj looked and how to fix it.
    """
    folder = data_dir(data)
    paths = [folder / p.filename for p in PUBLISHED]
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise NoDataError(
            f"published recording(s) {', '.join(missing)} not found in {folder} "
            f"(chosen by {data_source(data)}); run `python -m sledmj.data fetch` or point "
            f"--data / ${ENV_VAR} at the folder holding them"
        )
    return paths
