"""Where recordings are looked for, and ``python -m sledmj.data fetch|where``."""

from __future__ import annotations

import functools
import http.server
import json
import shutil
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from sledmj.data import fetch
from sledmj.cli.data import main as data_main
from sledmj.data.locate import cache_dir, data_dir, published_paths
from sledmj.data.registry import PUBLISHED
from sledmj.errors import NoDataError

UNREACHABLE = "http://127.0.0.1:9/"  # the discard port: connection refused at once, no network needed


def test_data_dir_precedence(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("SLEDMJ_DATA", raising=False)
    assert data_dir() == cache_dir() and cache_dir().name == "sled-dogs" and "sledmj" in str(cache_dir())
    monkeypatch.setenv("SLEDMJ_DATA", str(tmp_path / "env"))
    assert data_dir() == tmp_path / "env"
    assert data_dir(tmp_path / "opt") == tmp_path / "opt"
    with pytest.raises(NoDataError, match=r"not found in .*env \(chosen by \$SLEDMJ_DATA\).*sledmj.data fetch"):
        published_paths()


def test_where(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert data_main(["where", "--data", str(tmp_path)]) == 1
    out = capsys.readouterr()
    assert str(tmp_path) in out.out and out.out.count("missing") == 2 and "fetch" in out.err
    for p in PUBLISHED:
        (tmp_path / p.filename).write_text("x")
    assert data_main(["where", "--data", str(tmp_path)]) == 1  # there, but not the published files
    out = capsys.readouterr()
    assert out.out.count("corrupted") == 2 and "found" not in out.out
    assert "SHA-256 not the pinned one" in out.err and "replaces a corrupted file" in out.err
    assert data_main(["where", "--data", str(tmp_path), "--json"]) == 1
    rows = json.loads(capsys.readouterr().out)["recordings"]
    assert [(r["status"], r["present"]) for r in rows] == [("corrupted", False)] * 2


def test_where_found_and_fetch_names_a_corrupted_file(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    import hashlib

    import pooch

    from sledmj.data import registry
    from sledmj.data.fetch import fetch as fetch_files

    pinned = [replace(p, sha256=hashlib.sha256(f"{p.filename}\n".encode()).hexdigest()) for p in PUBLISHED]
    monkeypatch.setattr(registry, "PUBLISHED", tuple(pinned))
    monkeypatch.setattr(sys.modules["sledmj.data.fetch"], "PUBLISHED", tuple(pinned))
    for p in pinned:
        (tmp_path / p.filename).write_text(f"{p.filename}\n")
    assert data_main(["where", "--data", str(tmp_path)]) == 0
    assert capsys.readouterr().out.count("  found ") == 2
    (tmp_path / pinned[1].filename).write_text("truncated")
    notes: list[str] = []

    def retrieve(url, known_hash, fname, path, progressbar):  # a download that restores the file
        (Path(path) / fname).write_text(f"{fname}\n")
        return str(Path(path) / fname)

    monkeypatch.setattr(pooch, "retrieve", retrieve)
    fetch_files(tmp_path, log=notes.append)
    assert len(notes) == 1 and pinned[1].filename in notes[0] and "corrupted" in notes[0] and "replacing" in notes[0]
    assert data_main(["where", "--data", str(tmp_path)]) == 0


def test_fetch_help_says_where_it_downloads(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["-h"], ["fetch", "-h"]):
        with pytest.raises(SystemExit) as info:
            data_main(argv)
        assert info.value.code == 0
        text = " ".join(capsys.readouterr().out.split()).lower()  # argparse wraps long lines; the description is capitalised
        assert "download both published csv files into $sledmj_data if set, else the user cache" in text


def test_fetch_without_network_is_one_sentence(tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "sledmj.data", "fetch", "--dest", str(tmp_path), "--base-url", UNREACHABLE],
        capture_output=True, text=True, timeout=60,
    )
    assert run.returncode == 2 and run.stdout == ""
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in run.stderr
    assert lines[0].startswith("error: could not download Individual_1_GX010290_120_Hz.csv from http://127.0.0.1:9/")
    assert "no network connection" in lines[0]
    assert not any(tmp_path.iterdir())  # nothing half-downloaded left behind


@pytest.fixture()
def mirror(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    """A local HTTP server standing in for GitHub (serves tmp_path/mirror)."""
    root = tmp_path / "mirror"
    root.mkdir()

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args: object) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(root)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/", root
    finally:
        server.shutdown()
        server.server_close()


def test_fetch_verifies_checksums(data_dir: Path, mirror: tuple[str, Path], tmp_path: Path) -> None:
    url, root = mirror
    for p in PUBLISHED:
        shutil.copy(data_dir / p.filename, root / p.filename)
    dest = tmp_path / "dest"
    paths = fetch(dest, base_url=url)
    assert [p.name for p in paths] == [p.filename for p in PUBLISHED]
    assert all((dest / p.filename).stat().st_size == (data_dir / p.filename).stat().st_size for p in PUBLISHED)
    assert published_paths(dest) == paths
    # a changed upstream file is refused
    (root / PUBLISHED[0].filename).write_text("epoch,force\n1,2\n")
    with pytest.raises(NoDataError, match="SHA-256 does not match the pinned one"):
        fetch(tmp_path / "other", base_url=url)


def test_fetch_missing_upstream_file(mirror: tuple[str, Path], tmp_path: Path) -> None:
    url, _ = mirror
    with pytest.raises(NoDataError, match=r"could not download Individual_1_GX010290_120_Hz.csv from http://127.0.0.1:\d+/"):
        fetch(tmp_path / "d", base_url=url)
