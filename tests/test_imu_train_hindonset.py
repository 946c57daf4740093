"""Soft-onset hind-gap loss (``TrainConfig.hind_gap_weight``, ``docs/imu-experiments.md`` 17).

The pairing is numpy only and always tested; the loss and training tests need torch and skip visibly
without it (CI has none), the training ones also without the published recordings.
"""

from __future__ import annotations

import numpy as np
import pytest

from sledmj.imu.hindonset import LH, RH, hind_pairs
from sledmj.model.legs import LIMBS

from imu_tiny import KW, head_of_individual_1, stance


def stance_f(n, runs):
    return stance(n, runs, dtype=np.float32)

def test_pairs_are_mutual_nearest_hind_touchdowns_inside_the_margins() -> None:
    # two strides: LH 10 / RH 16 and RH 50 / LH 55; a lone LH touchdown at 90 (its RH is 30 samples off);
    # the fore limbs' touchdowns never pair
    y = stance_f(130, {"LH": [(10, 20), (55, 65), (90, 100)], "RH": [(16, 26), (50, 60), (120, 125)],
                      "LF": [(30, 40)], "RF": [(12, 20)]})
    assert hind_pairs(y[None], radius=6).tolist() == [[0, 10, 16], [0, 55, 50]]
    # a touchdown closer than radius + 1 to the start or radius to the end is not used
    assert hind_pairs(y[None, 5:], radius=6).tolist() == [[0, 50, 45]]
    assert hind_pairs(y[None, :60], radius=6).tolist() == [[0, 10, 16]]
    # a stance from the window's first sample has no touchdown there
    assert hind_pairs(stance_f(40, {"LH": [(0, 10)], "RH": [(5, 12)]})[None], radius=2).shape == (0, 3)
    # two windows
    assert hind_pairs(np.stack([y, y[::-1].copy()]), radius=6)[:, 0].tolist().count(0) == 2
    # RH 16 is nearest to LH 10; LH 12 would also claim it, only the mutual pair stays
    y2 = stance_f(60, {"LH": [(10, 11), (13, 20)], "RH": [(16, 25)]})
    assert hind_pairs(y2[None], radius=3).tolist() == [[0, 13, 16]]


def test_pairs_reject_bad_input() -> None:
    with pytest.raises(ValueError, match="shape"):
        hind_pairs(np.zeros((10, 4)), 3)
    with pytest.raises(ValueError, match="radius"):
        hind_pairs(np.zeros((1, 10, 4)), 0)
    with pytest.raises(ValueError, match="max_gap"):
        hind_pairs(np.zeros((1, 10, 4)), 2, max_gap=1.5)


def test_soft_onset_of_a_step_is_its_offset_and_falls_do_not_count() -> None:
    torch = pytest.importorskip("torch")
    from sledmj.imu.hindonset import soft_onset_offsets

    prob = torch.zeros(1, 40, 4, dtype=torch.float64)
    prob[0, 13:25, LH] = 1.0  # labelled touchdown at 10: predicted 3 samples late
    prob[0, 20:24, RH] = 1.0  # labelled at 22: predicted 2 early; its fall at 24 lies inside the search window
    w = torch.tensor([0])
    assert float(soft_onset_offsets(prob, w, torch.tensor([10]), LH, 4)) == pytest.approx(3.0 / (1 + 1e-3))
    assert float(soft_onset_offsets(prob, w, torch.tensor([22]), RH, 4)) == pytest.approx(-2.0 / (1 + 1e-3))
    # a half-height ramp over two samples: the centroid of the rises, by hand
    prob[0, :, LH] = 0.0
    prob[0, 11, LH], prob[0, 12:, LH] = 0.25, 1.0  # rises 0.25 at +1 and 0.75 at +2
    assert float(soft_onset_offsets(prob, w, torch.tensor([10]), LH, 4)) == pytest.approx((0.25 + 1.5) / (1 + 1e-3))
    # no rise: no pull
    assert float(soft_onset_offsets(torch.zeros(1, 40, 4), w, torch.tensor([10]), LH, 4)) == 0.0


