"""Gait-held-out folds (``sledmj.imu.gaitfolds``): masks by gait family, splicing, scoring only the held-out family."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from sledmj.data.gaits import TOUCHDOWN_ORDERS
from sledmj.data.strides import segment_stance
from sledmj.imu.gaitfolds import FAMILIES, gait_mask, masked_stance
from sledmj.imu.metrics import evaluate_stance, stance_intervals
from sledmj.model.legs import LIMBS

ORDER_OF = {g: o for o, g in TOUCHDOWN_ORDERS.items()}
RATE = 100.0


def _stride(gait: str) -> np.ndarray:
    """40 samples: 10 of flight, then the four touchdowns of ``gait`` 3 samples apart, 8 samples each, then flight."""
    s = np.zeros((40, 4), dtype=np.int8)
    for k, limb in enumerate(ORDER_OF[gait]):
        s[10 + 3 * k : 18 + 3 * k, LIMBS.index(limb)] = 1
    return s


def _run(gaits: list[str]) -> np.ndarray:
    return np.vstack([_stride(g) for g in gaits] + [np.zeros((10, 4), dtype=np.int8)])


GAITS = ["TranR", "TranR", "RotL", "RotL", "RotL", "TranL", "RotR", "TranR", "RotL", "TranR"]


def test_synthetic_strides_segment_to_their_gaits() -> None:
    seg = segment_stance(_run(GAITS), rate_hz=RATE)
    # mid-flight to mid-flight: the first stride has no flight before it, the last no touchdown after
    assert [s.gait for s in seg.strides] == GAITS[1:-1]


def test_gait_mask_covers_exactly_the_family_and_whole_footfalls() -> None:
    y = _run(GAITS)
    seg = segment_stance(y, rate_hz=RATE)
    for family, gaits in FAMILIES.items():
        m = gait_mask(y, RATE, gaits)
        for s in seg.strides:
            assert m[s.start : s.end + 1].all() == (s.gait in gaits)
            assert (not m[s.start : s.end + 1].any()) == (s.gait not in gaits)
        for k in range(4):  # every footfall wholly inside the mask or wholly outside it
            for iv in stance_intervals(y[:, k]):
                assert m[iv.start : iv.stop].all() or not m[iv.start : iv.stop].any()
    t = gait_mask(y, RATE, FAMILIES["transverse"])
    r = gait_mask(y, RATE, FAMILIES["rotary"])
    assert not (t & r).any()
    # counted by hand from GAITS[1:-1]: TranR (2nd), TranL (6th), TranR (8th)
    assert Counter(s.gait for s in seg.strides if t[s.start]) == {"TranR": 2, "TranL": 1}


def test_scoring_a_masked_block_counts_only_the_held_out_family() -> None:
    y = _run(GAITS)
    r = gait_mask(y, RATE, FAMILIES["rotary"])
    seg = segment_stance(y, rate_hz=RATE)
    n_rot = sum(s.gait in FAMILIES["rotary"] for s in seg.strides)
    wrong = y.copy()
    for s in seg.strides:  # every transverse stride predicted as all swing: not scored in the rotary fold
        if s.gait in FAMILIES["transverse"]:
            wrong[s.start : s.end + 1] = 0
    ev = evaluate_stance(masked_stance(y, r), masked_stance(wrong, r), rate_hz=RATE)
    assert ev.footfalls_tested == 4 * n_rot and ev.iou_mean == 1.0
    # a rotary stride predicted as swing is scored (and missed)
    rot = next(s for s in seg.strides if s.gait in FAMILIES["rotary"])
    bad = y.copy()
    bad[rot.start : rot.end + 1] = 0
    ev = evaluate_stance(masked_stance(y, r), masked_stance(bad, r), rate_hz=RATE)
    assert ev.iou_mean == pytest.approx((n_rot - 1) / n_rot)
    with pytest.raises(ValueError, match="does not fit"):
        masked_stance(y, r[:-1])


def _ind1(data_dir: Path):
    from sledmj.data import load_recording

    return load_recording(data_dir / "Individual_1_GX010290_120_Hz.csv")


def test_gait_folds_of_individual_1_splice_only_the_training_family(data_dir: Path) -> None:
    pytest.importorskip("torch")  # fold_data builds its training configuration (sledmj.imu.train)
    from sledmj.imu.gaitfolds import fold_data

    rec = _ind1(data_dir)
    for fold, (train_family, score_family) in (("T-R", ("transverse", "rotary")), ("R-T", ("rotary", "transverse"))):
        spliced, canon, score_mask, counts = fold_data(rec, fold)
        assert canon.n_samples == 4586 and counts["block"] == [0, 4586]  # the training block only
        train_mask = gait_mask(canon.stance, canon.rate_hz, FAMILIES[train_family])
        assert not (train_mask & score_mask).any()
        assert spliced.n_samples == train_mask.sum() == counts["train_samples"]
        np.testing.assert_array_equal(spliced.stance, canon.stance[train_mask])
        np.testing.assert_array_equal(spliced.gyro_dps, canon.gyro_dps[train_mask])
        assert spliced.measured_rate_hz == pytest.approx(canon.measured_rate_hz, rel=1e-6)
        gaits = Counter(s.gait for s in segment_stance(spliced.stance, rate_hz=spliced.rate_hz).strides)
        assert set(gaits) <= FAMILIES[train_family]
        scored = Counter(s.gait for s in segment_stance(canon.stance, rate_hz=canon.rate_hz).strides
                         if score_mask[s.start])
        assert set(scored) == FAMILIES[score_family]
    # docs/imu-experiments.md 9.2: RotL 59, TranR 31, RotR 8, TranL 4 in this block
    assert fold_data(rec, "T-R")[3]["score_samples"] + fold_data(rec, "R-T")[3]["score_samples"] <= 4586


def test_a_short_gait_fold_trains_and_scores_end_to_end(data_dir: Path) -> None:
    pytest.importorskip("torch")
    from sledmj.imu.gaitfolds import run_gait_fold
    from sledmj.imu.model import ModelConfig
    from sledmj.imu.train import TrainConfig

    row = run_gait_fold(_ind1(data_dir), "T-R", TrainConfig(members=1, steps=3, seed=7, gait_balance=True),
                        ModelConfig())
    assert row["steps_done"] == 3 and row["gait_balance"] and row["score_family"] == "rotary"
    for key in ("plain", "mirror_tta"):
        assert row[key]["footfalls"] > 200 and 0.0 <= row[key]["iou_mean"] <= 1.0
    with pytest.raises(ValueError, match="unknown gait fold"):
        run_gait_fold(_ind1(data_dir), "X", TrainConfig(steps=1), ModelConfig())
    from sledmj.data import load_recording

    ind2 = load_recording(data_dir / "Individual_2_GX010293_125_Hz.csv")  # 2 rotary strides in its training block
    with pytest.raises(ValueError, match="only 95 samples of rotary strides"):
        run_gait_fold(ind2, "R-T", TrainConfig(steps=1), ModelConfig())
