"""Small inputs shared by the IMU training tests: stance arrays drawn from footfall runs, and the
first 1,200 samples of Individual 1 with a tiny network's settings (a training of a few seconds)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from sledmj.model.legs import LIMBS

IND1 = "Individual_1_GX010290_120_Hz.csv"
#: Training settings of the tiny runs (5 steps, one member, one thread, seed 7).
KW = dict(test_fraction=0.5, window_s=0.5, batch=4, steps=5, threads=1, seed=7, members=1)
#: Sum of |weights| of the tiny network trained with ``KW`` and every option off, measured with commit
#: b0a4c97's ``sledmj/imu/train.py`` (before the hind options existed), torch 2.13.0+cpu, one thread.
RECIPE_FINGERPRINT = 350.5360136076815
FINGERPRINT_TORCH = "2.13.0+cpu"


def stance(n: int, runs: dict[str, list[tuple[int, int]]], dtype=np.int8) -> np.ndarray:
    """An ``(n, 4)`` stance array (limbs in :data:`sledmj.model.legs.LIMBS` order) with 1 over each ``[a, b)``."""
    y = np.zeros((n, 4), dtype=dtype)
    for limb, rr in runs.items():
        for a, b in rr:
            y[a:b, LIMBS.index(limb)] = 1
    return y


def head_of_individual_1(data_dir: Path):
    """Individual 1's recording cut to its first 1,200 samples."""
    from sledmj.data import load_recording

    rec = load_recording(data_dir / IND1)
    cut = lambda a: None if a is None else a[:1200]  # noqa: E731
    return dataclasses.replace(rec, epoch_ms=cut(rec.epoch_ms), stance=cut(rec.stance), force_raw_n=cut(rec.force_raw_n),
                               accel_g=cut(rec.accel_g), gyro_dps=cut(rec.gyro_dps), frame=cut(rec.frame))


def tiny_model_config():
    from sledmj.imu.model import ModelConfig

    return ModelConfig(conv_channels=8, hidden=16, layers=1)


def weights_fingerprint(state) -> float:
    return float(sum(v.double().abs().sum() for v in state.values()))
