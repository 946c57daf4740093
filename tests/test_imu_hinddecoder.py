"""The structured hind decoder (sledmj.imu.hinddecoder) on synthetic strides with a planted family cue."""

import numpy as np
import pytest

from sledmj.imu import hinddecoder as hd

RATE = 100.0  # 10 ms a sample: the 100 ms window is 10 samples
STRIDE = 40
ORDERS = {"TranR": ("LH", "RH", "LF", "RF"), "TranL": ("RH", "LH", "RF", "LF"),
          "RotL": ("RH", "LH", "LF", "RF"), "RotR": ("LH", "RH", "RF", "LF")}
COL = {"LH": hd.LH, "LF": hd.LF, "RF": hd.RF, "RH": hd.RH}


def make(gaits, *, seed=0, cue=1.0, noise=0.2, overlap=False):
    """Stance and canonical features of consecutive strides: hind pair at 4/8 (8 samples each), fore pair at 22/26.

    Planted: gz over 10 samples after the first hind touchdown is +cue (rotary) or -cue (transverse) in the
    lead-normalised frame, so negated for an RF-first stride; gy carries the fore lead at the fore impacts.
    """
    rng = np.random.default_rng(seed)
    n = STRIDE * len(gaits) + 10
    y = np.zeros((n, 4), dtype=np.int8)
    x = noise * rng.standard_normal((n, 6)).astype(np.float32)
    for k, g in enumerate(gaits):
        s = 5 + k * STRIDE
        h1, h2, f1, f2 = ORDERS[g]
        fore_end = 22 if not overlap else 14
        for foot, t0, d in ((h1, 4, 8), (h2, 8, 8), (f1, fore_end, 7), (f2, fore_end + 4, 7)):
            y[s + t0 : s + t0 + d, COL[foot]] = 1
        fore_sign = 1.0 if f1 == "LF" else -1.0
        fam = 1.0 if g.startswith("Rot") else -1.0
        x[s + 4 : s + 14, 5] += cue * fam * fore_sign
        x[s + 22 : s + 30, 4] += fore_sign
    return x, y


def swap_hind(y, strides):
    out = y.copy()
    for k in strides:
        sl = slice(5 + k * STRIDE, 5 + (k + 1) * STRIDE)
        out[sl, hd.LH], out[sl, hd.RH] = y[sl, hd.RH], y[sl, hd.LH]
    return out


MIXED = ["TranR", "RotL", "RotR", "TranL"] * 8


def test_stride_table_reads_families_and_leads():
    _, y = make(["TranR", "RotL", "TranL", "RotR", "TranR"])
    rows = hd.stride_table(y, RATE)
    assert [r["gait"] for r in rows] == ["RotL", "TranL", "RotR"]  # the first and last strides are cut by the flights
    assert [r["rotary"] for r in rows] == [True, False, True]
    assert [r["fore_left"] for r in rows] == [True, False, False]
    assert hd.stride_table(np.zeros((50, 4), dtype=np.int8), RATE) == []


def test_classifier_on_two_families_needs_no_pair_mirror():
    x, y = make(MIXED, seed=1)
    clf = hd.fit_family(x, y, RATE)
    assert not clf.pair_mirrored
    xt, yt = make(MIXED, seed=2)
    rows = hd.stride_table(yt, RATE)
    f = np.array([hd.stride_features(xt, RATE, r["h1"], r["fore_left"]) for r in rows])
    assert np.array_equal(clf.p_rotary(f) > 0.5, np.array([r["rotary"] for r in rows]))
    back = hd.FamilyClassifier.from_json(clf.to_json())
    assert np.allclose(back.p_rotary(f), clf.p_rotary(f))


def test_one_family_split_gets_the_other_from_the_pair_mirror():
    x, y = make(["TranR", "TranL"] * 12, seed=3)
    clf = hd.fit_family(x, y, RATE)
    assert clf.pair_mirrored
    assert clf.counts["original_rotary"] == 0 and clf.counts["pair_mirrored_rotary"] > 10
    xt, yt = make(["RotL", "RotR"] * 6, seed=4)  # a family the split never ran
    rows = hd.stride_table(yt, RATE)
    f = np.array([hd.stride_features(xt, RATE, r["h1"], r["fore_left"]) for r in rows])
    assert (clf.p_rotary(f) > 0.5).all()


def test_one_family_with_overlapping_pairs_is_refused():
    x, y = make(["TranR", "TranL"] * 12, seed=3, overlap=True)  # pair mirror leaves overlapping strides alone
    with pytest.raises(ValueError, match="both families"):
        hd.fit_family(x, y, RATE, source="ovl.csv")


def test_decode_swaps_exactly_the_strides_the_classifier_disagrees_with():
    x, y = make(MIXED, seed=5)
    clf = hd.fit_family(*make(MIXED, seed=6), RATE)
    wrong = [3, 10, 17, 22]  # the network's hind lead reversed in these strides
    prob = 0.1 + 0.8 * swap_hind(y, wrong).astype(float)
    out, counts = hd.decode(prob, x, RATE, clf)
    assert counts["swapped"] == len(wrong)
    assert np.array_equal(out > 0.5, y.astype(bool))
    assert np.array_equal(out[:, [hd.LF, hd.RF]], prob[:, [hd.LF, hd.RF]])  # the fore limbs are never touched
    right, counts = hd.decode(0.1 + 0.8 * y.astype(float), x, RATE, clf)
    assert counts["swapped"] == 0 and counts["decided"] == counts["strides"] > 20
    assert np.array_equal(right, 0.1 + 0.8 * y.astype(float))


