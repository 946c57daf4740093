"""Loading recordings: the published format, metadata sources, and every kind of bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import synthetic

from sledmj.data import load_recording, resolve_metadata
from sledmj.data.registry import MIRRORED_MAPPING, RecordingMetadata, parse_limbs_option
from sledmj.errors import RecordingError
from sledmj.cli.stats import main as stats_main

IND1 = "Individual_1_GX010290_120_Hz.csv"
IND2 = "Individual_2_GX010293_125_Hz.csv"


def test_synthetic_recording_round_trip(tmp_path: Path) -> None:
    syn, path = synthetic.write_standard(tmp_path)
    rec = load_recording(path)
    assert rec.metadata.name == "Synthetic dog" and rec.rate_hz == 120.0
    assert rec.n_samples == syn.n_samples
    np.testing.assert_array_equal(rec.stance, syn.stance)  # LH, LF, RF, RH regardless of header order
    assert rec.force_zero_n == pytest.approx(-16.0, abs=1e-12)
    mg = 30.0 * 9.81
    np.testing.assert_allclose(rec.tension, 40.0 * syn.stance.sum(axis=1) / mg, atol=1e-12)
    assert rec.accel_g.shape == (syn.n_samples, 3) and rec.gyro_dps.shape == (syn.n_samples, 3)
    assert rec.time_s[0] == 0.0 and rec.time_s[1] == pytest.approx(0.008)
    assert rec.measured_rate_hz == pytest.approx(120.0, rel=1e-3)
    assert rec.metadata.time_unit_s == pytest.approx(math.sqrt(0.5 / 9.81))
    assert not rec.stance.flags.writeable


def test_no_trailing_comma_and_registry_by_name(tmp_path: Path) -> None:
    syn = synthetic.standard()
    path = syn.write(tmp_path / IND1, trailing_comma=False)
    rec = load_recording(path)
    assert (rec.metadata.name, rec.rate_hz, rec.metadata.mass_kg, rec.metadata.l0_m) == ("Individual 1", 120.0, 30.0, 0.5)
    np.testing.assert_array_equal(rec.stance, syn.stance)


def test_individual_2_is_read_mirrored_by_default(tmp_path: Path) -> None:
    syn = synthetic.standard(rate_hz=125.0)  # the rate of the file it stands in for
    path = syn.write(tmp_path / IND2, mirrored_header=True, trailing_comma=False)
    rec = load_recording(path)
    assert rec.metadata.mirrored and rec.rate_hz == 125.0 and rec.metadata.mass_kg == 25.0
    np.testing.assert_array_equal(rec.stance, syn.stance)  # positional reading = the true limbs
    by_header = load_recording(path, limb_mapping="header")
    np.testing.assert_array_equal(by_header.stance, syn.stance[:, [3, 2, 1, 0]])  # left/right swapped


def test_sidecar_and_keyword_metadata(tmp_path: Path) -> None:
    syn, path = synthetic.write_standard(tmp_path, sidecar={**synthetic.SIDECAR, "limbs": {"LH": "RH", "LF": "RF", "RF": "LF", "RH": "LH"}})
    meta = resolve_metadata(path)
    assert dict(meta.limb_mapping) == dict(MIRRORED_MAPPING)
    meta = resolve_metadata(path, rate_hz=100.0, limb_mapping="header")
    assert meta.rate_hz == 100.0 and meta.mirrored is False
    assert parse_limbs_option("LH=LH,LF=LF,RF=RF,RH=RH") == {"LH": "LH", "LF": "LF", "RF": "RF", "RH": "RH"}
    with pytest.raises(RecordingError, match="limb mapping"):
        RecordingMetadata(name="x", key="x", rate_hz=1, mass_kg=1, l0_m=1, limb_mapping={"LH": "a"})
    with pytest.raises(RecordingError, match="rate_hz"):
        RecordingMetadata(name="x", key="x", rate_hz=-1, mass_kg=1, l0_m=1)


def _rewrite(path: Path, edit) -> Path:
    lines = path.read_text().splitlines()
    path.write_text("\n".join(edit(lines)) + "\n")
    return path


def _cell(lines: list[str], line: int, column: str, value: str) -> list[str]:
    header = lines[0].split(",")
    cells = lines[line - 1].split(",")
    cells[header.index(column)] = value
    lines[line - 1] = ",".join(cells)
    return lines


BAD_INPUTS = {
    "missing stance column": (lambda ls: [",".join(c for c in l.split(",")[:15]) + "," for l in ls], "missing column 'RH'"),
    "misspelt stance column": (lambda ls: [ls[0].replace(",RH,", ",RHH,")] + ls[1:], "missing column 'RH' (did you mean 'RHH'?)"),
    "wrong-case stance": (lambda ls: [ls[0].replace(",RF,", ",rf,")] + ls[1:], "missing column 'RF' (did you mean 'rf'?)"),
    "wrong-case force": (lambda ls: [ls[0].replace(",force,", ",FORCE,")] + ls[1:], "missing column 'force' (did you mean 'FORCE'?)"),
    "stance value 2": (lambda ls: _cell(ls, 10, "LF", "2"), "column 'LF', line 10: stance must be 0 or 1, got 2"),
    "stance value 0.5": (lambda ls: _cell(ls, 7, "RH", "0.5"), "column 'RH', line 7: stance must be 0 or 1, got 0.5"),
    "duplicated epoch": (lambda ls: _cell(ls, 6, "epoch", ls[4].split(",")[0]), "column 'epoch', line 6: duplicated time"),
    "epoch backwards": (lambda ls: _cell(ls, 9, "epoch", "1670359906000.00"), "column 'epoch', line 9: time goes backwards"),
    "NaN force": (lambda ls: _cell(ls, 12, "force", "NaN"), "column 'force', line 12: 'NaN' is not a finite number"),
    "empty stance cell": (lambda ls: _cell(ls, 20, "LH", ""), "column 'LH', line 20: empty cell"),
    "empty IMU cell": (lambda ls: _cell(ls, 21, "gx", " "), "column 'gx', line 21: empty cell"),
    "text in a number": (lambda ls: _cell(ls, 30, "ax", "abc"), "column 'ax', line 30: not a number"),
    "ragged row": (lambda ls: ls[:40] + [ls[40] + ",1,2"] + ls[41:], "line 41 has 19 cells, the header has 17"),
    "header only": (lambda ls: ls[:1], "header only"),
    "empty file": (lambda ls: [], "the file is empty"),
    "no complete stride": (lambda ls: ls[:30], "no complete stride"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input_is_one_clear_error(tmp_path: Path, case: str, capsys: pytest.CaptureFixture[str]) -> None:
    from sledmj.data.strides import segment

    edit, expected = BAD_INPUTS[case]
    _, path = synthetic.write_standard(tmp_path)
    _rewrite(path, edit)
    with pytest.raises(RecordingError) as info:
        segment(load_recording(path))
    message = str(info.value)
    assert str(path) in message and expected in message and "\n" not in message
    assert stats_main([str(path)]) == 2  # the CLI: one line on stderr, exit 2, no traceback
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and expected in err


def test_unknown_file_without_metadata(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    syn = synthetic.standard()
    path = syn.write(tmp_path / "mystery.csv")
    with pytest.raises(RecordingError, match=r"mystery.csv: unknown recording and no metadata.*--rate-hz.*mystery.toml"):
        load_recording(path)
    assert stats_main([str(path)]) == 2
    assert "unknown recording" in capsys.readouterr().err
    assert stats_main([str(path), "--rate-hz", "120", "--mass-kg", "30", "--l0-m", "0.5", "--json"]) == 0


def test_missing_file_and_bad_sidecar(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="no such file"):
        load_recording(tmp_path / "absent.csv", metadata=RecordingMetadata(name="a", key="a", rate_hz=1, mass_kg=1, l0_m=1))
    syn = synthetic.standard()
    path = syn.write(tmp_path / "x.csv")
    path.with_suffix(".toml").write_text("rate_hz = 120\nmass = 3\n")
    with pytest.raises(RecordingError, match=r"x.toml: unknown key\(s\) mass"):
        load_recording(path)
    path.with_suffix(".toml").write_text("rate_hz = [\n")
    with pytest.raises(RecordingError, match="not valid TOML"):
        load_recording(path)


def test_published_recordings(data_dir: Path) -> None:
    r1 = load_recording(data_dir / IND1)
    r2 = load_recording(data_dir / IND2)
    assert (r1.n_samples, r2.n_samples) == (8448, 9576)
    assert r1.measured_rate_hz == pytest.approx(120.0, rel=1e-4) and r2.measured_rate_hz == pytest.approx(125.0, rel=1e-4)
    assert r1.force_zero_n == pytest.approx(-16.083, abs=1e-3) and r2.force_zero_n == pytest.approx(225.290, abs=1e-3)
    assert r1.metadata.mirrored is False and r2.metadata.mirrored is True
    # Individual 2's positional reading: the anatomical LH is the column the header calls RH.
    raw = np.genfromtxt(data_dir / IND2, delimiter=",", skip_header=1)
    np.testing.assert_array_equal(r2.stance[:, 0], raw[:, 14])  # 15th column, header "RH", published order "LH"
    assert r1.tension.max() == pytest.approx((128.75145511 + 16.08341847) / (30 * 9.81), rel=1e-9)


def test_a_rate_the_time_column_contradicts_is_refused_naming_both(tmp_path: Path, capsys) -> None:
    _, path = synthetic.write_standard(tmp_path)  # 120 Hz, by its sidecar and by its epoch column
    with pytest.raises(RecordingError, match=r"read as 1000 Hz, but its time column 'epoch' .* 120\.0 Hz"):
        load_recording(path, metadata=resolve_metadata(path, rate_hz=1000.0))
    before = path.read_bytes()
    assert stats_main([str(path), "--rate-hz", "1000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "1000 Hz" in err[0] and "120.0 Hz" in err[0] and "--rate-hz 120" in err[0]
    assert path.read_bytes() == before
    assert load_recording(path, metadata=resolve_metadata(path, rate_hz=121.0)).rate_hz == 121.0  # within 2 %
