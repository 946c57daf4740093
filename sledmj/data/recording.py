"""Read one recording in the published CSV format into a typed, validated :class:`Recording`.

Columns (see the data README): ``epoch`` (ms), ``ax, ay, az`` (g), ``gx, gy, gz`` (deg/s),
``load, offset, error``, ``force`` (N, not zeroed), ``frame``, and four stance columns (1 = foot on
the ground). Required: ``epoch``, ``force`` and the four stance columns named by the limb mapping;
the IMU channels and ``frame`` are read when present. A trailing comma on every line (an empty,
nameless last column, as in Individual 1) is accepted.

The nominal rate (the registry's, the sidecar's or ``--rate-hz``) must agree with the ``epoch``
column's mean rate to :data:`RATE_TOLERANCE` (2 %; the published files agree to 0.003 %), else
the file is refused naming both rates.

Force zero: the tugline rests at a slack level that is not zero. The slack level is estimated as
a low percentile of the whole ``force`` column, the 5th by default: the line goes slack in every
aerial phase (~15-25 % of the samples), so the 5th percentile lies inside that slack band, while
it stays clear of the handful of negative spikes after a release (the 0-1st percentiles sit
1-1.5 N below the band). On the published files it gives -16.08 N and 225.29 N, within 0.4 N
and 1.1 N (0.4 % of m g) of the zero implied by the authors' own load-cell calibration.
"""

from __future__ import annotations

import csv
import difflib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sledmj.data.registry import LIMBS, LimbChoice, RecordingMetadata, resolve_metadata, with_limb_mapping
from sledmj.errors import RecordingError

IMU_COLUMNS = ("ax", "ay", "az", "gx", "gy", "gz")


@dataclass(frozen=True, eq=False)
class Recording:
    """One field recording, validated, in anatomical limb order ``LH, LF, RF, RH``.

    Attributes:
        path: the CSV file.
        metadata: rate, body size and limb mapping used to read it.
        epoch_ms: ``(n,)`` GPS-synchronised Unix time, ms, strictly increasing.
        stance: ``(n, 4)`` int8, 1 = foot on the ground, columns ``LH, LF, RF, RH``.
        force_raw_n: ``(n,)`` tugline force as written (calibrated, not zeroed), N.
        force_zero_n: slack-line level subtracted from ``force_raw_n``, N.
        accel_g: ``(n, 3)`` harness accelerometer ``ax, ay, az``, g (None if absent).
        gyro_dps: ``(n, 3)`` harness gyroscope ``gx, gy, gz``, deg/s (None if absent).
        frame: ``(n,)`` video frame index of each sample (None if absent).
    """

    path: Path
    metadata: RecordingMetadata
    epoch_ms: np.ndarray
    stance: np.ndarray
    force_raw_n: np.ndarray
    force_zero_n: float
    accel_g: np.ndarray | None = None
    gyro_dps: np.ndarray | None = None
    frame: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.epoch_ms.shape[0]
        if self.epoch_ms.ndim != 1 or n < 2:
            raise RecordingError(f"{self.path}: needs at least two samples, got {n}")
        if self.stance.shape != (n, 4):
            raise RecordingError(f"{self.path}: stance must have shape ({n}, 4), got {self.stance.shape}")
        if self.force_raw_n.shape != (n,):
            raise RecordingError(f"{self.path}: force must have shape ({n},), got {self.force_raw_n.shape}")
        for name in ("accel_g", "gyro_dps"):
            arr = getattr(self, name)
            if arr is not None and arr.shape != (n, 3):
                raise RecordingError(f"{self.path}: {name} must have shape ({n}, 3), got {arr.shape}")
        bad = np.flatnonzero(np.diff(self.epoch_ms) <= 0)
        if bad.size:
            raise RecordingError(f"{self.path}: epoch is not strictly increasing at sample {bad[0] + 1}")
        if not np.isin(self.stance, (0, 1)).all():
            raise RecordingError(f"{self.path}: stance values must be 0 or 1")
        for arr in (self.epoch_ms, self.stance, self.force_raw_n, self.accel_g, self.gyro_dps, self.frame):
            if arr is not None:
                arr.setflags(write=False)

    @property
    def name(self) -> str:
        return self.metadata.name

    @property
    def n_samples(self) -> int:
        return int(self.epoch_ms.shape[0])

    @property
    def rate_hz(self) -> float:
        """Nominal sample rate, Hz."""
        return self.metadata.rate_hz

    @property
    def time_s(self) -> np.ndarray:
        """``(n,)`` sample times from ``epoch``, s since the first sample."""
        return (self.epoch_ms - self.epoch_ms[0]) / 1000.0

    @property
    def measured_rate_hz(self) -> float:
        """Mean sample rate from ``epoch``, Hz (jitters around the nominal rate)."""
        return 1000.0 * (self.n_samples - 1) / float(self.epoch_ms[-1] - self.epoch_ms[0])

    @property
    def tension_n(self) -> np.ndarray:
        """``(n,)`` tugline tension, N: the force minus the slack level (not clipped at 0)."""
        return self.force_raw_n - self.force_zero_n

    @property
    def tension(self) -> np.ndarray:
        """``(n,)`` tugline tension in model units, N / (m g)."""
        return self.tension_n / self.metadata.force_unit_n


