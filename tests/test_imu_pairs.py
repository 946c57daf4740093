"""Pair-mirror augmentation (``sledmj.imu.pairs``) and the local hind head (``ModelConfig(hind_head="local")``)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from sledmj.data.gaits import TOUCHDOWN_ORDERS
from sledmj.data.strides import segment_stance
from sledmj.imu.pairs import FORE, HIND, LATERAL_ODD, pair_mirrored, ramped
from sledmj.model.legs import LIMBS

ORDER_OF = {g: o for o, g in TOUCHDOWN_ORDERS.items()}
RATE = 100.0
FAMILY = {"TranL": "T", "TranR": "T", "RotL": "R", "RotR": "R"}


def _stride(gait: str) -> np.ndarray:
    """50 samples: flight, the hind pair's contacts, a 2-sample gap, the fore pair's, flight (order of ``gait``)."""
    s = np.zeros((50, 4), dtype=np.int8)
    order = ORDER_OF[gait]
    hind = [limb for limb in order if limb.endswith("H")]
    fore = [limb for limb in order if limb.endswith("F")]
    for k, limb in enumerate(hind):
        s[8 + 3 * k : 16 + 3 * k, LIMBS.index(limb)] = 1
    for k, limb in enumerate(fore):
        s[21 + 3 * k : 29 + 3 * k, LIMBS.index(limb)] = 1
    return s


GAITS = ["TranR", "TranR", "RotL", "TranL", "RotR", "RotL", "TranR"]


def test_pair_mirror_turns_each_stride_into_the_other_family_with_the_hind_pair_kept() -> None:
    y = np.vstack([_stride(g) for g in GAITS] + [np.zeros((10, 4), dtype=np.int8)])
    rng = np.random.default_rng(1)
    x = rng.normal(size=(y.shape[0], 6)).astype(np.float32)
    xs, ys, n = pair_mirrored(x, y, RATE, ramp=0)
    before = segment_stance(y, rate_hz=RATE).strides
    after = segment_stance(ys, rate_hz=RATE).strides
    assert n == len(before) == len(after) == len(GAITS) - 2
    for a, b in zip(before, after):
        assert FAMILY[a.gait] != FAMILY[b.gait]
    assert (ys[:, list(HIND)] == y[:, list(HIND)]).all()  # the hind pair's labels untouched
    assert Counter(ys[:, list(FORE)].sum(axis=0)) == Counter(y[:, list(FORE)].sum(axis=0))
    even = [k for k in range(6) if k not in LATERAL_ODD]
    assert (xs[:, even] == x[:, even]).all()  # only the lateral-odd channels change
    flipped = (xs[:, list(LATERAL_ODD)] == -x[:, list(LATERAL_ODD)]).all(axis=1)
    fore_down = y[:, list(FORE)].any(axis=1)
    hind_down = y[:, list(HIND)].any(axis=1)
    inside = np.zeros(y.shape[0], bool)
    for s in before:
        inside[s.start : s.end + 1] = True
    assert flipped[fore_down & inside].all() and not flipped[hind_down].any()
    xs2, ys2, _ = pair_mirrored(xs, ys, RATE, ramp=0)  # an involution without the ramp
    assert (ys2 == y).all() and np.allclose(xs2, x)


def test_overlapping_pairs_are_left_alone_and_the_ramp_passes_through_zero() -> None:
    s = _stride("TranR")
    s[16:22, LIMBS.index("LF")] = 1  # a fore contact during the hind pair's
    y = np.vstack([_stride("RotL"), s, _stride("RotL"), _stride("RotL"), np.zeros((10, 4), dtype=np.int8)])
    x = np.ones((y.shape[0], 6), dtype=np.float32)
    _, ys, n = pair_mirrored(x, y, RATE)
    assert n == 1  # the third stride; the overlapped second is skipped (the first and last are not strides)
    assert (ys[50:100] == y[50:100]).all() and not (ys[100:150] == y[100:150]).all()
    r = ramped(np.array([1.0] * 5 + [-1.0] * 5), 2)
    assert r[0] == 1 and r[-1] == -1 and np.all(np.diff(r) <= 0) and np.isclose(r[4:6].sum(), 0.0)
    with pytest.raises(ValueError, match="label rows"):
        pair_mirrored(x[:-1], y, RATE)


def test_local_hind_head_reads_only_its_reach() -> None:
    torch = pytest.importorskip("torch")
    from sledmj.imu.model import LOCAL_REACH, ModelConfig, StanceNet

    with pytest.raises(ValueError, match="hind_head"):
        ModelConfig(hind_head="global")
    torch.manual_seed(0)
    net = StanceNet(ModelConfig(hind_head="local", hidden=8, conv_channels=8)).eval()
    x = torch.randn(1, 80, 6)
    x2 = x.clone()
    x2[:, 40 + LOCAL_REACH + 1 :] += 5.0  # change every sample beyond the reach of sample 40
    with torch.no_grad():
        a, b = net(x), net(x2)
    assert a.shape == (1, 80, 4)
    assert torch.allclose(a[0, 40, list(HIND)], b[0, 40, list(HIND)])  # the hind limbs see only +-LOCAL_REACH
    assert not torch.allclose(a[0, 40, list(FORE)], b[0, 40, list(FORE)])  # the fore limbs see the window
