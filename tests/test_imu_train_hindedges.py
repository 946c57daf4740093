"""Hind-edge weighting of the training loss (``TrainConfig.hind_edge_weight``, ``docs/imu-experiments.md`` 16).

The mask is numpy only and always tested; the loss and training tests need torch and skip visibly
without it (CI has none), the training ones also without the published recordings.
"""

from __future__ import annotations

import numpy as np
import pytest

from sledmj.imu.hindedges import HIND, hind_edge_mask
from sledmj.model.legs import LIMBS

from imu_tiny import KW, head_of_individual_1, stance

def test_mask_marks_radius_samples_each_side_of_every_hind_edge_and_no_fore_sample() -> None:
    y = stance(40, {"LH": [(10, 20)], "RH": [(15, 25), (38, 40)], "LF": [(5, 12)], "RF": [(0, 8)]})
    m = hind_edge_mask(y, 2)
    assert m.dtype == np.float32 and m.shape == y.shape
    lh, rh = LIMBS.index("LH"), LIMBS.index("RH")
    assert set(HIND) == {lh, rh}
    assert np.flatnonzero(m[:, lh]).tolist() == [8, 9, 10, 11, 18, 19, 20, 21]
    # RH: touchdown at 15, liftoff at 25, touchdown at 38 (its stance runs to the end: no liftoff edge there)
    assert np.flatnonzero(m[:, rh]).tolist() == [13, 14, 15, 16, 23, 24, 25, 26, 36, 37, 38, 39]
    fore = [LIMBS.index("LF"), LIMBS.index("RF")]
    assert not m[:, fore].any()  # fore edges (and RF's stance from sample 0) mark nothing
    assert np.flatnonzero(hind_edge_mask(y, 1)[:, lh]).tolist() == [9, 10, 19, 20]


def test_mask_clips_at_the_ends_and_rejects_bad_input() -> None:
    y = stance(6, {"LH": [(1, 5)]})
    assert np.flatnonzero(hind_edge_mask(y, 3)[:, LIMBS.index("LH")]).tolist() == [0, 1, 2, 3, 4, 5]
    with pytest.raises(ValueError, match="radius"):
        hind_edge_mask(y, 0)
    with pytest.raises(ValueError, match="shape"):
        hind_edge_mask(y[:, :3], 2)


def test_config_validation() -> None:
    pytest.importorskip("torch")
    from sledmj.imu.train import TrainConfig

    assert TrainConfig().hind_edge_weight == 0.0  # off in the recipe (committed models unchanged)
    for bad in ({"hind_edge_weight": -1.0}, {"hind_edge_radius": 0}, {"hind_edge_weight": 1.0, "stretch": 0.1}):
        with pytest.raises(ValueError, match="hind_edge"):
            TrainConfig(**bad)


def test_weighted_loss_is_the_recipe_loss_plus_the_marked_cross_entropy() -> None:
    torch = pytest.importorskip("torch")
    from sledmj.imu.hindedges import edge_weighted_ce
    from sledmj.imu.train import _loss

    def edge_weighted_loss(logits, y, pw, dice, mask, weight):  # the training loop's composition
        return _loss(logits, y, pw, dice, ce=edge_weighted_ce(logits, y, pw, mask, weight))

    g = torch.Generator().manual_seed(0)
    logits = torch.randn(3, 50, 4, generator=g, dtype=torch.float64)
    y = (torch.rand(3, 50, 4, generator=g) > 0.7).double()
    pw = torch.tensor([3.0, 2.5, 2.8, 3.2], dtype=torch.float64)
    mask = torch.from_numpy(np.stack([hind_edge_mask(y[k].numpy(), 2) for k in range(3)])).double()
    assert mask.sum() > 0
    for dice in (0.0, 1.0):
        assert torch.allclose(edge_weighted_loss(logits, y, pw, dice, mask, 0.0), _loss(logits, y, pw, dice), atol=1e-12)
    # independent: the per-sample weighted mean written out by hand
    p = torch.sigmoid(logits)
    bce = -(pw * y * torch.log(p) + (1 - y) * torch.log(1 - p))
    want = ((1 + 4.0 * mask) * bce).mean()
    assert torch.allclose(edge_weighted_loss(logits, y, pw, 0.0, mask, 4.0), want, atol=1e-10)


@pytest.fixture(scope="module")
def head(data_dir):
    pytest.importorskip("torch")
    return head_of_individual_1(data_dir)


def test_on_changes_the_weights_but_no_random_draw(head) -> None:
    import torch

    from sledmj.imu.model import ModelConfig
    from sledmj.imu.train import TrainConfig, _sources, train

    tiny = ModelConfig(conv_channels=8, hidden=16, layers=1)
    on = TrainConfig(**KW, hind_edge_weight=4.0)
    src = _sources([head], on, lambda r: 60)
    assert len(src) == 2 and all(np.array_equal(s.edge, hind_edge_mask(s.y, 2)) for s in src)
    assert all(s.edge is None for s in _sources([head], TrainConfig(**KW), lambda r: 60))
    a = train([head], TrainConfig(**KW), tiny)
    b = train([head], on, tiny)
    sa, sb = a.model.nets[0].state_dict(), b.model.nets[0].state_dict()
    assert not all(torch.equal(sa[k], sb[k]) for k in sa)
    assert b.model.settings["train"]["hind_edge_weight"] == 4.0
    # one step from the same seed: the same windows, so the weighted loss is at least the plain one
    one = dict(KW, steps=1)
    la = train([head], TrainConfig(**one), tiny).loss_history[0][0]
    lb = train([head], TrainConfig(**one, hind_edge_weight=4.0), tiny).loss_history[0][0]
    assert lb > la


def test_fold_flags_reach_the_config() -> None:
    pytest.importorskip("torch")
    import argparse

    from sledmj.imu.folds import add_fold_arguments, fold_configs

    p = argparse.ArgumentParser()
    add_fold_arguments(p, seed=0)
    config, _ = fold_configs(p.parse_args(["--hind-edge-weight", "4", "--hind-edge-radius", "3"]))
    assert (config.hind_edge_weight, config.hind_edge_radius) == (4.0, 3)
    assert fold_configs(p.parse_args([]))[0].hind_edge_weight == 0.0
