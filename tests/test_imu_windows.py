"""IMU windowing: standardisation, contiguous blocks, windows and stitching on synthetic signals (no torch)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from sledmj.imu.windows import (
    CHANNELS,
    Block,
    Standardiser,
    cut_windows,
    samples_for,
    split_blocks,
    stitch,
    window_starts,
)


def _imu(n: int = 500, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scale = np.array([1.0, 2.0, 0.5, 150.0, 90.0, 60.0])
    offset = np.array([0.1, -1.0, 0.3, -3.0, 6.0, -2.0])
    return offset + scale * rng.standard_normal((n, 6))


def test_standardiser_gives_zero_mean_unit_sd_per_channel() -> None:
    imu = _imu()
    st = Standardiser.fit(imu)
    z = st.apply(imu)
    assert z.dtype == np.float32 and z.shape == imu.shape
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=1e-5)
    np.testing.assert_allclose(z.std(axis=0), 1.0, atol=1e-5)
    # known answer: a channel 3 + 2 sin has mean 3 and SD 2 / sqrt(2) over whole periods
    t = np.arange(1000) / 1000.0
    x = np.tile(3.0 + 2.0 * np.sin(2 * np.pi * 10 * t)[:, None], (1, 6))
    st = Standardiser.fit(x)
    np.testing.assert_allclose(st.mean, 3.0, atol=1e-12)
    np.testing.assert_allclose(st.std, np.sqrt(2.0), rtol=1e-9)
    assert set(st.to_json()) == {"mean", "std"}


def test_standardisation_is_per_recording_so_mount_offset_and_gain_cancel() -> None:
    imu = _imu()
    other = 5.0 + 3.0 * imu  # another harness: offset and gain differ
    np.testing.assert_allclose(Standardiser.fit(other).apply(other), Standardiser.fit(imu).apply(imu), atol=1e-5)


@pytest.mark.parametrize("bad", [np.zeros((10, 5)), np.zeros((1, 6)), np.full((10, 6), np.nan), np.zeros(6)])
def test_standardiser_rejects_bad_shapes_and_values(bad: np.ndarray) -> None:
    with pytest.raises(ValueError):
        Standardiser.fit(bad)


def test_constant_channel_is_refused_by_name() -> None:
    imu = _imu()
    imu[:, 4] = 1.0
    with pytest.raises(ValueError, match="gy"):
        Standardiser.fit(imu)


def test_channels_are_the_six_imu_columns() -> None:
    assert CHANNELS == ("ax", "ay", "az", "gx", "gy", "gz")


def test_samples_for_uses_the_rate() -> None:
    assert samples_for(2.0, 120.0) == 240
    assert samples_for(2.0, 125.0) == 250
    assert samples_for(0.001, 120.0) == 1
    with pytest.raises(ValueError):
        samples_for(0.0, 120.0)


def test_split_blocks_are_contiguous_disjoint_and_guarded() -> None:
    train, test = split_blocks(1000, 0.45, guard=10)
    assert (test.start, test.stop) == (550, 1000)
    assert (train.start, train.stop) == (0, 540)
    assert not train.overlaps(test) and test.start - train.stop == 10
    train, test = split_blocks(1000, 0.3, test_at="start", guard=5)
    assert (test.start, test.stop) == (0, 300) and (train.start, train.stop) == (305, 1000)
    for bad in [dict(test_fraction=0.0), dict(test_fraction=1.0), dict(test_fraction=0.5, test_at="middle"),
                dict(test_fraction=0.5, guard=-1), dict(test_fraction=0.5, guard=600)]:
        with pytest.raises(ValueError):
            split_blocks(1000, **bad)


def test_block_parse_and_checks() -> None:
    assert Block.parse("100:200", 1000) == Block(100, 200)
    assert Block.parse("-300:", 1000) == Block(700, 1000)
    assert Block.parse(":50", 1000) == Block(0, 50)
    assert len(Block(3, 10)) == 7 and Block(3, 10).slice == slice(3, 10)
    assert Block(0, 10).overlaps(Block(9, 20)) and not Block(0, 10).overlaps(Block(10, 20))
    for text in ["1:2:3", "abc", "500:100"]:
        with pytest.raises(ValueError):
            Block.parse(text, 1000)


@pytest.mark.parametrize("length,hop", [(50, 50), (50, 20), (64, 17), (7, 1)])
def test_windows_cover_the_block_and_stay_inside_it(length: int, hop: int) -> None:
    block = Block(123, 611)
    starts = window_starts(block, length, hop)
    assert starts[0] == block.start and starts[-1] + length == block.stop
    assert (starts >= block.start).all() and (starts + length <= block.stop).all()
    assert (np.diff(starts) <= hop).all() and (np.diff(starts) > 0).all()
    covered = np.zeros(1000, dtype=bool)
    for s in starts:
        covered[s : s + length] = True
    assert covered[block.slice].all() and not covered[: block.start].any() and not covered[block.stop :].any()


def test_a_block_shorter_than_a_window_gives_one_window_of_its_length() -> None:
    starts = window_starts(Block(10, 40), 100, 50)
    assert starts.tolist() == [10]


def test_cut_then_stitch_is_the_identity_with_and_without_crop() -> None:
    x = np.sin(np.arange(1000.0))[:, None] * np.arange(1, 5)[None, :]
    block = Block(37, 903)
    for length, hop, crop in [(64, 64, 0), (64, 32, 0), (64, 40, 12), (100, 60, 20)]:
        starts = window_starts(block, length, hop)
        w = cut_windows(x, starts, length)
        assert w.shape == (len(starts), length, 4)
        np.testing.assert_array_equal(w[1], x[starts[1] : starts[1] + length])
        np.testing.assert_allclose(stitch(w, starts, block, crop=crop), x[block.slice], atol=1e-12)


def test_stitch_averages_overlaps_and_crops_window_edges() -> None:
    block = Block(0, 12)
    starts = np.array([0, 4])
    w = np.stack([np.full((8, 1), 1.0), np.full((8, 1), 3.0)])
    plain = stitch(w, starts, block)[:, 0]
    np.testing.assert_array_equal(plain, [1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3])
    cropped = stitch(w, starts, block, crop=2)[:, 0]  # window 0 keeps 0..5, window 1 keeps 6..11
    np.testing.assert_array_equal(cropped, [1, 1, 1, 1, 1, 1, 3, 3, 3, 3, 3, 3])
    with pytest.raises(ValueError, match="uncovered"):
        stitch(np.ones((2, 4, 1)), np.array([0, 8]), Block(0, 12))  # samples 4-7 in no window


def test_cut_windows_refuses_to_leave_the_array() -> None:
    with pytest.raises(ValueError):
        cut_windows(np.zeros((100, 6)), np.array([90]), 20)


def test_numpy_side_of_sledmj_imu_imports_without_torch() -> None:
    code = (
        "import sys; import sledmj.imu, sledmj.imu.windows, sledmj.imu.metrics, sledmj.imu.labels; "
        "assert 'torch' not in sys.modules, 'torch was imported'"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
