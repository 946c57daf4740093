"""The hind-gap re-spacing (sledmj.imu.hindgap) on synthetic strides: a planted collapse undone, a right prediction left alone."""

import numpy as np
import pytest

from sledmj.imu import hindgap as hg
from sledmj.imu.labels import runs

RATE = 100.0  # 10 ms a sample
STRIDE = 40
ORDERS = {"TranR": ("LH", "RH", "LF", "RF"), "RotL": ("RH", "LH", "LF", "RF")}
COL = {"LH": hg.LH, "LF": hg.LF, "RF": hg.RF, "RH": hg.RH}


def make(gaits, *, hind=(4, 9), dur=8):
    """Stance of consecutive strides: hind touchdowns at ``hind`` (samples into the stride), fore pair at 22/26."""
    n = STRIDE * len(gaits) + 10
    y = np.zeros((n, 4), dtype=np.int8)
    for k, g in enumerate(gaits):
        s = 5 + k * STRIDE
        h1, h2, f1, f2 = ORDERS[g]
        for foot, t0, d in ((h1, hind[0], dur), (h2, hind[1], dur), (f1, 22, 7), (f2, 26, 7)):
            y[s + t0 : s + t0 + d, COL[foot]] = 1
    return y


GAITS = ["TranR", "RotL"] * 8
N_STRIDES = len(GAITS) - 2  # the first and last strides are cut by the flights
INNER = slice(5 + STRIDE, 5 + STRIDE * (len(GAITS) - 1))  # the segmented strides' samples


def test_the_training_gap_is_the_mean_of_the_labelled_strides():
    gap = hg.training_gap([(make(GAITS), RATE, "a.csv")])
    assert gap.gap_ms == pytest.approx(50.0) and gap.sd_ms == pytest.approx(0.0) and gap.strides == N_STRIDES
    two = hg.training_gap([(make(GAITS), RATE, "a.csv"), (make(GAITS, hind=(4, 7)), 2 * RATE, "b.csv")])
    assert two.gap_ms == pytest.approx((50.0 + 15.0) / 2) and [p[1] for p in two.parts] == [N_STRIDES, N_STRIDES]
    ties = make(GAITS, hind=(4, 4))
    assert hg.stride_gaps_ms(ties, RATE).size == 0
    with pytest.raises(ValueError, match="t.csv: no labelled stride with two distinct hind touchdowns"):
        hg.training_gap([(ties, RATE, "t.csv")])


@pytest.mark.parametrize("planted", [(5, 8), (6, 8), (6, 7)])
def test_a_planted_collapse_is_undone(planted):
    """Gap 3, 2 or 1 samples where the truth is 5: each footfall moved whole back to its true place
    (the earlier one gets the odd sample)."""
    y = make(GAITS)
    prob = 0.1 + 0.8 * make(GAITS, hind=planted).astype(float)
    out, c = hg.respace(prob, RATE, 50.0)
    assert c["respaced"] == c["decided"] == c["strides"] == N_STRIDES and c["hind_ties"] == 0
    assert np.array_equal(out[INNER] > 0.5, y[INNER].astype(bool))
    assert np.array_equal(out[: INNER.start], prob[: INNER.start])  # an unsegmented stride is left as it is
    assert np.array_equal(out[:, [hg.LF, hg.RF]], prob[:, [hg.LF, hg.RF]])  # fore channels never change
    assert c["gap_before_ms"] == pytest.approx(10.0 * (planted[1] - planted[0])) and c["gap_after_ms"] == pytest.approx(50.0)
    # durations kept: every hind footfall is still 8 samples long
    for k in hg.HIND:
        assert {b - a for a, b in runs(out[:, k] > 0.5)} == {8}


def test_the_odd_sample_goes_to_the_earlier_footfall():
    prob = 0.1 + 0.8 * make(GAITS, hind=(6, 8)).astype(float)  # d = 3: earlier 2 earlier, later 1 later
    out, _ = hg.respace(prob, RATE, 50.0)
    s = 5 + STRIDE  # the first segmented stride is RotL: RH first
    assert np.flatnonzero(out[s : s + STRIDE, hg.RH] > 0.5)[0] == 4
    assert np.flatnonzero(out[s : s + STRIDE, hg.LH] > 0.5)[0] == 9


def test_a_right_or_wider_prediction_and_a_tie_are_left_alone():
    for hind in ((4, 9), (3, 10)):
        prob = 0.1 + 0.8 * make(GAITS, hind=hind).astype(float)
        out, c = hg.respace(prob, RATE, 50.0)
        assert c["respaced"] == 0 and c["decided"] == N_STRIDES and np.array_equal(out, prob)
    prob = 0.1 + 0.8 * make(GAITS, hind=(6, 6)).astype(float)
    out, c = hg.respace(prob, RATE, 50.0)
    assert c["hind_ties"] == N_STRIDES and c["respaced"] == 0 and np.array_equal(out, prob)


def test_graded_probabilities_move_with_their_footfall():
    """A footfall's probability profile (ramps, not a box) is shifted whole, not re-thresholded."""
    y = make(GAITS, hind=(5, 8)).astype(float)
    ramp = np.convolve(np.ones(3) / 3, np.ones(1), mode="same")
    prob = np.apply_along_axis(lambda c: np.convolve(c, ramp, mode="same"), 0, 0.1 + 0.8 * y)
    out, c = hg.respace(prob, RATE, 50.0)
    assert c["respaced"] == N_STRIDES
    s = 5 + STRIDE
    first = hg.RH  # RotL: RH touches down first, moved one sample earlier
    assert np.allclose(out[s + 1 : s + 20, first], prob[s + 2 : s + 21, first])
    assert np.allclose(out[s + 1 : s + 20, hg.LH], prob[s : s + 19, hg.LH])


