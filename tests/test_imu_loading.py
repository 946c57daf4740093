"""Loading a stance model from a command line: one-line errors for a missing file or a missing PyTorch."""

from __future__ import annotations

import sys

import pytest

from sledmj.errors import SledmjError
from sledmj.imu import load_model, require_torch


def _without_torch(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)  # import torch now raises ModuleNotFoundError
    for name in [n for n in sys.modules if n == "sledmj.imu.model" or n.startswith("sledmj.imu.model.")]:
        monkeypatch.delitem(sys.modules, name)


def test_a_missing_model_file_is_named_before_torch_is_needed(tmp_path, monkeypatch):
    _without_torch(monkeypatch)
    with pytest.raises(ValueError, match=r"nope\.pt: no such model file"):
        load_model(str(tmp_path / "nope.pt"), "sledmj.imu.x")


def test_without_torch_the_command_is_named_with_how_to_install(tmp_path, monkeypatch):
    _without_torch(monkeypatch)
    f = tmp_path / "m.pt"
    f.write_bytes(b"")
    with pytest.raises(SledmjError, match=r"^sledmj\.imu\.x needs PyTorch: pip install 'sledmj\[imu\]'$"):
        load_model(str(f), "sledmj.imu.x")
    with pytest.raises(SledmjError, match=r"^sledmj\.imu\.y needs PyTorch to predict: "):
        require_torch("sledmj.imu.y", " to predict")