def test_no_features_without_a_full_window():
    x, _ = make(MIXED[:4])
    n = x.shape[0]
    assert hd.stride_features(x, RATE, n - 10, True) is not None  # exactly 100 ms left
    assert hd.stride_features(x, RATE, n - 9, True) is None
    f = hd.stride_features(x, RATE, 20, False)
    assert f.shape == (hd.N_FEATURES,) and np.allclose(f, -hd.stride_features(x, RATE, 20, True))


def test_decode_refuses_mismatched_rows():
    x, y = make(MIXED[:8])
    clf = hd.fit_family(*make(MIXED), RATE)
    with pytest.raises(ValueError, match="feature rows"):
        hd.decode(y.astype(float), x[:-1], RATE, clf)


def test_a_short_gait_fold_scores_the_decoder_and_reuses_its_network(data_dir, tmp_path):
    pytest.importorskip("torch")
    from sledmj.data import load_recording
    from sledmj.imu.gaitfolds import run_gait_fold
    from sledmj.imu.model import ModelConfig
    from sledmj.imu.train import TrainConfig

    rec = load_recording(data_dir / "Individual_1_GX010290_120_Hz.csv")
    cfg = TrainConfig(members=1, steps=3, seed=5)
    row = run_gait_fold(rec, "T-R", cfg, ModelConfig(), hind_decoder="family", out=tmp_path)
    dec = row["hind_decoder"]
    assert dec["pair_mirrored"] and dec["classifier"]["original_rotary"] == 0 and dec["classifier"]["pair_mirrored_rotary"] > 20
    assert dec["footfalls"] == row["plain"]["footfalls"] > 200
    again = run_gait_fold(rec, "T-R", cfg, ModelConfig(), hind_decoder="family", load=tmp_path)
    assert again["steps_done"] is None and again["plain"]["iou_mean"] == row["plain"]["iou_mean"]
    with pytest.raises(ValueError, match="no saved network of gait fold R-T"):
        run_gait_fold(rec, "R-T", cfg, ModelConfig(), load=tmp_path)


def test_two_training_splits_fit_together_each_at_its_own_rate():
    a = make(MIXED, seed=7)
    b = make(["TranR", "TranL"] * 6, seed=8)
    clf = hd.fit_family_parts([(*a, RATE), (*b, RATE)])
    one = hd.fit_family(*a, RATE)
    assert not clf.pair_mirrored
    assert clf.counts["original_transverse"] == one.counts["original_transverse"] + 10  # b's 12 strides less its two cut ends
    with pytest.raises(ValueError, match="label rows"):
        hd.fit_family_parts([(a[0][:-1], a[1], RATE)])


def test_the_cli_refuses_a_missing_model_in_one_line(tmp_path, capsys):
    rc = hd.main(["Individual_1_GX010290_120_Hz.csv", "--model", str(tmp_path / "none.pt")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and len(err) == 1 and "no such model file" in err[0] and "Traceback" not in err[0]


def test_a_short_time_fold_scores_the_decoder_and_refuses_a_network_of_another_seed(data_dir, tmp_path):
    pytest.importorskip("torch")
    from sledmj.data import load_recording
    from sledmj.imu.folds import run_fold
    from sledmj.imu.model import ModelConfig
    from sledmj.imu.train import TrainConfig

    rec = load_recording(data_dir / "Individual_1_GX010290_120_Hz.csv")
    row = run_fold(rec, "A", TrainConfig(members=1, steps=3, seed=5), ModelConfig(), tmp_path, hind_decoder="family")
    dec = row["hind_decoder"]
    assert not dec["pair_mirrored"] and dec["classifier"]["original_rotary"] > 10 and dec["classifier"]["original_transverse"] > 10
    assert dec["footfalls"] == row["plain"]["footfalls"] > 100
    again = run_fold(rec, "A", TrainConfig(members=1, steps=3, seed=5), ModelConfig(), load=tmp_path)
    assert again["plain"]["iou_mean"] == row["plain"]["iou_mean"] and again["steps_done"] is None
    with pytest.raises(ValueError, match="saved with seed 5"):
        run_fold(rec, "A", TrainConfig(members=1, steps=3, seed=6), ModelConfig(), load=tmp_path)


def test_the_cli_without_pytorch_says_so_in_one_line(tmp_path, capsys, monkeypatch):
    """A model file that exists, on a machine without PyTorch: one line naming the missing package."""
    import sys

    model = tmp_path / "m.pt"
    model.write_bytes(b"not read")
    monkeypatch.setitem(sys.modules, "torch", None)  # import torch raises ModuleNotFoundError(name="torch")
    monkeypatch.delitem(sys.modules, "sledmj.imu.model", raising=False)
    rc = hd.main(["Individual_1_GX010290_120_Hz.csv", "--model", str(model)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and len(err) == 1 and "needs PyTorch" in err[0] and "Traceback" not in err[0]
