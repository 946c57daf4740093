"""The hind-lead diagnostic (``sledmj.imu.hindlead``) on synthetic strides with planted IMU cues."""

from __future__ import annotations

import numpy as np
import pytest

from sledmj.data.gaits import TOUCHDOWN_ORDERS
from sledmj.imu import hindlead
from sledmj.model.legs import LIMBS

ORDER_OF = {g: o for o, g in TOUCHDOWN_ORDERS.items()}
RATE = 100.0


def _stride(gait: str) -> np.ndarray:
    """50 samples: flight, the hind pair's contacts (3 samples apart), a gap, the fore pair's, flight."""
    s = np.zeros((50, 4), dtype=np.int8)
    order = ORDER_OF[gait]
    for k, limb in enumerate([limb for limb in order if limb.endswith("H")]):
        s[8 + 3 * k : 16 + 3 * k, LIMBS.index(limb)] = 1
    for k, limb in enumerate([limb for limb in order if limb.endswith("F")]):
        s[21 + 3 * k : 29 + 3 * k, LIMBS.index(limb)] = 1
    return s


def _dog(name: str, gaits: list[str], *, hind_cue: float, fore_cue: float, seed: int) -> dict:
    """Canonical features with a fore-lead cue (``gy`` at the first hind touchdown, sign of the fore lead) and a
    family cue (``gz`` after it: the fore lead's sign on rotary strides, 0 on transverse ones), plus noise."""
    rng = np.random.default_rng(seed)
    y = np.vstack([np.zeros((10, 4), np.int8), *[_stride(g) for g in gaits], np.zeros((10, 4), np.int8)])
    x = rng.normal(scale=0.3, size=(y.shape[0], 6))
    for i, g in enumerate(gaits):
        h1 = 10 + 50 * i + 8
        fore_left = ORDER_OF[g].index("LF") < ORDER_OF[g].index("RF")
        s_f = 1.0 if fore_left else -1.0
        x[h1 : h1 + 5, 4] += -fore_cue * s_f
        x[h1 : h1 + 5, 5] += hind_cue * s_f * (1.0 if g.startswith("Rot") else 0.0)
    t = np.arange(y.shape[0]) * 1000.0 / RATE
    ev = hindlead.stride_events(y, RATE)
    return hindlead.from_arrays(name, x, t, ev)


def _gaits(counts: dict[str, int], seed: int) -> list[str]:
    g = [k for k, n in counts.items() for _ in range(n)]
    np.random.default_rng(seed).shuffle(g)
    return g


def test_stride_events_read_the_hind_and_fore_first_feet() -> None:
    gaits = ["TranR", "RotL", "TranL", "RotR", "TranR"]
    y = np.vstack([np.zeros((10, 4), np.int8), *[_stride(g) for g in gaits], np.zeros((10, 4), np.int8)])
    ev = hindlead.stride_events(y, RATE)
    got = list(ev["gait"])
    assert got == gaits[1 : 1 + len(got)] and len(got) >= 3  # the first stride has no flight before it
    for g, hl, fl, h1, h2 in zip(got, ev["hind_left"], ev["fore_left"], ev["h1"], ev["h2"]):
        order = ORDER_OF[g]
        assert hl == (order.index("LH") < order.index("RH"))
        assert fl == (order.index("LF") < order.index("RF"))
        assert h2 - h1 == 3


def test_a_common_family_cue_transfers_in_the_lead_normalised_frame_and_a_hind_swap_is_detected() -> None:
    a = _dog("A", _gaits({"RotL": 50, "TranR": 25, "RotR": 8, "TranL": 8}, 1), hind_cue=1.0, fore_cue=1.0, seed=2)
    b = _dog("B", _gaits({"TranR": 80}, 3), hind_cue=1.0, fore_cue=1.0, seed=4)
    res = hindlead.analyse([a, b])
    norm = [c for c in res["cross_dog"] if c["framing"] == "lead-normalised" and c["train"] == "A"][0]
    assert norm["score"]["accuracy"] > 0.9 and norm["score"]["ci95"][0] > 0.8
    assert norm["score_hind_swapped"]["accuracy"] < 0.1
    # trained on the transverse-only dog in the raw frame, the fore-lead cue stands in for the hind lead:
    raw_ba = [c for c in res["cross_dog"] if c["framing"] == "raw" and c["train"] == "B"][0]
    assert raw_ba["per_gait"]["TranR"]["accuracy"] > 0.9 and raw_ba["per_gait"]["RotL"]["accuracy"] < 0.2
    assert res["dogs"][0]["within_dog_lead_normalised"]["accuracy"] > 0.9
    match = res["waveform_match"][0]
    assert match["corr_of_deviation_with_reference_difference"] > 0.5  # B's transverse mean looks like A's transverse
    # swap B's hind labels (LH <-> RH): the same IMU now reads as the wrong family
    bs = dict(b, hind_left_norm=~b["hind_left_norm"], ev=dict(b["ev"], hind_left=~b["ev"]["hind_left"]))
    sw = hindlead.discriminant(a, bs, normalised=True)
    assert sw["score"]["accuracy"] < 0.1


def test_no_cue_scores_chance() -> None:
    a = _dog("A", _gaits({"RotL": 50, "TranR": 40, "RotR": 10, "TranL": 10}, 5), hind_cue=0.0, fore_cue=0.0, seed=6)
    b = _dog("B", _gaits({"RotL": 50, "TranR": 40, "RotR": 10, "TranL": 10}, 7), hind_cue=0.0, fore_cue=0.0, seed=8)
    res = hindlead.analyse([a, b])
    for c in res["cross_dog"]:
        lo, hi = c["score"]["ci95"]
        assert lo < 0.62 and hi > 0.38, c["score"]  # nothing far from the base rates


def test_clopper_pearson_and_logistic() -> None:
    lo, hi = hindlead.clopper_pearson(5, 10)
    assert lo == pytest.approx(0.1871, abs=1e-4) and hi == pytest.approx(0.8129, abs=1e-4)
    assert hindlead.clopper_pearson(0, 10)[0] == 0.0 and hindlead.clopper_pearson(10, 10)[1] == 1.0
    rng = np.random.default_rng(0)
    X = rng.normal(size=(400, 3))
    y = (X @ np.array([2.0, -1.0, 0.0]) + 0.5 + rng.normal(scale=0.5, size=400) > 0).astype(int)
    w, b = hindlead.fit_logistic(X, y, l2=1e-3)
    assert w[0] > 2 * abs(w[2]) and w[1] < -abs(w[2]) and b > 0
    with pytest.raises(ValueError, match="two classes"):
        hindlead.fit_logistic(X, np.ones(400))


def test_cli_refuses_a_missing_file_in_one_line(tmp_path, capsys) -> None:
    rc = hindlead.main([str(tmp_path / "nope.csv"), str(tmp_path / "nope2.csv")])
    err = capsys.readouterr().err.strip()
    assert rc != 0 and "nope.csv" in err.splitlines()[-1] and "Traceback" not in err


def test_figure_is_written(tmp_path) -> None:
    a = _dog("A", _gaits({"RotL": 12, "TranR": 10}, 9), hind_cue=1.0, fore_cue=1.0, seed=10)
    b = _dog("B", _gaits({"TranR": 12, "RotL": 2}, 11), hind_cue=1.0, fore_cue=1.0, seed=12)
    out = hindlead.figure([a, b], tmp_path / "f.png")
    assert out.is_file() and out.stat().st_size > 10_000 and not list(tmp_path.glob("*.tmp.png"))
