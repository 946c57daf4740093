"""The published sled-dog recordings: ``python -m sledmj.data fetch|where``.

::

    python -m sledmj.data fetch [--dest DIR] [--base-url URL] [--json]
    python -m sledmj.data where [--data DIR] [--json]

``--json`` prints ``{"folder", "source", "recordings": [{"file", "path", "present", "status",
"sha256"}]}`` (``sha256``: the pinned checksum, which ``fetch`` verifies; ``status``: ``found``,
``missing`` or ``corrupted``, a file there whose checksum is not the pinned one; ``present``: found).
``where`` exits with status 1 when a recording is missing or corrupted; ``fetch`` replaces a
corrupted file and says so.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from sledmj.cli import common


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.data", "The published sled-dog recordings.")
    sub = p.add_subparsers(dest="command", required=True)
    fetch_help = "download both published CSV files into $SLEDMJ_DATA if set, else the user cache (checksums verified)"
    p_fetch = sub.add_parser("fetch", help=fetch_help, description=fetch_help[0].upper() + fetch_help[1:] + ".")
    p_fetch.add_argument("--dest", help="folder to download into (default: --data rules: $SLEDMJ_DATA, else the user cache)")
    p_fetch.add_argument("--base-url", default=None, help="a mirror of the authors' Section1_Gait_Statics folder")
    common.add_json(p_fetch, "the files and their checksums")
    p_fetch.set_defaults(runner=run_fetch)
    p_where = sub.add_parser("where", help="print the data folder sledmj uses and whether the recordings are there")
    p_where.add_argument("--data", help="data folder (else $SLEDMJ_DATA, else the user cache)")
    common.add_json(p_where, "the folder and the files")
    p_where.set_defaults(runner=run_where)
    return p


def _listing(folder: Path, source: str) -> dict:
    from sledmj.data.fetch import file_status
    from sledmj.data.registry import PUBLISHED

    rows = []
    for e in PUBLISHED:
        status = file_status(folder / e.filename, e.sha256)
        rows.append({"file": e.filename, "path": str(folder / e.filename), "present": status == "found",
                     "status": status, "sha256": e.sha256})
    return {"folder": str(folder), "source": source, "recordings": rows}


def run_fetch(args: argparse.Namespace) -> int:
    from sledmj.data.fetch import BASE_URL, fetch
    from sledmj.data.locate import data_source

    paths = fetch(args.dest, base_url=args.base_url or BASE_URL)
    if args.json:
        folder = paths[0].parent if paths else Path(args.dest or ".")
        common.print_json(_listing(folder, "--dest" if args.dest else data_source(None)))
    else:
        for path in paths:
            print(path)
    return 0


def run_where(args: argparse.Namespace) -> int:
    from sledmj.data.locate import data_dir, data_source

    info = _listing(data_dir(args.data), data_source(args.data))
    if args.json:
        common.print_json(info)
    else:
        print(f"{info['folder']}  (from {info['source']})")
        for r in info["recordings"]:
            print(f"  {r['status']:<9}  {r['file']}")
    missing = [r["file"] for r in info["recordings"] if r["status"] == "missing"]
    corrupted = [r["file"] for r in info["recordings"] if r["status"] == "corrupted"]
    why = []
    if missing:
        why.append(f"{', '.join(missing)} missing")
    if corrupted:
        why.append(f"{', '.join(corrupted)} corrupted (SHA-256 not the pinned one)")
    if why:
        raise common.Failed(f"{'; '.join(why)} in {info['folder']}: run `python -m sledmj.data fetch` to download"
                            + (" (it replaces a corrupted file)" if corrupted else ""))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
