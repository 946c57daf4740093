"""``python -m sledmj.data fetch [--dest DIR]`` and ``python -m sledmj.data where [--data DIR]``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sledmj.errors import SledmjError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m sledmj.data", description="The published sled-dog recordings.")
    sub = parser.add_subparsers(dest="command", required=True)
    fetch_help = "download both published CSV files into $SLEDMJ_DATA if set, else the user cache (checksums verified)"
    p_fetch = sub.add_parser("fetch", help=fetch_help, description=fetch_help[0].upper() + fetch_help[1:] + ".")
    p_fetch.add_argument("--dest", help="folder to download into (default: --data rules: $SLEDMJ_DATA, else the user cache)")
    p_fetch.add_argument("--base-url", default=None, help="a mirror of the authors' Section1_Gait_Statics folder")
    p_fetch.set_defaults(runner=_run_fetch)
    p_where = sub.add_parser("where", help="print the data folder sledmj uses and whether the recordings are there")
    p_where.add_argument("--data", help="data folder (else $SLEDMJ_DATA, else the user cache)")
    p_where.set_defaults(runner=_run_where)
    return parser


def _run_fetch(args: argparse.Namespace) -> int:
    from sledmj.data.fetch import BASE_URL, fetch

    paths = fetch(args.dest, base_url=args.base_url or BASE_URL)
    for path in paths:
        print(path)
    return 0


def _run_where(args: argparse.Namespace) -> int:
    from sledmj.data.locate import data_dir, data_source
    from sledmj.data.registry import PUBLISHED

    folder = data_dir(args.data)
    print(f"{folder}  (from {data_source(args.data)})")
    found = 0
    for entry in PUBLISHED:
        present = (folder / entry.filename).is_file()
        found += present
        print(f"  {'found  ' if present else 'missing'}  {entry.filename}")
    if found < len(PUBLISHED):
        print("run `python -m sledmj.data fetch` to download the missing file(s)", file=sys.stderr)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.runner(args)
    except SledmjError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
