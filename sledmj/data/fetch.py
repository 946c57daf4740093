"""Download the two published recordings from the authors' public GitHub repository.

The files are checked against the SHA-256 sums pinned in :mod:`sledmj.data.registry` (those of
the copies the project was developed on), so a changed upstream file is refused, not used.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Callable
from pathlib import Path

from sledmj.data.locate import data_dir
from sledmj.data.registry import PUBLISHED
from sledmj.errors import NoDataError

REPOSITORY = "DLARlab/2025_Gait_Transitions_in_Load_Pulling_Quadrupeds_Insights"
FOLDER = "Section1_Gait_Statics"
REF = "main"
BASE_URL = f"https://raw.githubusercontent.com/{REPOSITORY}/{REF}/{FOLDER}/"


def sha256_of(path: str | Path) -> str:
    """The SHA-256 of a file, as hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_status(path: str | Path, sha256: str) -> str:
    """``"found"`` (the file, with the pinned checksum), ``"missing"`` or ``"corrupted"`` (there,
    but its SHA-256 is not the pinned one: a truncated download, an edited copy)."""
    path = Path(path)
    if not path.is_file():
        return "missing"
    try:
        return "found" if sha256_of(path) == sha256 else "corrupted"
    except OSError:
        return "corrupted"


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def fetch(dest: str | Path | None = None, *, base_url: str = BASE_URL, progress: bool = False,
          log: Callable[[str], None] = _stderr) -> list[Path]:
    """Download both published CSV files into ``dest`` (default: the data folder) and verify them.

    Files already there with the right checksum are not downloaded again; a file there whose
    checksum does not match (:func:`file_status` ``"corrupted"``) is replaced, and ``log`` says so
    by name.

    Raises:
        NoDataError: a download failed (no network, server error) or a checksum did not match;
            the message is one sentence naming the file and the URL.
    """
    import pooch

    pooch.get_logger().setLevel("WARNING")  # no "Downloading ..." chatter; failures are raised
    folder = data_dir(dest)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise NoDataError(f"cannot create the data folder {folder}: {exc.strerror or exc}") from None
    if not base_url.endswith("/"):
        base_url += "/"
    paths = []
    for entry in PUBLISHED:
        url = base_url + entry.filename
        if file_status(folder / entry.filename, entry.sha256) == "corrupted":
            log(f"note: {folder / entry.filename} is corrupted (its SHA-256 is not the pinned "
                f"{entry.sha256[:12]}...): replacing it with a fresh download")
        try:
            path = pooch.retrieve(
                url, known_hash=f"sha256:{entry.sha256}", fname=entry.filename, path=folder, progressbar=progress
            )
        except ValueError as exc:  # pooch's checksum mismatch
            if "hash" in str(exc).lower():
                raise NoDataError(
                    f"downloaded {entry.filename} from {url} but its SHA-256 does not match the pinned one "
                    f"({entry.sha256[:12]}...); the upstream file has changed, so it was not kept"
                ) from None
            raise NoDataError(f"could not download {entry.filename} from {url}: {_reason(exc)}") from None
        except Exception as exc:  # requests' ConnectionError, HTTPError, timeouts, OSError ...
            raise NoDataError(f"could not download {entry.filename} from {url}: {_reason(exc)}") from None
        paths.append(Path(path))
    return paths


def _reason(exc: BaseException) -> str:
    name = type(exc).__name__
    if "Connection" in name or "Timeout" in name or "Resolve" in str(exc) or "resolve" in str(exc):
        return "no network connection to the server (check your connection or use --base-url for a mirror)"
    text = str(exc).splitlines()[0] if str(exc) else name
    return text[:200]
