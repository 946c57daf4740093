"""IMU-stance metrics on synthetic stance with known answers (no torch)."""

from __future__ import annotations

import numpy as np
import pytest
import synthetic

from sledmj.imu.labels import binarise
from sledmj.imu.metrics import (
    Interval,
    evaluate_stance,
    gait_comparison,
    iou,
    limb_footfalls,
    match_intervals,
    order_accuracy,
    stance_intervals,
    touchdown_groups,
)

RATE = 120.0
CONTRACT = {"iou_mean", "iou_per_limb", "order_accuracy", "td_error_ms", "lo_error_ms", "footfalls_tested"}


def _column(n: int, intervals: list[tuple[int, int]]) -> np.ndarray:
    c = np.zeros(n, dtype=np.int8)
    for a, b in intervals:
        c[a:b] = 1
    return c


def test_stance_intervals_and_iou_known_values() -> None:
    col = np.array([1, 1, 0, 0, 1, 1, 1, 0, 1])
    assert stance_intervals(col) == [Interval(0, 2), Interval(4, 7), Interval(8, 9)]
    assert stance_intervals(np.zeros(5)) == []
    assert iou(Interval(0, 10), Interval(1, 9)) == pytest.approx(8 / 10)
    assert iou(Interval(0, 10), Interval(5, 15)) == pytest.approx(5 / 15)
    assert iou(Interval(0, 10), Interval(10, 20)) == 0.0
    with pytest.raises(ValueError):
        stance_intervals(np.array([0, 2, 1]))


def test_matching_is_one_to_one_by_best_iou() -> None:
    video = [Interval(10, 20), Interval(30, 40)]
    merged = [Interval(12, 40)]  # one inferred footfall spanning both: only the better one is matched
    assert match_intervals(video, merged) == [(1, 0, pytest.approx(10 / 28))]
    split = [Interval(10, 14), Interval(15, 20)]  # one video footfall split in two: the larger part wins
    assert match_intervals(video[:1], split) == [(0, 1, pytest.approx(5 / 10))]
    assert match_intervals(video, []) == []


def test_shifted_footfalls_give_exact_iou_and_timing_errors_on_the_epoch_clock() -> None:
    n = 400
    starts = list(range(20, 360, 40))
    video = _column(n, [(a, a + 10) for a in starts])
    inferred = _column(n, [(a + 1, a + 10 - 2) for a in starts])  # TD one sample late, LO two early
    epoch = 1000.0 * np.arange(n) / RATE
    lf = limb_footfalls(video, inferred, limb="LH", start=0, stop=n, epoch_ms=epoch)
    assert len(lf.tested) == len(starts) and lf.missed == 0 and lf.spurious == 0
    np.testing.assert_allclose(lf.ious, 7 / 10)
    np.testing.assert_array_equal(lf.td_error, 1.0)
    np.testing.assert_array_equal(lf.lo_error, -2.0)
    np.testing.assert_allclose(lf.td_error_ms, 1000.0 / RATE)
    np.testing.assert_allclose(lf.lo_error_ms, -2000.0 / RATE)
    # jittered clock: errors in ms come from epoch, not from sample counts
    jitter = np.cumsum(np.where(np.arange(n) % 2, 6.0, 10.0))
    lf = limb_footfalls(video, inferred, limb="LH", start=0, stop=n, epoch_ms=jitter)
    expected = [jitter[a + 1] - jitter[a] for a in starts]
    np.testing.assert_allclose(lf.td_error_ms, expected)
    assert set(np.abs(lf.td_error_ms)) <= {6.0, 10.0}


def test_only_footfalls_wholly_inside_the_block_are_tested() -> None:
    n = 200
    video = _column(n, [(0, 10), (45, 55), (95, 105), (150, 160), (190, 200)])
    lf = limb_footfalls(video, video, limb="LF", start=50, stop=155)  # cuts (45,55) and (150,160)
    assert [(iv.start, iv.stop) for iv in lf.tested] == [(95, 105)]
    np.testing.assert_array_equal(lf.ious, [1.0])


def test_missed_and_spurious_footfalls() -> None:
    n = 300
    video = _column(n, [(20, 30), (60, 70), (100, 110), (140, 150)])
    inferred = _column(n, [(20, 30), (100, 110), (120, 125), (140, 150)])  # misses one, adds one
    lf = limb_footfalls(video, inferred, limb="RF", start=0, stop=n)
    assert lf.missed == 1 and lf.spurious == 1
    np.testing.assert_allclose(lf.ious, [1.0, 0.0, 1.0, 1.0])


