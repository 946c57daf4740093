"""Oracle ceilings (sledmj.imu.ceiling) on synthetic predictions with planted errors of known kind and size."""

import numpy as np
import pytest

from sledmj.imu import ceiling as ce
from sledmj.imu.metrics import evaluate_stance

RATE = 100.0
STRIDE = 40
ORDERS = {"TranR": ("LH", "RH", "LF", "RF"), "TranL": ("RH", "LH", "RF", "LF"),
          "RotL": ("RH", "LH", "LF", "RF"), "RotR": ("LH", "RH", "RF", "LF")}
COL = {"LH": ce.LH, "LF": ce.LF, "RF": ce.RF, "RH": ce.RH}
GAITS = ["TranR", "RotL", "RotR", "TranL"] * 4


def make(gaits=GAITS):
    """Video stance of consecutive strides: hind pair at 4/8 (8 samples), fore pair at 22/26 (7), flights between."""
    y = np.zeros((STRIDE * len(gaits) + 10, 4), dtype=np.int8)
    for k, g in enumerate(gaits):
        s = 5 + k * STRIDE
        h1, h2, f1, f2 = ORDERS[g]
        for foot, t0, d in ((h1, 4, 8), (h2, 8, 8), (f1, 22, 7), (f2, 26, 7)):
            y[s + t0 : s + t0 + d, COL[foot]] = 1
    return y


def swap(y, strides, i, j):
    out = y.copy()
    for k in strides:
        sl = slice(5 + k * STRIDE, 5 + (k + 1) * STRIDE)
        out[sl, i], out[sl, j] = y[sl, j], y[sl, i]
    return out


def iou(video, inferred):
    return evaluate_stance(video, inferred, rate_hz=RATE).iou_mean


def test_hind_swap_oracle_undoes_exactly_the_planted_swaps():
    y = make()
    bad = swap(y, [1, 4, 5, 9], ce.LH, ce.RH)
    assert iou(y, bad) < 0.95
    fixed, c = ce.pair_swap_oracle(y, bad, rate_hz=RATE, start=0, stop=len(y), pairs=("hind",))
    assert c["hind_swapped"] == 4
    assert c["hind_decided"] == c["strides"] >= 14
    np.testing.assert_array_equal(fixed, y)
    # a right prediction is left alone, and the fore oracle does not touch hind errors
    same, c0 = ce.pair_swap_oracle(y, y, rate_hz=RATE, start=0, stop=len(y), pairs=("hind", "fore"))
    np.testing.assert_array_equal(same, y)
    assert c0["hind_swapped"] == c0["fore_swapped"] == 0
    fore_only, c1 = ce.pair_swap_oracle(y, bad, rate_hz=RATE, start=0, stop=len(y), pairs=("fore",))
    np.testing.assert_array_equal(fore_only, bad)
    assert c1["fore_swapped"] == 0


def test_fore_swap_oracle_and_both():
    y = make()
    bad = swap(swap(y, [2, 3], ce.LF, ce.RF), [3, 7], ce.LH, ce.RH)
    fore, c = ce.pair_swap_oracle(y, bad, rate_hz=RATE, start=0, stop=len(y), pairs=("fore",))
    assert c["fore_swapped"] == 2
    np.testing.assert_array_equal(fore, swap(y, [3, 7], ce.LH, ce.RH))
    both, c = ce.pair_swap_oracle(y, bad, rate_hz=RATE, start=0, stop=len(y), pairs=("hind", "fore"))
    assert (c["hind_swapped"], c["fore_swapped"]) == (2, 2)
    np.testing.assert_array_equal(both, y)


def shifted(y, limb, td, lo):
    out = y.copy()
    col = y[:, limb]
    d = np.diff(np.concatenate([[0], col, [0]]))
    out[:, limb] = 0
    for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
        out[a + td : b + lo, limb] = 1
    return out