def load_recording(
    path: str | Path,
    *,
    metadata: RecordingMetadata | None = None,
    limb_mapping: LimbChoice | None = None,
) -> Recording:
    """Read and validate a recording.

    Args:
        path: CSV file in the published format.
        metadata: rate, body size and limb mapping; by default from the registry (published
            files, by name) or a TOML sidecar (see :mod:`sledmj.data.registry`).
        limb_mapping: ``"published"`` (default), ``"header"`` or an explicit
            ``{limb: column}`` table; overrides the metadata's mapping.

    Raises:
        RecordingError: one sentence naming the file and, where it applies, column and line.
    """
    path = Path(path)
    if metadata is None:
        metadata = resolve_metadata(path, limb_mapping=limb_mapping)
    elif limb_mapping is not None and limb_mapping != "published":
        metadata = with_limb_mapping(metadata, limb_mapping)
    header, rows = _read_csv(path)
    stance_cols = [metadata.limb_mapping[limb] for limb in LIMBS]
    _require_columns(path, header, ["epoch", "force", *stance_cols])
    columns = {name: i for i, name in enumerate(header) if name}
    epoch = _column(path, header, rows, columns, "epoch")
    stance = np.stack([_column(path, header, rows, columns, c) for c in stance_cols], axis=1)
    for j, col in enumerate(stance_cols):
        bad = np.flatnonzero((stance[:, j] != 0) & (stance[:, j] != 1))
        if bad.size:
            raise RecordingError(
                f"{path}: column {col!r}, line {bad[0] + 2}: stance must be 0 or 1, got {_fmt(stance[bad[0], j])}"
            )
    _check_epoch(path, epoch)
    _check_rate(path, epoch, metadata.rate_hz)
    force = _column(path, header, rows, columns, "force")
    accel = gyro = frame = None
    if all(c in columns for c in IMU_COLUMNS):
        imu = np.stack([_column(path, header, rows, columns, c) for c in IMU_COLUMNS], axis=1)
        accel, gyro = imu[:, :3], imu[:, 3:]
    if "frame" in columns:
        frame = _column(path, header, rows, columns, "frame")
    zero = float(np.percentile(force, metadata.force_zero_percentile))
    return Recording(
        path=path, metadata=metadata, epoch_ms=epoch, stance=stance.astype(np.int8), force_raw_n=force,
        force_zero_n=zero, accel_g=accel, gyro_dps=gyro, frame=frame,
    )


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            lines = list(csv.reader(fh))
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise RecordingError(f"{path}: cannot be read as CSV text ({exc})") from None
    while lines and not any(cell.strip() for cell in lines[-1]):
        lines.pop()  # blank lines at the end
    if not lines:
        raise RecordingError(f"{path}: the file is empty")
    header = [h.strip() for h in lines[0]]
    rows = lines[1:]
    if not rows:
        raise RecordingError(f"{path}: header only, no samples")
    named = [i for i, h in enumerate(header) if h]
    dup = sorted({header[i] for i in named if header.count(header[i]) > 1})
    if dup:
        raise RecordingError(f"{path}: column(s) {', '.join(dup)} appear more than once in the header")
    width = len(header)
    for k, row in enumerate(rows):
        if len(row) != width and not (len(row) > width and not any(c.strip() for c in row[width:])):
            raise RecordingError(f"{path}: line {k + 2} has {len(row)} cells, the header has {width}")
    return header, rows