def test_perfect_inference_scores_perfectly_with_contract_keys() -> None:
    syn = synthetic.standard()
    ev = evaluate_stance(syn.stance, syn.stance, rate_hz=RATE)
    out = ev.to_json()
    assert CONTRACT <= set(out)
    assert out["iou_mean"] == 1.0 and out["order_accuracy"] == 1.0
    assert out["td_error_ms"] == 0.0 and out["lo_error_ms"] == 0.0
    assert set(out["iou_per_limb"]) == {"LH", "LF", "RF", "RH"}
    # every cycle's four footfalls lie inside; the lead-in and closing footfalls touch the ends
    assert out["footfalls_tested"] == 4 * (len(syn.cycles) + 1)
    g = out["gait_comparison"]
    assert g["gaits"]["video"] == g["gaits"]["inferred"] and g["transition_abs_diff"] == 0
    assert g["strides"]["video"] == len(syn.cycles)
    assert out["strides_tested"] == len(syn.cycles) and out["stride_gait_accuracy"] == 1.0


def test_always_swing_scores_zero() -> None:
    syn = synthetic.standard()
    out = evaluate_stance(syn.stance, np.zeros_like(syn.stance), rate_hz=RATE).to_json()
    assert out["iou_mean"] == 0.0 and out["order_accuracy"] == 0.0
    assert out["footfalls_missed"] == out["footfalls_tested"]
    assert out["gait_comparison"]["strides"]["inferred"] == 0


def test_swapped_hind_touchdowns_change_order_and_gait_of_that_stride_only() -> None:
    syn = synthetic.standard()
    k = 0  # a RotL cycle: RH, LH, LF, RF
    assert syn.gaits[k] == "RotL"
    inferred = syn.stance.copy()
    a, b = syn.starts[k], syn.starts[k + 1]
    inferred[a:b, [0, 3]] = syn.stance[a:b, [3, 0]]  # LH <-> RH within cycle k: order LH, RH, LF, RF
    res = order_accuracy(syn.stance, inferred, start=0, stop=syn.n_samples, rate_hz=RATE)
    assert res.strides == len(syn.cycles)
    assert res.correct == len(syn.cycles) - 1 and res.gait_agree == len(syn.cycles) - 1
    g = gait_comparison(syn.stance, inferred, start=0, stop=syn.n_samples, rate_hz=RATE)
    assert g["gaits"]["inferred"]["RotL"] == g["gaits"]["video"]["RotL"] - 1
    assert g["gaits"]["inferred"]["TranR"] == g["gaits"]["video"]["TranR"] + 1
    assert g["gait_count_abs_diff"] == 2
    # stride 0 has no predecessor; it leads into RotL: that one transition moves to TranR -> RotL
    assert g["transitions"]["inferred"]["TranR"]["RotL"] == g["transitions"]["video"]["TranR"]["RotL"] + 1
    assert g["transition_abs_diff"] == 2


def test_touchdown_groups_report_ties_and_missing_legs() -> None:
    m = np.zeros((10, 4), dtype=np.int8)
    m[2:5, 0] = m[2:5, 3] = 1  # LH and RH tie
    m[6:8, 1] = 1
    assert touchdown_groups(m, 0, 9) is None  # RF never down
    m[7:9, 2] = 1
    assert touchdown_groups(m, 0, 9) == (frozenset({"LH", "RH"}), frozenset({"LF"}), frozenset({"RF"}))


def test_evaluate_stance_checks_its_inputs() -> None:
    syn = synthetic.standard()
    with pytest.raises(ValueError):
        evaluate_stance(syn.stance, syn.stance[:-1], rate_hz=RATE)
    with pytest.raises(ValueError):
        evaluate_stance(syn.stance, syn.stance, rate_hz=RATE, start=10, stop=5)


def test_binarise_thresholds_and_removes_impossible_short_runs() -> None:
    p = np.zeros((30, 4))
    p[5:15, 0] = 0.9
    p[9, 0] = 0.2          # one-sample dropout inside a stance: filled
    p[20:22, 1] = 0.8      # two-sample blip: dropped
    p[0:2, 2] = 0.9        # a short run at the array's start may continue outside: kept
    p[24:30, 3] = 0.6
    out = binarise(p, threshold=0.5, min_stance=3, min_swing=3)
    np.testing.assert_array_equal(out[:, 0], _column(30, [(5, 15)]))
    assert out[:, 1].sum() == 0
    np.testing.assert_array_equal(out[:, 2], _column(30, [(0, 2)]))
    np.testing.assert_array_equal(out[:, 3], _column(30, [(24, 30)]))
    assert binarise(p, threshold=0.7)[:, 3].sum() == 0
    with pytest.raises(ValueError):
        binarise(p[:, :3])


