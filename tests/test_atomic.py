"""Atomic writes: the old file or the whole new one, with ordinary permissions."""

import os
import stat

import pytest

from sledmj.atomic import atomic_write, atomic_write_json, json_safe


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


def test_json_safe_makes_strict_json(tmp_path):
    import numpy as np

    obj = {"a": float("nan"), "b": [float("inf"), np.float64(2.5), np.int64(3)], "c": (1, "x"), "d": {"e": -float("inf")}}
    safe = json_safe(obj)
    assert safe == {"a": None, "b": [None, 2.5, 3], "c": [1, "x"], "d": {"e": None}}
    assert type(safe["b"][1]) is float and type(safe["b"][2]) is int
    atomic_write_json(tmp_path / "s.json", safe)  # allow_nan=False would raise on a leftover NaN
