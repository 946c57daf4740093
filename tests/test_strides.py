"""Stride segmentation and gallop classification (MODEL.md sections 2 and 3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import synthetic

from sledmj.data import load_recording
from sledmj.errors import RecordingError
from sledmj.data.strides import GAITS, TOUCHDOWN_ORDERS, gait_from_signs, segment, segment_stance, wrap
from sledmj.model.legs import LIMBS

IND1 = "Individual_1_GX010290_120_Hz.csv"
IND2 = "Individual_2_GX010293_125_Hz.csv"


def test_synthetic_strides_are_exactly_the_cycles() -> None:
    syn = synthetic.standard()
    seg = segment_stance(syn.stance, rate_hz=120.0)
    assert len(seg.detected) == len(syn.cycles) + 1
    assert list(seg.gaits) == synthetic.SEQUENCE
    assert [(s.start, s.end) for s in seg.strides] == syn.stride_bounds()
    for k, s in enumerate(seg.strides):
        assert s.timing == pytest.approx(syn.timing(k), abs=1e-15)
        assert s.duration_s == pytest.approx(s.n_samples / 120.0)
        assert s.duty == pytest.approx([syn.cycles[k].stance / s.n_samples] * 4)
        assert s.signs_agree and s.sign_gait == s.gait and not s.ties
        assert s.touchdown_order == synthetic.ORDERS[s.gait]
    # cycle lengths 28, 29, 30 (stance 8, 9, 10) and the gathered flight in cycle 4 (+2)
    assert [s.n_samples for s in seg.strides] == [28, 30, 32, 28, 32, 32, 28, 30, 32]
    assert seg.issues() == []


def test_longest_flight_anchors_the_stride() -> None:
    """A gathered flight longer than the extended one becomes the anchor: strides shift to it."""
    cycles = [synthetic.Cycle("RotL", flight=2, gap=5) for _ in range(5)]
    syn = synthetic.Synthetic(cycles)
    seg = segment_stance(syn.stance, rate_hz=100.0)
    c = cycles[0]
    gathered_start = c.flight + 2 * 0 + c.lag + c.stance  # hind pair lifted: first sample of the 5-sample flight
    assert seg.detected[1].flight_end - seg.detected[1].flight_start + 1 == 5
    assert seg.detected[1].flight_start == syn.starts[1] + gathered_start
    # anchored on the gathered flight, the touchdown order seen from there starts with the fore pair
    assert set(seg.gaits) == {"other"}


def test_ties_are_reported_not_ordered() -> None:
    cycles = [synthetic.Cycle("RotL") for _ in range(3)] + [synthetic.Cycle("RotL", lag=0)] + [synthetic.Cycle("TranR")]
    seg = segment_stance(synthetic.Synthetic(cycles).stance, rate_hz=120.0)
    assert list(seg.gaits) == ["RotL", "RotL", "RotL", "other", "TranR"]
    tied = seg.strides[3]
    assert tied.ties == (("LH", "RH"), ("LF", "RF")) and tied.d_f == 0 and tied.d_h == 0
    assert seg.tied == (tied,)
    assert any("tie, LH and RH touch down on the same sample" in line for line in seg.issues())


def test_non_gallop_order_is_other() -> None:
    cycles = [synthetic.Cycle("TranL"), synthetic.Cycle("other"), synthetic.Cycle("TranL")]
    seg = segment_stance(synthetic.Synthetic(cycles).stance, rate_hz=120.0)
    assert list(seg.gaits) == ["TranL", "other", "TranL"]
    assert seg.strides[1].touchdown_order == ("LH", "LF", "RH", "RF")
    assert seg.issues() == ["stride 1 (samples 33-60, t = 0.28 s): touchdown order LH, LF, RH, RF is not a gallop"]


def _hind_pair_lag_cycle() -> np.ndarray:
    """One 38-sample cycle in the TranL touchdown order RH, LH, RF, LF whose hind pair lands 20 samples apart.

    Samples 0-5 are the aerial phase; RH stays down until LH has landed, so there is no second one.
    Seen from the stride start (mid-flight, sample 3) the touchdowns are at 3, 23, 25, 27 of 38.
    """
    m = np.zeros((38, 4), dtype=np.int8)
    for limb, (td, lo) in {"RH": (6, 28), "LH": (26, 34), "RF": (28, 36), "LF": (30, 38)}.items():
        m[td:lo, synthetic.LIMBS.index(limb)] = 1
    return m


def disagreement_stance() -> np.ndarray:
    """Three labelled strides, all TranL by touchdown order; the middle one is :func:`_hind_pair_lag_cycle`."""
    tran_l = synthetic.Cycle("TranL").matrix()
    return np.concatenate([
        np.ones((2, 4), dtype=np.int8), tran_l, _hind_pair_lag_cycle(), tran_l, tran_l,
        np.zeros((6, 4), dtype=np.int8), np.ones((2, 4), dtype=np.int8),
    ])


def test_phase_lag_sign_disagreement_is_reported() -> None:
    """Touchdown order and phase-lag signs disagree when a pair lands more than half a stride apart.

    The order only compares touchdown times inside the stride; ``d_h = wrap(t_LH - t_RH)`` wraps a
    lag above 0.5 to a negative one. Here LH lands 20/38 = 0.526 of a stride after RH: the order
    says TranL (d_h > 0 expected), the signs say d_h = -0.474, i.e. RotR.
    """
    seg = segment_stance(disagreement_stance(), rate_hz=120.0)
    assert list(seg.gaits) == ["TranL", "TranL", "TranL"]
    odd = seg.strides[1]
    assert (odd.start, odd.end, odd.n_samples) == (33, 70, 38)
    assert odd.touchdown_order == ("RH", "LH", "RF", "LF") and not odd.ties
    assert odd.d_h == pytest.approx(20 / 38 - 1) and odd.d_f == pytest.approx(2 / 38)
    assert odd.sign_gait == "RotR" and not odd.signs_agree
    assert seg.disagreements == (odd,) and seg.tied == ()
    assert seg.issues() == [
        "stride 1 (samples 33-70, t = 0.28 s): touchdown order says TranL but phase-lag signs "
        "(d_f = +0.053, d_h = -0.474) say RotR"
    ]


def test_authors_convention_moves_touchdowns_one_sample() -> None:
    syn = synthetic.standard()
    model = segment_stance(syn.stance, rate_hz=120.0)
    authors = segment_stance(syn.stance, rate_hz=120.0, event_convention="authors")
    for m, a in zip(model.strides, authors.strides):
        diff = np.subtract(a.timing, m.timing)
        np.testing.assert_allclose(diff[0::2], 1.0 / m.n_samples, atol=1e-15)
        np.testing.assert_allclose(diff[1::2], 0.0, atol=0)
        assert a.gait == m.gait


def test_phase_lag_sign_table() -> None:
    assert wrap(0.7) == pytest.approx(-0.3) and wrap(-0.6) == pytest.approx(0.4) and wrap(0.5) == pytest.approx(-0.5)
    assert [gait_from_signs(*s) for s in [(0.1, 0.1), (-0.1, -0.1), (-0.1, 0.1), (0.1, -0.1), (0.0, 0.2)]] == [
        "TranL", "TranR", "RotL", "RotR", "other"]
    assert sorted(TOUCHDOWN_ORDERS.values()) == sorted(GAITS)


def test_no_complete_stride() -> None:
    stance = np.ones((50, 4), dtype=np.int8)
    with pytest.raises(RecordingError, match="no complete stride"):
        segment_stance(stance, rate_hz=100.0, source="flat.csv")
    one = synthetic.Synthetic([synthetic.Cycle("RotL")]).stance[:-12]  # one detected stride only
    with pytest.raises(RecordingError, match=r"found 1 detected stride"):
        segment_stance(one, rate_hz=100.0)


# ------------------------------------------------------------------ an independent reading


def simple_segmentation(stance: np.ndarray) -> tuple[list[tuple[int, int, int]], list[str]]:
    """A second, event-based implementation of MODEL.md section 3, written separately.

    Lists the aerial phases and the liftoffs of each leg first, then walks from flight to flight:
    the stride's anchor is the longest flight (first of equals) among the flights that end before
    every leg has touched down and lifted off after the anchor's start; the stride ends before the
    first flight that starts at or after that completion sample.
    """
    down = stance.any(axis=1)
    starts = np.flatnonzero(down[:-1] & ~down[1:]) + 1
    downs = np.flatnonzero(down)

    def flight_end(s: int) -> int | None:
        k = np.searchsorted(downs, s)
        return int(downs[k]) - 1 if k < downs.size else None

    ends = [flight_end(int(s)) for s in starts]
    liftoffs = [np.flatnonzero((stance[:-1, leg] == 1) & (stance[1:, leg] == 0)) + 1 for leg in range(4)]

    def completion(s: int) -> int | None:
        firsts = []
        for lo in liftoffs:
            k = np.searchsorted(lo, s, side="right")
            if k == lo.size:
                return None
            firsts.append(int(lo[k]))
        return max(firsts)

    detected = []
    k = 0
    while k < len(starts) and ends[k] is not None:
        m = k
        c = completion(int(starts[m]))
        j = k + 1
        while c is not None and j < len(starts) and ends[j] is not None and ends[j] + 1 < c:
            if ends[j] - starts[j] > ends[m] - starts[m]:
                m = j
                c = completion(int(starts[m]))
            j += 1
        if c is None:
            break
        nxt = np.searchsorted(starts, c)
        if nxt == len(starts):
            break
        detected.append((int(starts[m]), int(ends[m]), int(starts[nxt]) - 1))
        k = int(nxt)
    names = LIMBS
    gaits = []
    for fs, _, end in detected[:-1]:
        first_td = [fs + int(np.argmax(stance[fs : end + 1, leg])) for leg in range(4)]
        order = tuple(names[i] for i in np.argsort(first_td, kind="stable"))
        gaits.append(TOUCHDOWN_ORDERS.get(order, "other") if len(set(first_td)) == 4 else "other")
    return detected, gaits


def test_independent_reading_agrees_on_synthetic() -> None:
    syn = synthetic.standard()
    detected, gaits = simple_segmentation(syn.stance)
    seg = segment_stance(syn.stance, rate_hz=120.0)
    assert detected == [(d.flight_start, d.flight_end, d.end) for d in seg.detected]
    assert gaits == list(seg.gaits)


@pytest.mark.parametrize(
    "name, n_detected, counts",
    [
        (IND1, 190, {"TranL": 9, "TranR": 50, "RotL": 120, "RotR": 10, "other": 0}),
        (IND2, 212, {"TranL": 0, "TranR": 209, "RotL": 2, "RotR": 0, "other": 0}),
    ],
)
def test_published_stride_and_gait_counts(data_dir: Path, name: str, n_detected: int, counts: dict[str, int]) -> None:
    rec = load_recording(data_dir / name)
    seg = segment(rec)
    detected, gaits = simple_segmentation(rec.stance.astype(int))
    assert detected == [(d.flight_start, d.flight_end, d.end) for d in seg.detected]
    assert gaits == list(seg.gaits)
    assert len(seg.detected) == n_detected and len(seg.strides) == n_detected - 1
    assert seg.counts() == counts
    assert seg.tied == () and seg.disagreements == ()
    # labelled strides tile the recording between the first and last anchor midpoints
    assert all(b.start == a.end + 1 for a, b in zip(seg.strides[:-1], seg.strides[1:]))


def test_individual_2_header_reading_is_the_mirror_image(data_dir: Path) -> None:
    seg = segment(load_recording(data_dir / IND2, limb_mapping="header"))
    assert seg.counts() == {"TranL": 209, "TranR": 0, "RotL": 0, "RotR": 2, "other": 0}


def test_one_gait_table_for_orders_signs_and_timing():
    from sledmj.data import gaits
    from sledmj.solvers.periodic import gait_of_timing as periodic_gait_of_timing

    def tv(lh, lf, rf, rh):  # anatomical timing vector, touchdowns only matter
        return [lh, lh + 0.3, lf, lf + 0.3, rf, rf + 0.3, rh, rh + 0.3]

    rng = np.random.default_rng(1)
    for _ in range(200):
        t = tv(*rng.uniform(0, 1, 4))
        assert gaits.gait_of_timing(t) == periodic_gait_of_timing(t)
    assert gaits.gait_of_timing(tv(0.1, 0.4, 0.6, 0.1)) == gaits.OTHER
    for order, gait in gaits.TOUCHDOWN_ORDERS.items():
        lh, lf, rf, rh = (order.index(limb) / 4 for limb in ("LH", "LF", "RF", "RH"))
        assert gaits.gait_of_order(order) == gaits.gait_of_timing(tv(lh, lf, rf, rh)) == gait
        assert gaits.gait_from_signs(wrap(lf - rf), wrap(lh - rh)) == gait
