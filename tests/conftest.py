"""Shared fixtures: where the real recordings and the authors' reference files live.

The published data are never copied into this repository. Tests that need them read them from
``$SLEDMJ_DATA`` (recordings) and ``$SLEDMJ_REFERENCE`` (anchor solutions, Octave runs), which
default to ``../shared/data/sled-dogs`` and ``../shared/reference`` next to the clone, and skip
with a visible reason when they are absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


def _dir_from_env(var: str, default: Path) -> Path:
    value = os.environ.get(var)
    path = Path(value) if value else default
    return path if path.is_absolute() else (ROOT / path).resolve()


DATA_DIR = _dir_from_env("SLEDMJ_DATA", SHARED / "data" / "sled-dogs")
REFERENCE_DIR = _dir_from_env("SLEDMJ_REFERENCE", SHARED / "reference")

IND1_CSV = "Individual_1_GX010290_120_Hz.csv"
IND2_CSV = "Individual_2_GX010293_125_Hz.csv"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    if not (DATA_DIR / IND1_CSV).is_file() or not (DATA_DIR / IND2_CSV).is_file():
        pytest.skip(f"published recordings not found in {DATA_DIR} (set SLEDMJ_DATA)")
    return DATA_DIR


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    if not (REFERENCE_DIR / "anchor-solutions").is_dir() or not (REFERENCE_DIR / "octave-runs").is_dir():
        pytest.skip(f"authors' reference files not found in {REFERENCE_DIR} (set SLEDMJ_REFERENCE)")
    return REFERENCE_DIR