def test_bias_oracle_removes_a_constant_per_limb_and_event_shift():
    y = make()
    bad = shifted(shifted(y, ce.LH, 2, 0), ce.RF, 0, -1)
    b = ce.limb_biases(y, bad, start=0, stop=len(y))
    assert b["LH"]["touchdown"] == pytest.approx(2.0) and b["LH"]["liftoff"] == pytest.approx(0.0)
    assert b["RF"]["liftoff"] == pytest.approx(-1.0) and b["LF"]["touchdown"] == 0.0
    fixed, shifts = ce.bias_oracle(y, bad, start=0, stop=len(y))
    assert shifts["LH"] == {"touchdown": 2, "liftoff": 0} and shifts["RF"] == {"touchdown": 0, "liftoff": -1}
    np.testing.assert_array_equal(fixed, y)


def test_bias_oracle_leaves_zero_mean_jitter():
    y = make()
    bad = y.copy()
    on = np.flatnonzero(np.diff(np.concatenate([[0], y[:, ce.LF]])) == 1)
    for k, a in enumerate(on):  # touchdowns alternately 1 sample late and early: no constant bias
        if k % 2:
            bad[a, ce.LF] = 0
        else:
            bad[a - 1, ce.LF] = 1
    fixed, shifts = ce.bias_oracle(y, bad, start=0, stop=len(y))
    assert shifts["LF"]["touchdown"] == 0
    np.testing.assert_array_equal(fixed, bad)


def test_found_oracle_leaves_only_missed_footfalls():
    y = make()
    bad = shifted(y, ce.RH, 1, 2)  # timing errors everywhere on RH
    on = np.flatnonzero(np.diff(np.concatenate([[0], y[:, ce.LF]])) == 1)
    bad[on[3] : on[3] + 7, ce.LF] = 0  # one LF footfall missed
    bad[on[5] + 3, ce.LF] = 0  # one split in two: a fragment
    bad[on[6] + 12 : on[6] + 14, ce.LF] = 1  # one spurious footfall in the swing
    ev = evaluate_stance(y, bad, rate_hz=RATE)
    fixed, c = ce.found_oracle(y, bad, start=0, stop=len(y))
    assert c["fragments_dropped"] == 1 and c["unmatched_kept"] == 1
    ev2 = evaluate_stance(y, fixed, rate_hz=RATE).to_json()
    n = ev.footfalls_tested
    assert ev2["iou_mean"] == pytest.approx((n - 1) / n)
    assert ev2["footfalls_missed"] == 1 and ev2["footfalls_spurious"] == 1
    assert ev.iou_mean < ev2["iou_mean"]


def test_ladder_separates_assignment_from_timing():
    y = make()
    bad = shifted(swap(y, [1, 2, 6, 10], ce.LH, ce.RH), ce.LF, 1, 1)
    c = ce.ceilings(y, bad, rate_hz=RATE)
    assert c["network"]["iou_mean"] == pytest.approx(iou(y, bad))
    assert c["hind_swap"]["iou_mean"] > c["network"]["iou_mean"]
    assert c["hind_swap"]["iou_mean"] < 1.0 and c["bias"]["iou_mean"] < 1.0
    assert c["fore_swap"]["iou_mean"] == pytest.approx(c["network"]["iou_mean"])
    assert c["hind_swap+bias"]["iou_mean"] == pytest.approx(1.0)
    assert c["both_swaps+bias"]["iou_mean"] == pytest.approx(1.0)
    assert c["found"]["iou_mean"] == pytest.approx(1.0)
    assert c["hind_swap"]["swaps"]["hind_swapped"] == 4
    assert c["hind_swap"]["order_accuracy"] > c["network"]["order_accuracy"]


def test_oracles_stay_inside_the_block():
    y = make()
    bad = swap(shifted(y, ce.RF, 2, 2), [1, 2, 8, 9], ce.LH, ce.RH)
    a, b = 5 + 5 * STRIDE, 5 + 12 * STRIDE
    for steps in (("hind",), ("bias",), ("found",)):
        out = bad
        if "hind" in steps:
            out, _ = ce.pair_swap_oracle(y, bad, rate_hz=RATE, start=a, stop=b)
        elif "bias" in steps:
            out, _ = ce.bias_oracle(y, bad, start=a, stop=b)
        else:
            out, _ = ce.found_oracle(y, bad, start=a, stop=b)
        np.testing.assert_array_equal(out[:a], bad[:a])
        np.testing.assert_array_equal(out[b:], bad[b:])