def _require_columns(path: Path, header: list[str], needed: list[str]) -> None:
    present = [h for h in header if h]
    for name in needed:
        if name not in present:
            spare = [h for h in present if h not in needed]  # never suggest a column that is needed itself
            close = _close_match(name, spare)
            hint = f" (did you mean {close!r}?)" if close else ""
            raise RecordingError(
                f"{path}: missing column {name!r}{hint}; the header has {', '.join(present)}"
            )


def _close_match(name: str, candidates: list[str]) -> str | None:
    """The candidate most like ``name``, ignoring case (``rf`` for ``RF``), or None if none is close."""
    by_lower: dict[str, str] = {}
    for c in candidates:
        by_lower.setdefault(c.lower(), c)
    close = difflib.get_close_matches(name.lower(), list(by_lower), n=1, cutoff=0.5)
    return by_lower[close[0]] if close else None


def _column(path: Path, header: list[str], rows: list[list[str]], columns: dict[str, int], name: str) -> np.ndarray:
    j = columns[name]
    out = np.empty(len(rows), dtype=float)
    for k, row in enumerate(rows):
        cell = row[j].strip() if j < len(row) else ""
        if not cell:
            raise RecordingError(f"{path}: column {name!r}, line {k + 2}: empty cell")
        try:
            value = float(cell)
        except ValueError:
            raise RecordingError(f"{path}: column {name!r}, line {k + 2}: not a number: {cell!r}") from None
        if not math.isfinite(value):
            raise RecordingError(f"{path}: column {name!r}, line {k + 2}: {cell!r} is not a finite number")
        out[k] = value
    return out


def _check_epoch(path: Path, epoch: np.ndarray) -> None:
    step = np.diff(epoch)
    dup = np.flatnonzero(step == 0)
    back = np.flatnonzero(step < 0)
    if dup.size and (not back.size or dup[0] < back[0]):
        k = dup[0]
        raise RecordingError(f"{path}: column 'epoch', line {k + 3}: duplicated time {_fmt(epoch[k])} (same as line {k + 2})")
    if back.size:
        k = back[0]
        raise RecordingError(
            f"{path}: column 'epoch', line {k + 3}: time goes backwards ({_fmt(epoch[k + 1])} after {_fmt(epoch[k])})"
        )


#: Largest relative difference between the nominal rate and the rate of the ``epoch`` column.
RATE_TOLERANCE = 0.02


def _check_rate(path: Path, epoch: np.ndarray, rate_hz: float) -> None:
    """Refuse a nominal rate the file's own time column contradicts (a 120 Hz file read as 1000 Hz)."""
    span_ms = float(epoch[-1] - epoch[0])
    measured = 1000.0 * (epoch.size - 1) / span_ms
    if abs(measured - rate_hz) > RATE_TOLERANCE * rate_hz:
        raise RecordingError(
            f"{path}: read as {rate_hz:g} Hz, but its time column 'epoch' holds {epoch.size} samples over "
            f"{span_ms / 1000.0:.3f} s, {measured:.1f} Hz; give the file's own rate (--rate-hz {measured:.4g} "
            f"or rate_hz in its sidecar)"
        )


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(float(x))
