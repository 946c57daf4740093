"""Atomic writes: the old file or the whole new one, with ordinary permissions."""

import os
import stat

import pytest

from sledmj.atomic import atomic_write, atomic_write_json


def test_atomic_write_replaces_whole_and_keeps_old_on_failure(tmp_path):
    p = tmp_path / "r.json"
    atomic_write_json(p, {"a": 1})
    assert p.read_text().strip().endswith("}")
    mode = stat.S_IMODE(os.stat(p).st_mode)
    assert mode & 0o044  # readable by group/others under a usual umask, not mkstemp's 0600

    def boom(tmp):
        tmp.write_text("partial")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        atomic_write(p, boom)
    assert '"a": 1' in p.read_text()
    assert [q.name for q in tmp_path.iterdir()] == ["r.json"]  # no temporary left behind