def test_bad_input_is_refused_in_one_line():
    with pytest.raises(ValueError, match=r"shape \(n, 4\)"):
        hg.respace(np.zeros((10, 3)), RATE, 50.0)
    with pytest.raises(ValueError, match="gap_ms must be a positive"):
        hg.respace(np.zeros((10, 4)), RATE, float("nan"))
    out, c = hg.respace(np.zeros((10, 4)), RATE, 50.0)  # nothing to segment: nothing changed
    assert c["strides"] == 0 and not out.any()


def test_score_reports_the_hind_gap_and_its_touchdown_errors():
    y = make(GAITS)
    inferred = make(GAITS, hind=(5, 8))
    sc = hg.score(y, inferred, rate_hz=RATE, start=0, stop=y.shape[0])
    assert sc["hind_gap"]["video_mean_ms"] == pytest.approx(50.0) and sc["hind_gap"]["inferred_mean_ms"] == pytest.approx(30.0)
    assert sc["hind_first_td_error_ms"]["mean"] == pytest.approx(10.0)
    assert sc["hind_second_td_error_ms"]["mean"] == pytest.approx(-10.0)
    assert sc["iou_hind"] < 1.0 and sc["iou_per_limb"]["LF"] == pytest.approx(1.0)
    fixed, _ = hg.respace(inferred.astype(float), RATE, 50.0)
    again = hg.score(y, (fixed > 0.5).astype(np.int8), rate_hz=RATE, start=INNER.start, stop=INNER.stop)
    assert again["iou_hind"] == pytest.approx(1.0) and again["hind_gap"]["inferred_mean_ms"] == pytest.approx(50.0)


def test_hind_lags_are_the_stride_lags_hind_part():
    from sledmj.imu.lags import stride_lags

    rng = np.random.default_rng(3)
    y = make(GAITS)
    inferred = y.copy()
    for k in range(1, len(GAITS) - 1):  # each stride's hind pair at a random spacing
        s = 5 + k * STRIDE
        inferred[s : s + STRIDE, [hg.LH, hg.RH]] = 0
        a, b = sorted(rng.choice(np.arange(2, 12), size=2, replace=False))
        first, second = (hg.LH, hg.RH) if GAITS[k] == "TranR" else (hg.RH, hg.LH)
        inferred[s + a : s + a + 8, first] = 1
        inferred[s + b : s + b + 8, second] = 1
    mine = hg.hind_lags(y, inferred, rate_hz=RATE, start=0, stop=y.shape[0])
    ref = stride_lags(y, inferred, rate_hz=RATE, start=0, stop=y.shape[0])
    assert mine["strides"] == ref["strides"] > 10
    for key in ("hind_gap", "hind_first_td_error_ms", "hind_second_td_error_ms"):
        assert mine[key].keys() <= ref[key].keys()
        for k2, v in mine[key].items():
            assert v == pytest.approx(ref[key][k2], nan_ok=True)


def test_the_cli_refuses_a_missing_model_in_one_line(tmp_path, capsys):
    rc = hg.main(["Individual_1_GX010290_120_Hz.csv", "--model", str(tmp_path / "none.pt")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and len(err) == 1 and "no such model file" in err[0] and "Traceback" not in err[0]


def test_the_cli_without_pytorch_says_so_in_one_line(tmp_path, capsys, monkeypatch):
    import sys

    model = tmp_path / "m.pt"
    model.write_bytes(b"not read")
    monkeypatch.setitem(sys.modules, "torch", None)
    monkeypatch.delitem(sys.modules, "sledmj.imu.model", raising=False)
    rc = hg.main(["Individual_1_GX010290_120_Hz.csv", "--model", str(model)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and len(err) == 1 and "needs PyTorch" in err[0] and "Traceback" not in err[0]


def test_short_folds_score_the_re_spacing_from_their_training_labels(data_dir, tmp_path):
    pytest.importorskip("torch")
    from sledmj.data import load_recording
    from sledmj.imu.folds import run_fold
    from sledmj.imu.gaitfolds import run_gait_fold
    from sledmj.imu.model import ModelConfig
    from sledmj.imu.train import TrainConfig

    rec = load_recording(data_dir / "Individual_1_GX010290_120_Hz.csv")
    cfg = TrainConfig(members=1, steps=3, seed=5)
    row = run_gait_fold(rec, "T-R", cfg, ModelConfig(), hind_decoder="gap", out=tmp_path)
    g = row["hind_gap"]
    assert g["target"]["strides"] > 25 and 35.0 < g["target"]["gap_ms"] < 65.0  # transverse strides only
    assert g["plain"]["iou_mean"] == pytest.approx(row["plain"]["iou_mean"]) and g["plain"]["footfalls"] > 200
    t = run_fold(rec, "A", cfg, ModelConfig(), tmp_path, hind_decoder="gap")["hind_gap"]
    assert t["target"]["strides"] > 40 and t["plain"]["footfalls"] > 100
    # the CLI's scoring path on the same fold network and its own held-out part (the committed models are not read)
    from sledmj.imu.folds import training_block_only
    from sledmj.imu.model import StanceModel

    inner = training_block_only(rec, TrainConfig())
    (row,) = hg.evaluate_respaced(StanceModel.load(tmp_path / "individual_1_fold_A.pt"), [inner])
    assert row["block_kind"] == "held-out block" and row["hind_gap_target"]["gap_ms"] == pytest.approx(t["target"]["gap_ms"])
    assert row["plain"]["iou_mean"] == pytest.approx(t["plain"]["iou_mean"]) and row["iou_mean"] == pytest.approx(t["respaced"]["iou_mean"])