def test_bad_shapes_are_refused():
    y = make()
    with pytest.raises(ValueError, match=r"\(n, 4\)"):
        ce.ceilings(y, y[:, :3], rate_hz=RATE)
    with pytest.raises(ValueError, match="pair must be"):
        ce.pair_swap_oracle(y, y, rate_hz=RATE, start=0, stop=len(y), pairs=("middle",))


def test_pooled_bias_is_one_shift_for_every_limb():
    y = make()
    bad = y
    for limb in range(4):
        bad = shifted(bad, limb, 2, 2)  # the whole dog 2 samples late
    bad_lh = shifted(bad, ce.LH, 4, 0)  # and LH's touchdowns 4 more
    fixed, shifts = ce.bias_oracle(y, bad, start=0, stop=len(y), pooled=True)
    assert all(v == {"touchdown": 2, "liftoff": 2} for v in shifts.values())
    np.testing.assert_array_equal(fixed, y)
    fixed, shifts = ce.bias_oracle(y, bad_lh, start=0, stop=len(y), pooled=True)
    assert shifts["RF"] == shifts["LH"] == {"touchdown": 3, "liftoff": 2}  # (6 + 2 + 2 + 2) / 4
    assert iou(y, fixed) < 1.0
    per_limb, _ = ce.bias_oracle(y, bad_lh, start=0, stop=len(y))
    np.testing.assert_array_equal(per_limb, y)


def test_found_oracle_on_one_pair_leaves_the_other():
    y = make()
    bad = shifted(shifted(y, ce.LF, 1, 1), ce.RH, 2, 0)
    c = ce.ceilings(y, bad, rate_hz=RATE)
    assert c["found_hind"]["iou_per_limb"]["RH"] == pytest.approx(1.0)
    assert c["network"]["iou_per_limb"]["LF"] < 1.0 and c["network"]["iou_per_limb"]["RH"] < 1.0
    assert c["found_hind"]["iou_per_limb"]["LF"] == pytest.approx(c["network"]["iou_per_limb"]["LF"])
    assert c["found_fore"]["iou_per_limb"]["LF"] == pytest.approx(1.0)
    assert c["found_fore"]["iou_per_limb"]["RH"] == pytest.approx(c["network"]["iou_per_limb"]["RH"])