def test_gap_loss_charges_the_spacing_only_and_its_gradient_opens_a_collapsed_pair() -> None:
    torch = pytest.importorskip("torch")
    from sledmj.imu.hindonset import hind_gap_loss

    y = stance_f(60, {"LH": [(20, 32)], "RH": [(26, 38)]})[None]  # label gap 6 samples

    def logits(lh: int, rh: int) -> torch.Tensor:
        z = torch.full((1, 60, 4), -30.0, dtype=torch.float64)
        z[0, lh : lh + 12, LH] = 30.0
        z[0, rh : rh + 12, RH] = 30.0
        return z

    assert float(hind_gap_loss(logits(20, 26), y, 6)) == pytest.approx(0.0, abs=1e-6)
    assert float(hind_gap_loss(logits(23, 29), y, 6)) == pytest.approx(0.0, abs=1e-6)  # both 3 late: no charge
    # collapsed by 3 samples (smooth L1, beta 1: |e| - 0.5) and reversed (gap -6: LH's onset at +6, RH's at -6,
    # error -12); the offsets carry the factor 1 / (1 + EPS) of a unit rise
    assert float(hind_gap_loss(logits(22, 25), y, 6)) == pytest.approx(3.0 / (1 + 1e-3) - 0.5)
    assert float(hind_gap_loss(logits(26, 20), y, 6)) == pytest.approx(12.0 / (1 + 1e-3) - 0.5)
    # no pair: zero, with a gradient graph
    z = logits(20, 26).requires_grad_(True)
    none = hind_gap_loss(z, np.zeros_like(y), 6)
    none.backward()
    assert float(none.detach()) == 0.0 and float(z.grad.abs().sum()) == 0.0
    # soft logits of a collapsed pair: descending the loss moves LH's rise earlier and RH's later
    t = torch.arange(60, dtype=torch.float64)
    z = torch.full((1, 60, 4), -5.0, dtype=torch.float64)
    z[0, :, LH] = 2.0 * (t - 22.0)
    z[0, :, RH] = 2.0 * (t - 24.0)
    z.requires_grad_(True)
    loss = hind_gap_loss(z, y, 6)
    loss.backward()
    assert float(loss.detach()) > 1.0
    g = z.grad[0]
    assert float(g[18:23, LH].sum()) < 0 and float(g[23:29, RH].sum()) > 0  # raise LH before 22, lower RH near 24
    assert float(g[:, [LIMBS.index("LF"), LIMBS.index("RF")]].abs().sum()) == 0.0


def test_config_validation() -> None:
    pytest.importorskip("torch")
    from sledmj.imu.train import TrainConfig

    assert TrainConfig().hind_gap_weight == 0.0  # off in the recipe (committed models unchanged)
    for bad in ({"hind_gap_weight": -1.0}, {"hind_gap_radius": 0}, {"hind_gap_radius": 2.5}):
        with pytest.raises(ValueError, match="hind_gap"):
            TrainConfig(**bad)


@pytest.fixture(scope="module")
def head(data_dir):
    pytest.importorskip("torch")
    return head_of_individual_1(data_dir)


def test_on_changes_the_weights_and_adds_to_the_loss(head) -> None:
    import torch

    from sledmj.imu.model import ModelConfig
    from sledmj.imu.train import TrainConfig, train

    tiny = ModelConfig(conv_channels=8, hidden=16, layers=1)
    a = train([head], TrainConfig(**KW), tiny)
    b = train([head], TrainConfig(**KW, hind_gap_weight=0.1), tiny)
    sa, sb = a.model.nets[0].state_dict(), b.model.nets[0].state_dict()
    assert not all(torch.equal(sa[k], sb[k]) for k in sa)
    assert b.model.settings["train"]["hind_gap_weight"] == 0.1
    # one step from the same seed: the same windows and initial weights, so the loss is the plain one plus a term >= 0
    one = dict(KW, steps=1, window_s=1.0, batch=8)
    la = train([head], TrainConfig(**one), tiny).loss_history[0][0]
    lb = train([head], TrainConfig(**one, hind_gap_weight=1.0), tiny).loss_history[0][0]
    assert lb > la


def test_fold_flags_reach_the_config() -> None:
    pytest.importorskip("torch")
    import argparse

    from sledmj.imu.folds import add_fold_arguments, fold_configs

    p = argparse.ArgumentParser()
    add_fold_arguments(p, seed=0)
    config, _ = fold_configs(p.parse_args(["--hind-gap-weight", "0.1", "--hind-gap-radius", "5"]))
    assert (config.hind_gap_weight, config.hind_gap_radius) == (0.1, 5)
    assert fold_configs(p.parse_args([]))[0].hind_gap_weight == 0.0
