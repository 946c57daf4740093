"""Gait-balanced window sampling (``TrainConfig.gait_balance``): rare gaits drawn as often as common ones."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from sledmj.data import load_recording  # noqa: E402
from sledmj.data.strides import segment_stance  # noqa: E402
from sledmj.imu.frame import mirror_stance  # noqa: E402
from sledmj.imu.train import TrainConfig, _sources, gait_start_weights  # noqa: E402
from sledmj.imu.windows import Block  # noqa: E402

IND1 = "Individual_1_GX010290_120_Hz.csv"


def _centre_gait_shares(y: np.ndarray, block: Block, length: int, p: np.ndarray, rate_hz: float) -> dict[str, float]:
    """Probability mass of window centres per gait, counted independently of the weights' code."""
    seg = segment_stance(y[block.slice], rate_hz=rate_hz)
    gait = np.full(len(block), "none", dtype=object)
    for s in seg.strides:
        gait[s.start : s.end] = s.gait
    centres = gait[length // 2 : length // 2 + len(p)]
    out: Counter = Counter()
    for g, w in zip(centres, p):
        out[g] += w
    return dict(out)


@pytest.fixture(scope="module")
def ind1(data_dir: Path):
    return load_recording(data_dir / IND1)


def test_gaits_above_the_floor_get_equal_shares_and_rare_ones_are_capped(ind1) -> None:
    block = Block(0, 4586)
    y = ind1.stance.astype(np.float32)
    p = gait_start_weights(y, block, 120, ind1.rate_hz, floor=20)
    assert p.shape == (len(block) - 120 + 1,) and p.min() > 0 and abs(p.sum() - 1) < 1e-12
    counts = Counter(s.gait for s in segment_stance(y[block.slice], rate_hz=ind1.rate_hz).strides)
    shares = _centre_gait_shares(y, block, 120, p, ind1.rate_hz)
    plain = _centre_gait_shares(y, block, 120, np.full(len(p), 1 / len(p)), ind1.rate_hz)
    common = [g for g, n in counts.items() if n >= 20]
    rare = [g for g, n in counts.items() if n < 20]
    assert len(common) >= 2 and rare  # Individual 1's training block: RotL 59, TranR 31; RotR 8, TranL 4
    # equal stride weight: a common gait's share is its strides' share of samples, rescaled equally
    per_stride_sample = {g: shares[g] / plain[g] for g in counts}
    ref = per_stride_sample[common[0]] * counts[common[0]]
    for g in common:
        assert per_stride_sample[g] * counts[g] == pytest.approx(ref, rel=1e-9)
    for g in rare:  # capped at the floor: weight 1/20 per stride, not 1/n
        assert per_stride_sample[g] * 20 == pytest.approx(ref, rel=1e-9)
    # the transverse gaits are drawn more often than without balance
    assert shares["TranR"] > plain["TranR"] and shares["RotL"] < plain["RotL"]


def test_the_mirrored_copy_gets_the_mirrored_weights(ind1) -> None:
    rec = ind1
    config = TrainConfig(gait_balance=True, members=1)
    plain, mirrored = _sources([rec], config, lambda r: 120)
    np.testing.assert_allclose(mirrored.start_p, gait_start_weights(mirror_stance(plain.y), plain.block, 120, rec.rate_hz, 20))
    # mirroring maps every gait to its opposite lead, so the weights are the same numbers
    np.testing.assert_allclose(mirrored.start_p, plain.start_p)
    assert _sources([rec], TrainConfig(members=1), lambda r: 120)[0].start_p is None


def test_gait_balance_and_stretch_cannot_be_combined() -> None:
    with pytest.raises(ValueError, match="gait_balance and stretch"):
        TrainConfig(gait_balance=True, stretch=0.1)