def test_cli_refuses_a_missing_model_in_one_line(capsys, tmp_path):
    rc = ce.main([str(tmp_path / "rec.csv"), "--model", str(tmp_path / "none.pt")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "none.pt: no such model file" in err


def test_footfall_oracle_separates_position_from_duration():
    y = make()
    moved = shifted(y, ce.LH, 2, 2)  # LH footfalls 2 samples late, durations right
    stretched = shifted(y, ce.RH, -1, 1)  # RH footfalls 2 samples too long, centres right
    both = shifted(moved, ce.RH, -1, 1)
    fixed, c = ce.footfall_oracle(y, both, start=0, stop=len(y), fix="position", limbs=("LH", "RH"))
    np.testing.assert_array_equal(fixed, stretched)  # the position error gone, the duration error left
    fixed, c = ce.footfall_oracle(y, both, start=0, stop=len(y), fix="duration", limbs=("LH", "RH"))
    np.testing.assert_array_equal(fixed, moved)
    assert c["matched"] == 32
    with pytest.raises(ValueError, match="fix must be"):
        ce.footfall_oracle(y, y, start=0, stop=len(y), fix="phase")


def make_lags(lags):
    """Strides of TranR whose fore pair touches down ``lag`` samples after the hind pair's usual 18."""
    y = np.zeros((STRIDE * len(lags) + 10, 4), dtype=np.int8)
    for k, lag in enumerate(lags):
        s = 5 + k * STRIDE
        for foot, t0, d in (("LH", 4, 8), ("RH", 8, 8), ("LF", 18 + lag, 7), ("RF", 22 + lag, 7)):
            y[s + t0 : s + t0 + d, COL[foot]] = 1
    return y


def test_stride_lags_tell_a_followed_lag_from_a_constant_one():
    lags = [0, 2, 4, 1, 3, 0, 4, 2, 1, 3]
    y = make_lags(lags)
    same = ce.stride_lags(y, y, rate_hz=RATE, start=0, stop=len(y))
    assert same["strides"] == len(lags) - 2
    assert same["fore_after_hind"]["slope"] == pytest.approx(1.0)
    assert same["fore_after_hind"]["correlation"] == pytest.approx(1.0)
    assert same["hind_gap"]["video_mean_ms"] == pytest.approx(40.0)  # 4 samples at 100 Hz
    const = make_lags([2] * len(lags))  # a prediction that puts the fore pair at a fixed lag
    c = ce.stride_lags(y, const, rate_hz=RATE, start=0, stop=len(y))
    assert c["fore_after_hind"]["slope"] == pytest.approx(0.0)
    assert c["fore_after_hind"]["inferred_sd_ms"] == pytest.approx(0.0)
    # a swapped hind pair keeps its gap: limb identity is not part of the lag
    sw = ce.stride_lags(y, swap(y, [3, 4], ce.LH, ce.RH), rate_hz=RATE, start=0, stop=len(y))
    assert sw["hind_gap"]["inferred_mean_ms"] == pytest.approx(40.0)


def test_stride_lags_name_the_mistimed_touchdown():
    y = make_lags([0, 2, 4, 1, 3, 0, 4, 2, 1, 3])
    late = y.copy()
    on = np.flatnonzero(np.diff(np.concatenate([[0], y[:, ce.RH]])) == 1)  # RH touches down second in TranR
    late[on, ce.RH] = 0  # every second hind touchdown one sample late
    g = ce.stride_lags(y, late, rate_hz=RATE, start=0, stop=len(y))
    assert g["hind_second_td_error_ms"]["mean"] == pytest.approx(10.0)
    assert g["hind_first_td_error_ms"]["mean"] == pytest.approx(0.0)
    assert g["hind_gap"]["inferred_mean_ms"] == pytest.approx(50.0)


def test_stride_lag_errors_ignore_limb_identity():
    y = make_lags([0, 2, 4, 1, 3, 0, 4, 2, 1, 3])
    g = ce.stride_lags(y, swap(y, [2, 3, 4], ce.LH, ce.RH), rate_hz=RATE, start=0, stop=len(y))
    assert g["hind_first_td_error_ms"] == {"mean": 0.0, "sd": 0.0}
    assert g["hind_second_td_error_ms"] == {"mean": 0.0, "sd": 0.0}


def test_sample_swap_also_swaps_a_smeared_pair_that_order_keeps():
    y = make(["TranR"] * 6)
    bad = swap(y, [2], ce.LH, ce.RH)
    for k in (3,):  # a smeared hind pair in order: LH long from 4 to 16, RH short from 6 to 10
        s = 5 + k * STRIDE
        bad[s : s + STRIDE, ce.LH] = 0
        bad[s : s + STRIDE, ce.RH] = 0
        bad[s + 4 : s + 16, ce.LH] = 1
        bad[s + 6 : s + 10, ce.RH] = 1
    by_order, c = ce.pair_swap_oracle(y, bad, rate_hz=RATE, start=0, stop=len(y))
    assert c["hind_swapped"] == 1  # stride 2 only
    by_samples, c2 = ce.pair_swap_oracle(y, bad, rate_hz=RATE, start=0, stop=len(y), mode="samples")
    assert c2["hind_swapped"] == 2  # stride 2 and the smeared stride 3
    np.testing.assert_array_equal(by_order[: 5 + 3 * STRIDE], y[: 5 + 3 * STRIDE])
    np.testing.assert_array_equal(by_samples[: 5 + 3 * STRIDE], y[: 5 + 3 * STRIDE])
    assert iou(y, by_samples) > iou(y, by_order)
    order = lambda z: evaluate_stance(y, z, rate_hz=RATE).order.accuracy  # noqa: E731
    assert order(by_samples) < order(by_order)  # the IoU gain of the smeared swap is for the wrong reason
    with pytest.raises(ValueError, match="mode must be"):
        ce.pair_swap_oracle(y, y, rate_hz=RATE, start=0, stop=len(y), mode="iou")