def test_binarise_takes_one_threshold_per_limb() -> None:
    p = np.full((20, 4), 0.1)
    p[5:15] = 0.65  # the same stance in every limb
    out = binarise(p, threshold=[0.5, 0.6, 0.7, 0.8])
    assert out.sum(axis=0).tolist() == [10, 10, 0, 0]
    np.testing.assert_array_equal(binarise(p, threshold=[0.5] * 4), binarise(p, threshold=0.5))
    for bad in ([0.5, 0.5], [0.5, 0.5, 0.5, 1.0], 0.0, [[0.5] * 4]):
        with pytest.raises(ValueError, match="threshold"):
            binarise(p, threshold=bad)


def test_event_detection_precision_recall_f1_at_both_tolerances() -> None:
    """Touchdowns and liftoffs as events: a shift of one sample passes +-1 sample, a shift of 3 (25 ms) fails both."""
    from sledmj.imu.metrics import event_detection, match_events

    syn = synthetic.standard()
    n = syn.n_samples
    t = 1000.0 * np.arange(n) / RATE
    perfect = event_detection(syn.stance, syn.stance, start=0, stop=n, epoch_ms=t)
    for tol in ("1_sample", "20_ms"):
        assert perfect[tol]["all"]["f1"] == 1.0 and perfect[tol]["touchdown"]["precision"] == 1.0
    one = np.roll(syn.stance, 1, axis=0)
    out = event_detection(syn.stance, one, start=5, stop=n - 5, epoch_ms=t)  # no event crosses the block's ends
    assert out["1_sample"]["all"]["f1"] == 1.0 and out["20_ms"]["all"]["f1"] == 1.0
    three = np.roll(syn.stance, 3, axis=0)  # 25 ms at 120 Hz
    out = event_detection(syn.stance, three, start=5, stop=n - 5, epoch_ms=t)
    assert out["1_sample"]["all"]["f1"] == 0.0 and out["20_ms"]["all"]["f1"] == 0.0
    # a spurious footfall costs precision, not recall; a missed one costs recall
    extra = syn.stance.copy()
    gap = np.flatnonzero(syn.stance[:, 1] == 0)
    gap = gap[(gap > 5) & (gap < n - 5)]
    run = next(g for g in gap if syn.stance[g - 3 : g + 6, 1].sum() == 0)
    extra[run : run + 3, 1] = 1
    out = event_detection(syn.stance, extra, start=0, stop=n, epoch_ms=t)["1_sample"]
    assert out["touchdown"]["recall"] == 1.0 and out["touchdown"]["precision"] < 1.0
    assert out["per_limb"]["LF"]["touchdown"]["inferred"] == out["per_limb"]["LF"]["touchdown"]["video"] + 1
    # nearest first, one to one
    assert match_events(np.array([10.0, 12.0]), np.array([11.0]), 1.0) == [(0, 0)]
    assert match_events(np.array([10.0, 12.0]), np.array([11.5, 30.0]), 1.0) == [(1, 0)]


def test_timing_bias_and_gait_confusion_in_the_json() -> None:
    syn = synthetic.standard()
    late = np.roll(syn.stance, 2, axis=0)
    out = evaluate_stance(syn.stance, late, rate_hz=RATE).to_json()
    bias = out["timing_bias_ms"]
    for limb in ("LH", "LF", "RF", "RH", "all"):
        for kind in ("touchdown", "liftoff"):
            assert bias[limb][kind]["bias"] == pytest.approx(2000.0 / RATE)
            assert bias[limb][kind]["sd"] == pytest.approx(0.0, abs=1e-9)
    conf = out["gait_confusion"]
    assert sum(conf[g][g] for g in conf) == out["strides_tested"]  # a uniform shift keeps every stride's gait
    k = 0  # a RotL cycle whose hind order is swapped becomes TranR
    swapped = syn.stance.copy()
    a, b = syn.starts[k], syn.starts[k + 1]
    swapped[a:b, [0, 3]] = syn.stance[a:b, [3, 0]]
    conf = evaluate_stance(syn.stance, swapped, rate_hz=RATE).to_json()["gait_confusion"]
    assert conf["RotL"]["TranR"] == 1
    assert sum(sum(row.values()) for row in conf.values()) == len(syn.cycles)
