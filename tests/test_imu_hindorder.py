"""Hind limbs by order of touchdown (``ModelConfig(hind_order=True)``, ``docs/imu-experiments.md`` 18).

Targets and decoder are numpy only and always tested; the network and training tests need torch
and skip visibly without it (CI has none), the training ones also without the published recordings.
"""

from __future__ import annotations

import numpy as np
import pytest

from sledmj.imu.frame import mirror_stance
from sledmj.imu.hindorder import FIRST, SECOND, decode, order_targets, pairs_of_runs
from sledmj.model.legs import LIMBS

from imu_tiny import KW, head_of_individual_1, stance, tiny_model_config

LH, LF, RF, RH = (LIMBS.index(k) for k in ("LH", "LF", "RF", "RH"))


def test_targets_are_the_first_and_second_hind_foot_of_each_pair_whatever_the_lead() -> None:
    # stride 1: LH 10 then RH 16; stride 2: RH 50 then LH 55; a lone LH at 90; a tied pair at 120
    y = stance(160, {"LH": [(10, 20), (55, 65), (90, 100), (120, 128)], "RH": [(16, 26), (50, 60), (120, 127)],
                     "LF": [(30, 40)], "RF": [(32, 42)]})
    t, m = order_targets(y)
    first = stance(160, {"LH": [(10, 20), (50, 60)]})[:, LH]
    second = stance(160, {"LH": [(16, 26), (55, 65)]})[:, LH]
    assert t[:, 0].tolist() == first.tolist() and t[:, 1].tolist() == second.tolist()
    # masked: the lone footfall (which of the two it is, is unknown) and the tied pair; nowhere else
    masked = np.flatnonzero(m[:, 0] == 0)
    assert masked.tolist() == list(range(90, 100)) + list(range(120, 128))
    assert np.array_equal(m[:, 0], m[:, 1])
    # mirroring swaps left and right and leaves both targets and the mask as they are
    tm, mm = order_targets(mirror_stance(y))
    assert np.array_equal(t, tm) and np.array_equal(m, mm)


def test_targets_reject_a_wrong_shape() -> None:
    with pytest.raises(ValueError, match="shape"):
        order_targets(np.zeros((10, 3)))


def _six(y: np.ndarray, ident: np.ndarray | None = None) -> np.ndarray:
    """Six clean outputs of labels ``y``: the four limbs (or ``ident`` for them) and the two order targets."""
    t, _ = order_targets(y)
    return np.column_stack([y if ident is None else ident, t]).astype(float)


def test_decoder_takes_timing_from_the_order_channels_and_identity_from_the_limb_channels() -> None:
    y = stance(160, {"LH": [(10, 20), (55, 65)], "RH": [(16, 26), (50, 60)], "LF": [(30, 40)], "RF": [(32, 42)]})
    # identity channels smeared over both hind footfalls, but leaning the right way in each stride
    ident = y.astype(float).copy()
    hind = np.maximum(y[:, LH], y[:, RH]).astype(float)
    ident[:, LH] = 0.45 * hind + 0.1 * y[:, LH]
    ident[:, RH] = 0.45 * hind + 0.1 * y[:, RH]
    out = decode(_six(y, ident))
    assert np.array_equal(out[:, [LH, RH]] > 0.5, y[:, [LH, RH]] > 0.5)
    # the fore limbs' outputs are never changed
    assert np.array_equal(out[:, [LF, RF]], ident[:, [LF, RF]])
    # leaning the wrong way in the second stride swaps that stride only
    ident2 = ident.copy()
    ident2[45:, [LH, RH]] = ident[45:, [RH, LH]]
    out2 = decode(_six(y, ident2))
    assert np.array_equal(out2[:45, [LH, RH]] > 0.5, y[:45, [LH, RH]] > 0.5)
    assert np.array_equal(out2[45:, [LH, RH]] > 0.5, y[45:, [RH, LH]] > 0.5)


def test_decoder_without_pairs_returns_the_limb_channels() -> None:
    p = np.random.default_rng(0).uniform(0, 0.4, size=(50, 6))
    assert np.array_equal(decode(p), p[:, :4])
    with pytest.raises(ValueError, match=r"\(n, 6\)"):
        decode(p[:, :4])


def test_run_pairing_is_greedy_in_time_and_bounded_by_the_gap() -> None:
    first = [(10, 20), (50, 60), (100, 110)]
    second = [(15, 25), (52, 62), (140, 150)]
    assert pairs_of_runs(first, second, max_gap=18) == [((10, 20), (15, 25)), ((50, 60), (52, 62)), ((100, 110), None)]


def test_decoder_reproduces_the_video_from_its_own_targets(data_dir) -> None:
    from sledmj.data import load_recording

    for name in ("Individual_1_GX010290_120_Hz.csv", "Individual_2_GX010293_125_Hz.csv"):
        y = load_recording(data_dir / name).stance
        out = decode(_six(y)) > 0.5
        # every hind sample but those of unpaired footfalls (at most 0.5 %)
        assert (out[:, [LH, RH]] == (y[:, [LH, RH]] > 0.5)).mean() > 0.995


