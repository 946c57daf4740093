"""Label delay against the IMU (sledmj.imu.alignment) on synthetic recordings with a known label clock (no torch)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sledmj.imu.alignment import LabelClock, fit_label_clock, label_delay, to_label_clock

RATE = 120.0


def _synthetic(delay, n: int = 7200, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """IMU with a fixed response to each true footfall event, and labels whose events sit ``delay(t)`` samples later.

    Four limbs step every ~36 samples (stance ~12), at random sub-sample times. Each touchdown
    adds a damped oscillation starting at its true time, each liftoff a smaller one (per-channel
    gains fixed), plus noise. A label event at true time ``e`` (samples) is written at
    ``e + delay(e / RATE)``: the sample from which the label reads stance (or swing) is the first
    at or after it.
    """
    rng = np.random.default_rng(seed)
    k = np.arange(n, dtype=float)
    imu = 0.05 * rng.standard_normal((n, 6))
    stance = np.zeros((n, 4), np.int8)
    g_td, g_lo = rng.normal(0, 1, 6), rng.normal(0, 0.5, 6)
    for limb in range(4):
        t = 10.0 + 9.0 * limb + rng.uniform(0, 1)
        while t < n - 60:
            td, lo = t, t + 12.0 + rng.uniform(-1.5, 1.5)
            for e, gains in ((td, g_td), (lo, g_lo)):
                u = k - e
                resp = np.where(u >= 0, np.exp(-np.clip(u, 0, None) / 2.0) * np.sin(np.clip(u, 0, None) * 1.3 + 0.4), 0.0)
                imu += resp[:, None] * gains[None, :]
            a = int(np.ceil(td + delay(td / RATE)))
            b = int(np.ceil(lo + delay(lo / RATE)))
            stance[a:b, limb] = 1
            t += 36.0 + rng.uniform(-2, 2)
    return imu, stance


def test_a_drifting_label_clock_is_measured() -> None:
    # labels later by 0 at the start, growing to +1 sample at the end (60 s): 1/7200 -> ~139 ppm
    imu, stance = _synthetic(lambda t: t / 60.0)
    prof = label_delay(imu, stance, rate_hz=RATE, segments=6, bootstrap=50)
    d = np.array([[s.delay[k] for k in ("touchdown", "liftoff")] for s in prof.segments])
    centres = np.array([s.centre_s for s in prof.segments])
    expected = centres / 60.0 - np.mean(centres / 60.0)  # relative to the recording's average
    np.testing.assert_allclose(d, np.repeat(expected[:, None], 2, axis=1), atol=0.12)
    assert np.all(np.diff(d.mean(axis=1)) > 0), "delays must grow along the recording"
    # linear interpolation on the sample grid biases single delays by up to ~0.07 samples (module docstring)
    assert prof.drift_ppm == pytest.approx(1e6 / 7200, rel=0.2)
    assert prof.drift_ms_per_min == pytest.approx(1000.0 / RATE, rel=0.2)  # 1 sample per minute
    assert prof.span_samples == pytest.approx(np.ptp(expected), abs=0.25)
    for s in prof.segments:
        assert all(0 < s.delay_se[k] < 0.15 for k in ("touchdown", "liftoff"))
        assert all(s.correlation[k] > 0.9 for k in ("touchdown", "liftoff"))
        assert s.delay_ms["touchdown"] == pytest.approx(s.delay["touchdown"] * 1000 / RATE)


def test_labels_in_step_with_the_imu_show_no_drift() -> None:
    imu, stance = _synthetic(lambda t: 0.3)  # a constant offset is invisible by design
    prof = label_delay(imu, stance, rate_hz=RATE, segments=6, bootstrap=0)
    d = np.array([s.delay[k] for s in prof.segments for k in ("touchdown", "liftoff")])
    assert np.abs(d).max() < 0.1
    assert abs(prof.drift_ppm) < 15
    assert all(np.isnan(s.delay_se["touchdown"]) for s in prof.segments)  # no bootstrap asked


def test_a_step_in_the_label_clock_shows_as_two_levels() -> None:
    imu, stance = _synthetic(lambda t: 0.0 if t < 30 else 0.6)
    prof = label_delay(imu, stance, rate_hz=RATE, segments=4, bootstrap=0)
    d = [np.mean([s.delay[k] for k in ("touchdown", "liftoff")]) for s in prof.segments]
    assert d[1] - d[0] == pytest.approx(0.0, abs=0.12) and d[3] - d[2] == pytest.approx(0.0, abs=0.12)
    assert d[2] - d[1] == pytest.approx(0.6, abs=0.15)


def test_label_clock_fitted_on_a_block_extrapolates_the_drift() -> None:
    imu, stance = _synthetic(lambda t: t / 60.0)
    clock = fit_label_clock(imu, stance, rate_hz=RATE, start=0, stop=4000)
    assert clock.fitted_on == (0, 4000)
    assert clock.slope == pytest.approx(1 / 60.0, rel=0.25)  # samples per second
    # relative to the block's own average alignment: zero near the block's middle
    assert clock.delay_at(2000) == pytest.approx(0.0, abs=0.1)
    assert clock.to_json()["drift_ppm"] == pytest.approx(clock.slope / RATE * 1e6)


def test_to_label_clock_delays_probabilities() -> None:
    p = np.zeros((20, 4))
    p[5:10] = 1.0
    one = LabelClock(intercept=1.0, slope=0.0, fitted_on=(0, 20), rate_hz=RATE)
    q = to_label_clock(p, one, start=100)
    np.testing.assert_allclose(q[1:], p[:-1])  # one sample later
    half = to_label_clock(p, LabelClock(intercept=0.5, slope=0.0, fitted_on=(0, 20), rate_hz=RATE), start=0)
    assert half[5, 0] == pytest.approx(0.5) and half[10, 0] == pytest.approx(0.5) and half[7, 0] == 1.0


@pytest.mark.parametrize(
    "imu, stance, message",
    [(np.zeros((100, 5)), np.zeros((100, 4)), "need an"), (np.zeros((100, 6)), np.zeros((90, 4)), "need an")],
)
def test_bad_shapes_are_refused(imu, stance, message) -> None:
    with pytest.raises(ValueError, match=message):
        label_delay(imu + np.random.default_rng(0).normal(size=imu.shape), stance, rate_hz=RATE)


def test_too_few_events_and_too_few_segments_are_refused() -> None:
    imu, stance = _synthetic(lambda t: 0.0, n=1200)
    with pytest.raises(ValueError, match="too few"):
        label_delay(imu, stance, rate_hz=RATE, min_events=200)
    with pytest.raises(ValueError, match="segments must be"):
        label_delay(imu, stance, rate_hz=RATE, segments=1)


def test_delay_command_on_a_published_recording_needs_no_torch(data_dir) -> None:
    code = ("import sys; from sledmj.cli.imu import main; rc = main(sys.argv[1:]); "
            "assert 'torch' not in sys.modules, 'delay imported torch'; raise SystemExit(rc)")
    out = subprocess.run(
        [sys.executable, "-c", code, "delay", "Individual_1_GX010290_120_Hz.csv", "--data", str(data_dir), "--json"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    prof = json.loads(out.stdout)["video_labels"]
    assert len(prof["segments"]) == 6
    # measured, not asserted from the paper: the published labels of Individual 1 drift later against
    # the IMU by ~0.9 samples over the recording (README); a drift of under 40 ppm would mean in step
    assert prof["drift_ppm"] > 40


def test_delay_plot_is_written_and_an_unwritable_one_is_one_line(data_dir, tmp_path, capsys) -> None:
    from sledmj.cli.imu import main

    out = tmp_path / "new" / "delay.png"
    args = ["delay", "Individual_1_GX010290_120_Hz.csv", "--data", str(data_dir), "--segments", "3"]
    assert main([*args, "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.parent.glob(".*.tmp"))  # written atomically, no temporary left
    capsys.readouterr()
    assert main([*args, "--plot", "/proc/nope/delay.png"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: /proc/nope/delay.png: cannot write (No such file or directory: /proc/nope)"]
