"""The canonical harness frame and label clock (sledmj.imu.frame), and the `align` command (no torch).

Synthetic checks: the mirror is a proper reflection (its own inverse, pseudovector gyro), clock
shifts invert, sidecars round-trip. On the published recordings (skipped visibly without them):
the lateral axis, Individual 2's mirror and label offset are found, and they agree with the table
in :mod:`sledmj.imu.reference`; a copy of Individual 2 mirrored and delayed by hand is measured
back.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sledmj.data import load_recording
from sledmj.data.registry import resolve_metadata
from sledmj.imu import frame
from sledmj.imu.frame import Alignment, canonical_imu, mirror_features, mirror_stance, shift_rows

IND1 = "Individual_1_GX010290_120_Hz.csv"
IND2 = "Individual_2_GX010293_125_Hz.csv"


def _al(**kw) -> Alignment:
    base = dict(lateral_axis="x", mirrored=False, label_offset_ms=30.0, label_offset_se_ms=0.5, reference_offset_ms=30.0,
                source="measured")
    return Alignment(**(base | kw))


def test_mirror_is_a_reflection_across_the_lateral_axis() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 6))
    m = mirror_features(x)
    np.testing.assert_array_equal(m[:, [0, 4, 5]], -x[:, [0, 4, 5]])  # lateral accel, and the rates about the other axes
    np.testing.assert_array_equal(m[:, [1, 2, 3]], x[:, [1, 2, 3]])
    np.testing.assert_array_equal(mirror_features(m), x)
    s = rng.integers(0, 2, size=(50, 4))
    np.testing.assert_array_equal(mirror_stance(s)[:, 0], s[:, 3])  # LH <- RH
    np.testing.assert_array_equal(mirror_stance(s)[:, 1], s[:, 2])  # LF <- RF
    np.testing.assert_array_equal(mirror_stance(mirror_stance(s)), s)
    # the kinematic relation dg/dt = -w x g of a body-fixed view of a world vector survives the reflection
    w, g = rng.normal(size=3), rng.normal(size=3)
    R = np.diag([-1.0, 1.0, 1.0])
    w_m, g_m = -R @ w, R @ g  # pseudovector, vector
    np.testing.assert_allclose(-np.cross(w_m, g_m), R @ -np.cross(w, g))
    np.testing.assert_allclose(mirror_features(np.r_[g, w][None])[0], np.r_[g_m, w_m])


def test_canonical_frame_puts_the_lateral_axis_first_in_cyclic_order() -> None:
    x = np.arange(12.0).reshape(2, 6)
    np.testing.assert_array_equal(canonical_imu(x, _al(lateral_axis="x")), x)
    np.testing.assert_array_equal(canonical_imu(x, _al(lateral_axis="y"))[0], [1, 2, 0, 4, 5, 3])
    np.testing.assert_array_equal(canonical_imu(x, _al(lateral_axis="z"))[0], [2, 0, 1, 5, 3, 4])
    np.testing.assert_array_equal(canonical_imu(x, _al(mirrored=True))[0], [0, 1, 2, 3, -4, -5])


def test_clock_shifts_invert_and_round_to_the_nearest_sample() -> None:
    al = _al(label_offset_ms=68.0)  # labels 38 ms earlier than canonical
    assert al.clock_offset_ms == pytest.approx(38.0)
    assert al.label_shift(125.0) == 5 and al.label_shift(120.0) == 5 and _al().label_shift(125.0) == 0
    a = np.zeros((40, 4), np.int8)
    a[10:20, 1] = 1
    moved = frame.to_canonical_clock(a, al, 125.0)
    assert np.flatnonzero(moved[:, 1])[[0, -1]].tolist() == [15, 24]  # touchdown and liftoff 5 samples later
    np.testing.assert_array_equal(frame.from_canonical_clock(moved, al, 125.0), a)
    np.testing.assert_array_equal(shift_rows(a, 0), a)
    with pytest.raises(ValueError, match="lateral_axis"):
        _al(lateral_axis="w")


def test_sidecar_round_trip_keeps_the_other_keys(tmp_path: Path) -> None:
    csv = tmp_path / "dog3.csv"
    csv.write_text("epoch,ax\n0,0\n")
    (tmp_path / "dog3.toml").write_text('rate_hz = 100.0\nmass_kg = 28.0\nl0_m = 0.5\n\n[limbs]\nLH = "LH"\nLF = "LF"\n'
                                        'RF = "RF"\nRH = "RH"\n')
    al = _al(lateral_axis="y", mirrored=True, label_offset_ms=41.5, label_offset_se_ms=0.8)
    side = frame.write_sidecar_alignment(csv, al)
    back = frame.read_sidecar_alignment(csv)
    assert back == frame.with_alignment(al, source="sidecar")
    frame.write_sidecar_alignment(csv, frame.with_alignment(al, mirrored=False))  # replaced, not appended
    assert side.read_text().count("[imu]") == 1 and frame.read_sidecar_alignment(csv).mirrored is False
    meta = resolve_metadata(csv)  # the registry accepts and skips the [imu] table
    assert meta.rate_hz == 100.0 and meta.mass_kg == 28.0
    from sledmj.errors import RecordingError

    with pytest.raises(RecordingError, match="published"):
        frame.write_sidecar_alignment(tmp_path / IND1, al)


# ------------------------------------------------------------------ published recordings


@pytest.fixture(scope="module")
def recs(data_dir: Path):
    return load_recording(data_dir / IND1), load_recording(data_dir / IND2)


def test_published_alignment_is_found_and_matches_the_table(recs) -> None:
    ind1, ind2 = recs
    a1, a2 = (frame.measure_alignment(r, bootstrap=50) for r in recs)
    assert (a1.lateral_axis, a2.lateral_axis) == ("x", "x")
    assert a1.mirrored is False and a2.mirrored is True  # Individual 2 under its published (positional) limb reading
    assert a1.how["mirrored"]["sign_agreement"] == 1.0 and a2.how["mirrored"]["sign_agreement"] >= 0.95
    assert a1.label_offset_ms == pytest.approx(a1.reference_offset_ms, abs=0.05)  # the canonical clock is Individual 1's
    assert 60 < a2.label_offset_ms < 72 and 0 < a2.label_offset_se_ms < 3  # issue 16: a peak ~69 ms after touchdown
    assert a2.label_shift(ind2.measured_rate_hz) == 5
    for rec, measured in zip(recs, (a1, a2)):
        stored = frame.recording_alignment(rec)
        assert stored.source == "published"
        assert (stored.lateral_axis, stored.mirrored) == (measured.lateral_axis, measured.mirrored)
        assert stored.label_offset_ms == pytest.approx(measured.label_offset_ms, abs=0.01)
    # with the header's limb reading Individual 2 is not mirrored against Individual 1's frame
    header = load_recording(ind2.path, limb_mapping="header")
    assert frame.measure_alignment(header, bootstrap=0).mirrored is False


def test_a_mirrored_and_delayed_copy_is_measured_back(recs, tmp_path: Path) -> None:
    """Individual 1 with its IMU mirrored across x and its labels moved 4 samples (33 ms) earlier."""
    import dataclasses

    ind1, _ = recs
    imu = np.hstack([ind1.accel_g, ind1.gyro_dps])
    m = mirror_features(imu)
    stance = shift_rows(ind1.stance, -4)
    copy = dataclasses.replace(ind1, path=tmp_path / "copy.csv", accel_g=m[:, :3], gyro_dps=m[:, 3:], stance=stance)
    al = frame.measure_alignment(copy, bootstrap=30)
    assert al.mirrored is True and al.lateral_axis == "x"
    period = 1000.0 / ind1.measured_rate_hz
    assert al.clock_offset_ms == pytest.approx(4 * period, abs=1.5)
    assert al.label_shift(ind1.measured_rate_hz) == 4


def test_align_cli(data_dir: Path, tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "sledmj.imu", "align", IND2, "--json", "--bootstrap", "20", "--data",
                           str(data_dir)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert {"lateral_axis", "mirrored", "label_offset_ms", "label_offset_se_ms", "how"} <= set(out)
    assert out["mirrored"] is True and out["stored"]["source"] == "published"
    assert {"lateral_axis", "label_offset", "mirrored"} <= set(out["how"])
    refused = subprocess.run([sys.executable, "-m", "sledmj.imu", "align", IND2, "--write", "--bootstrap", "0", "--data",
                              str(data_dir)], capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and refused.stderr.startswith("error: ") and "published" in refused.stderr
    # a user's own copy: --write stores the [imu] table in its sidecar, and the next read uses it
    own = tmp_path / "dog.csv"
    lines = (data_dir / IND2).read_text().splitlines(keepends=True)
    own.write_text("".join(lines[:-10]))  # another file (checksum), same dog
    args = ["--rate-hz", "125", "--mass-kg", "25", "--l0-m", "0.48", "--limbs", "RF=LF,LF=RF,RH=LH,LH=RH"]
    done = subprocess.run([sys.executable, "-m", "sledmj.imu", "align", str(own), "--write", "--bootstrap", "0", *args],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    rec = load_recording(own, metadata=resolve_metadata(own, rate_hz=125, mass_kg=25, l0_m=0.48,
                                                        limb_mapping={"RF": "LF", "LF": "RF", "RH": "LH", "LH": "RH"}))
    stored = frame.recording_alignment(rec)
    assert stored.source == "sidecar" and stored.mirrored is True
