"""IMU inputs for the stance model: features, per-recording standardisation, time blocks, windows.

Features (``(n, 6)``, in :data:`CHANNELS` order): the harness accelerometer ``ax, ay, az`` (g) and
gyroscope ``gx, gy, gz`` (deg/s), each standardised with its own recording's mean and standard
deviation (:class:`Standardiser`). Standardising per recording removes the mounting offset and
scale of each harness without using any label, so it is applied the same way to the recording
a model is trained on and to a recording it has never seen.

Sample times come from ``epoch``: window lengths are given in seconds and turned into samples
with the recording's measured rate (:func:`samples_for`), and timing errors are read off the
epoch clock, not off sample counts.

Splits are contiguous time blocks (:class:`Block`, half-open sample ranges). Training windows
are cut inside the training block only and evaluation windows inside the evaluated block only
(:func:`window_starts`), so no sample of one block is ever seen while working on the other;
:func:`split_blocks` leaves a guard gap between them. :func:`stitch` puts overlapping window
predictions back together (mean over the central, un-cropped parts), so a whole recording is
predicted as one batch of windows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sledmj.data.recording import Recording

CHANNELS: tuple[str, ...] = ("ax", "ay", "az", "gx", "gy", "gz")
"""The six IMU input channels, in feature-column order."""

MIN_STD = 1e-9
"""A channel whose standard deviation is below this is constant: standardising it is refused."""


@dataclass(frozen=True)
class Standardiser:
    """Per-channel ``(x - mean) / std`` for the :data:`CHANNELS` of one recording.

    Attributes:
        mean: ``(6,)`` channel means (g, g, g, deg/s, deg/s, deg/s).
        std: ``(6,)`` channel standard deviations, same units, all > 0.
    """

    mean: tuple[float, ...]
    std: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.mean) != len(CHANNELS) or len(self.std) != len(CHANNELS):
            raise ValueError(f"a standardiser needs {len(CHANNELS)} means and standard deviations")
        for name, s in zip(CHANNELS, self.std):
            if not (math.isfinite(s) and s > MIN_STD):
                raise ValueError(f"channel {name}: standard deviation must be positive and finite, got {s!r}")

    @classmethod
    def fit(cls, imu: np.ndarray, *, source: str = "IMU") -> Standardiser:
        """Mean and standard deviation of each column of an ``(n, 6)`` array."""
        imu = _check_imu(imu, source)
        std = imu.std(axis=0)
        flat = [CHANNELS[j] for j in np.flatnonzero(~(std > MIN_STD))]
        if flat:
            raise ValueError(f"{source}: channel(s) {', '.join(flat)} are constant; a stance model cannot use them")
        return cls(mean=tuple(float(v) for v in imu.mean(axis=0)), std=tuple(float(v) for v in std))

    def apply(self, imu: np.ndarray) -> np.ndarray:
        """``(n, 6)`` standardised copy (float32)."""
        imu = _check_imu(imu, "IMU")
        return ((imu - np.asarray(self.mean)) / np.asarray(self.std)).astype(np.float32)

    def to_json(self) -> dict[str, list[float]]:
        return {"mean": list(self.mean), "std": list(self.std)}


def _check_imu(imu: np.ndarray, source: str) -> np.ndarray:
    imu = np.asarray(imu, dtype=float)
    if imu.ndim != 2 or imu.shape[1] != len(CHANNELS):
        raise ValueError(f"{source}: IMU array must have shape (n, {len(CHANNELS)}), got {imu.shape}")
    if imu.shape[0] < 2:
        raise ValueError(f"{source}: needs at least two IMU samples, got {imu.shape[0]}")
    if not np.isfinite(imu).all():
        raise ValueError(f"{source}: IMU values must be finite")
    return imu


def imu_matrix(recording: Recording) -> np.ndarray:
    """``(n, 6)`` raw ``ax, ay, az, gx, gy, gz`` of a recording.

    Raises:
        ValueError: the recording has no IMU columns.
    """
    if recording.accel_g is None or recording.gyro_dps is None:
        raise ValueError(f"{recording.path}: no IMU columns ({', '.join(CHANNELS)}); the stance model needs all six")
    return np.hstack([recording.accel_g, recording.gyro_dps])


def features(recording: Recording) -> np.ndarray:
    """``(n, 6)`` float32 IMU features of a recording, standardised with its own statistics."""
    imu = imu_matrix(recording)
    return Standardiser.fit(imu, source=str(recording.path)).apply(imu)


def samples_for(seconds: float, rate_hz: float) -> int:
    """Number of samples (at least 1) spanning ``seconds`` at ``rate_hz`` (nearest integer)."""
    if not (seconds > 0 and rate_hz > 0):
        raise ValueError(f"seconds and rate must be positive, got {seconds!r} s at {rate_hz!r} Hz")
    return max(1, round(seconds * rate_hz))


# ------------------------------------------------------------------------- blocks


@dataclass(frozen=True)
class Block:
    """A contiguous half-open range ``[start, stop)`` of samples."""

    start: int
    stop: int

    def __post_init__(self) -> None:
        if not (0 <= self.start < self.stop):
            raise ValueError(f"a block needs 0 <= start < stop, got [{self.start}, {self.stop})")

    def __len__(self) -> int:
        return self.stop - self.start

    @property
    def slice(self) -> slice:
        return slice(self.start, self.stop)

    def overlaps(self, other: Block) -> bool:
        return self.start < other.stop and other.start < self.stop

    def to_json(self) -> list[int]:
        return [self.start, self.stop]

    @classmethod
    def parse(cls, text: str, n: int) -> Block:
        """``"START:STOP"`` in samples (either may be empty; negative counts from the end)."""
        parts = text.split(":")
        if len(parts) != 2:
            raise ValueError(f"block {text!r}: expected START:STOP in samples, e.g. 4600:8448 or -3800:")
        a, b = (int(p) if p.strip() else None for p in parts)
        start, stop, _ = slice(a, b).indices(n)
        return cls(start, stop)


def split_blocks(n: int, test_fraction: float, *, test_at: str = "end", guard: int = 0) -> tuple[Block, Block]:
    """``(train, test)`` contiguous blocks of ``n`` samples, ``guard`` samples apart.

    The test block is the last (``test_at="end"``) or first (``"start"``) ``test_fraction`` of the
    recording; the guard gap is taken from the training side and belongs to neither block.
    """
    if not 0.0 < test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction!r}")
    if guard < 0:
        raise ValueError(f"guard must be >= 0 samples, got {guard!r}")
    n_test = round(n * test_fraction)
    n_train = n - n_test - guard
    if n_test < 1 or n_train < 1:
        raise ValueError(f"{n} samples are too few for a test fraction {test_fraction} and a guard of {guard}")
    if test_at == "end":
        return Block(0, n_train), Block(n - n_test, n)
    if test_at == "start":
        return Block(n_test + guard, n), Block(0, n_test)
    raise ValueError(f"test_at must be 'end' or 'start', got {test_at!r}")


# ------------------------------------------------------------------------ windows


def window_starts(block: Block, length: int, hop: int) -> np.ndarray:
    """Starts of windows of ``length`` samples, ``hop`` apart, covering ``block`` and inside it.

    The last window is moved back to end exactly at ``block.stop``, so every sample of the block
    is covered and none outside it is. A block shorter than ``length`` gives one window of the
    block's own length (see :func:`window_length`).
    """
    if length < 1 or hop < 1:
        raise ValueError(f"window length and hop must be >= 1, got {length}, {hop}")
    length = window_length(block, length)
    last = block.stop - length
    starts = list(range(block.start, last + 1, hop))
    if starts[-1] != last:
        starts.append(last)
    return np.asarray(starts, dtype=int)


def window_length(block: Block, length: int) -> int:
    """The window length actually used in ``block``: ``length``, or the block length if shorter."""
    return min(length, len(block))


def cut_windows(x: np.ndarray, starts: np.ndarray, length: int) -> np.ndarray:
    """``(k, length, ...)`` windows ``x[s : s + length]`` for each start ``s`` (a copy)."""
    x = np.asarray(x)
    if len(starts) and (starts.min() < 0 or starts.max() + length > x.shape[0]):
        raise ValueError(f"windows of {length} samples at starts {starts.min()}..{starts.max()} leave the array of {x.shape[0]}")
    idx = np.asarray(starts)[:, None] + np.arange(length)[None, :]
    return x[idx]


def stitch(windows: np.ndarray, starts: np.ndarray, block: Block, *, crop: int = 0) -> np.ndarray:
    """Average overlapping window values back onto the samples of ``block``.

    Args:
        windows: ``(k, length, ...)`` values per window sample (e.g. stance probabilities).
        starts: ``(k,)`` absolute start sample of each window (from :func:`window_starts`).
        block: the block the windows cover.
        crop: samples dropped at each end of a window before averaging (a recurrent model is
            least sure near its window edges), except where that would leave a block sample
            uncovered: at the block's own ends nothing is cropped.

    Returns:
        ``(len(block), ...)`` mean over the windows covering each sample.
    """
    windows = np.asarray(windows, dtype=float)
    k, length = windows.shape[:2]
    if len(starts) != k:
        raise ValueError(f"{k} windows but {len(starts)} starts")
    if crop < 0 or 2 * crop >= length:
        raise ValueError(f"crop must be in [0, length/2), got {crop} for windows of {length}")
    total = np.zeros((len(block), *windows.shape[2:]))
    count = np.zeros(len(block))
    for w, s in zip(windows, starts):
        a = 0 if s == block.start else crop
        b = length if s + length == block.stop else length - crop
        lo, hi = s - block.start + a, s - block.start + b
        total[lo:hi] += w[a:b]
        count[lo:hi] += 1
    if (count == 0).any():
        raise ValueError(f"windows leave {int((count == 0).sum())} sample(s) of the block uncovered; lower crop or hop")
    return total / count.reshape(-1, *([1] * (windows.ndim - 2)))