def test_network_gets_two_more_outputs_and_keeps_the_recipes_initial_weights() -> None:
    torch = pytest.importorskip("torch")
    from sledmj.imu.model import ModelConfig, StanceNet

    torch.manual_seed(3)
    base = StanceNet(ModelConfig(conv_channels=8, hidden=16, layers=1))
    after_base = torch.rand(3)
    torch.manual_seed(3)
    net = StanceNet(ModelConfig(conv_channels=8, hidden=16, layers=1, hind_order=True))
    after = torch.rand(3)
    assert net.n_outputs == 6 and base.n_outputs == 4
    for k, v in base.state_dict().items():
        assert torch.equal(v, net.state_dict()[k]), k
    assert torch.equal(after, after_base)  # dropout masks drawn later are the same too
    net.eval()
    assert net(torch.zeros(2, 30, 6)).shape == (2, 30, 6)
    with pytest.raises(ValueError, match="hind_head"):
        ModelConfig(hind_order=True, hind_head="local")


def test_tiny_hind_order_training_predicts_four_limbs_and_round_trips(data_dir, tmp_path) -> None:
    pytest.importorskip("torch")
    import dataclasses

    from sledmj.imu.model import StanceModel
    from sledmj.imu.predict import predict
    from sledmj.imu.train import TrainConfig, train

    head = head_of_individual_1(data_dir)
    mc = dataclasses.replace(tiny_model_config(), hind_order=True)
    model = train([head], TrainConfig(**KW), mc).model
    pred = predict(model, head)
    assert pred.probability.shape == (head.n_samples, 4)
    model.save(tmp_path / "m.pt")
    again = StanceModel.load(tmp_path / "m.pt")
    assert again.nets[0].n_outputs == 6
    assert np.array_equal(predict(again, head).stance, pred.stance)
    with pytest.raises(ValueError, match="stretch"):
        train([head], TrainConfig(**KW, stretch=0.1), mc)


def test_onset_identity_reads_the_earlier_limb_onset_where_the_sums_point_the_other_way() -> None:
    from sledmj.imu.hindorder import lh_first, soft_onset

    p = np.zeros((40, 6))
    p[10:30, LH] = 0.4  # LH rises first (sample 10), weakly
    p[13:20, RH] = 0.9  # RH rises at 13, strongly, over most of the first run
    first, second = (10, 20), (16, 26)
    assert soft_onset(p[:, LH], 4, 23) == 10.0 and soft_onset(p[:, RH], 4, 23) == 13.0
    assert lh_first(p, first, second, "onset") and not lh_first(p, first, second, "sum")
    # no rise of one channel in the window: the sum rule decides
    q = p.copy()
    q[:, RH] = 0.9
    assert lh_first(q, first, second, "onset") == lh_first(q, first, second, "sum")
    with pytest.raises(ValueError, match="identity"):
        decode(p, identity="nearest")


def test_cli_trains_a_hind_order_pair_mirrored_model_and_records_both_options(data_dir, tmp_path) -> None:
    pytest.importorskip("torch")
    import json

    from sledmj.cli.imu import main
    from sledmj.imu.model import StanceModel

    model = tmp_path / "order.pt"
    assert main(["train", "Individual_1_GX010290_120_Hz.csv", "--out", str(model), "--steps", "2", "--hidden", "8",
                 "--layers", "1", "--window-s", "0.5", "--batch", "4", "--threads", "1", "--members", "1", "--quiet",
                 "--hind-order", "--pair-mirror", "--data", str(data_dir)]) == 0
    record = json.loads(model.with_suffix(".json").read_text())
    assert record["model_config"]["hind_order"] is True and record["model_config"]["hind_identity"] == "onset"
    assert record["settings"]["train"]["pair_mirror"] is True
    assert StanceModel.load(model).nets[0].n_outputs == 6


def test_mirror_averaging_of_a_hind_order_model_averages_its_decoded_limbs(data_dir) -> None:
    pytest.importorskip("torch")
    import dataclasses

    from sledmj.imu.frame import mirror_features
    from sledmj.imu.predict import predict
    from sledmj.imu.train import TrainConfig, canonical_features, train

    head = head_of_individual_1(data_dir)
    model = train([head], TrainConfig(**KW), dataclasses.replace(tiny_model_config(), hind_order=True)).model
    plain, tta = predict(model, head), predict(model, head, mirror_tta=True)
    x = canonical_features(head, tta.alignment)
    mirrored = mirror_stance(model.predict_proba(mirror_features(x)))  # decoded, then its limbs swapped back
    assert tta.probability.shape == plain.probability.shape == (head.n_samples, 4)
    # the identity alignment of Individual 1 (no clock shift): the average is exact on every sample
    np.testing.assert_allclose(tta.probability, 0.5 * (plain.probability + mirrored), atol=1e-12)
