"""Inferred stance labels: from probabilities to 0/1 footfalls, and out to a recording CSV.

:func:`binarise` thresholds the model's per-sample stance probabilities and removes what no
galloping dog does: a swing gap inside one stance shorter than ``min_swing`` samples is filled,
then a stance run shorter than ``min_stance`` samples is dropped (the video labels of both
published recordings have no stance under 7 samples and no swing under 24).

:func:`write_labels` writes a copy of the source recording with its four stance columns replaced
(all other columns and the header kept as they are, trailing comma included), plus a TOML
sidecar carrying the recording's metadata (rate, body size, limb mapping), so the file reads
back with :func:`sledmj.data.load_recording` and ``python -m sledmj.stats LABELS.csv`` runs on it.
A source without stance columns (IMU and force only, :func:`load_imu_recording`) gets the four
columns appended, named by its limb mapping.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sledmj.data.registry import LIMBS
from sledmj.errors import RecordingError

if TYPE_CHECKING:
    from sledmj.data.recording import Recording


def runs(col: np.ndarray, value: int = 1) -> list[tuple[int, int]]:
    """Half-open ``(start, stop)`` of each maximal run of ``value`` in a 0/1 column (Python ints)."""
    d = np.diff(np.concatenate([[0], (np.asarray(col) == value).astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def binarise(prob: np.ndarray, *, threshold: float | Sequence[float] = 0.5, min_stance: int = 3,
             min_swing: int = 3) -> np.ndarray:
    """``(n, 4)`` int8 stance from ``(n, 4)`` probabilities (module docstring).

    ``threshold`` is one value for all limbs or four, ``LH, LF, RF, RH``. Short gaps and runs
    touching either end of the array are kept (they may continue outside it).
    """
    prob = np.asarray(prob, dtype=float)
    if prob.ndim != 2 or prob.shape[1] != 4:
        raise ValueError(f"stance probabilities must have shape (n, 4), got {prob.shape}")
    thr = np.broadcast_to(np.asarray(threshold, dtype=float), (4,)) if np.ndim(threshold) in (0, 1) and np.size(threshold) in (1, 4) else None
    if thr is None or not np.all((0.0 < thr) & (thr < 1.0)):
        raise ValueError(f"threshold must be one value or four (LH, LF, RF, RH), each in (0, 1), got {threshold!r}")
    out = (prob >= thr).astype(np.int8)
    n = out.shape[0]
    for k in range(4):
        col = out[:, k]
        for a, b in runs(col, 0):
            if 0 < a and b < n and b - a < min_swing:
                col[a:b] = 1
        for a, b in runs(col, 1):
            if 0 < a and b < n and b - a < min_stance:
                col[a:b] = 0
    return out


def has_stance_columns(path: str | Path, metadata) -> bool:
    """Whether the CSV at ``path`` has all four stance columns of ``metadata``'s limb mapping.

    Raises:
        RecordingError: it has some of them but not all (a labelled file with a column missing).
    """
    from sledmj.data.recording import _read_csv

    header, _ = _read_csv(Path(path))
    wanted = [metadata.limb_mapping[limb] for limb in LIMBS]
    present = [c for c in wanted if c in header]
    if present and len(present) < 4:
        missing = [c for c in wanted if c not in header]
        raise RecordingError(f"{path}: stance column(s) {', '.join(missing)} missing (has {', '.join(present)}); "
                             "give all four or none (an IMU-only recording)")
    return len(present) == 4


def load_imu_recording(path: str | Path, metadata) -> tuple[Recording, bool]:
    """A recording for the IMU tools, with or without stance labels: ``(recording, labelled)``.

    A file with its four stance columns is read by :func:`sledmj.data.load_recording`; one with
    none of them (``epoch``, the IMU and ``force`` only) is read the same way with all-swing stance
    (``labelled`` False), so that it can be predicted and its labels written.
    """
    from sledmj.data.recording import (IMU_COLUMNS, Recording, _check_epoch, _column, _read_csv, _require_columns,
                                       load_recording)

    path = Path(path)
    if has_stance_columns(path, metadata):
        return load_recording(path, metadata=metadata), True
    header, rows = _read_csv(path)
    _require_columns(path, header, ["epoch", "force", *IMU_COLUMNS])
    columns = {name: i for i, name in enumerate(header) if name}
    epoch = _column(path, header, rows, columns, "epoch")
    _check_epoch(path, epoch)
    import sledmj.data.recording as _recording

    check_rate = getattr(_recording, "_check_rate", None)  # the nominal rate against the epoch column, where the loader has it
    if check_rate is not None:
        check_rate(path, epoch, metadata.rate_hz)
    force = _column(path, header, rows, columns, "force")
    imu = np.stack([_column(path, header, rows, columns, c) for c in IMU_COLUMNS], axis=1)
    frame = _column(path, header, rows, columns, "frame") if "frame" in columns else None
    zero = float(np.percentile(force, metadata.force_zero_percentile))
    rec = Recording(path=path, metadata=metadata, epoch_ms=epoch, stance=np.zeros((len(epoch), 4), np.int8),
                    force_raw_n=force, force_zero_n=zero, accel_g=imu[:, :3], gyro_dps=imu[:, 3:], frame=frame)
    return rec, False


def write_labels(recording: Recording, stance: np.ndarray, out: str | Path, *, name: str | None = None,
                 alignment=None) -> list[Path]:
    """Write ``recording`` with its stance replaced by ``stance`` to ``out`` (+ ``out.toml``).

    Args:
        stance: ``(n, 4)`` 0/1, ``LH, LF, RF, RH`` (the recording's own order).
        name: recording name in the sidecar (default: the source's name + " (IMU-inferred)").
        alignment: the :class:`sledmj.imu.frame.Alignment` the labels were inferred with; written
            as the sidecar's ``[imu]`` table (the labels are on its label clock).

    Returns:
        The CSV and sidecar paths.
    """
    stance = np.asarray(stance)
    if stance.shape != (recording.n_samples, 4) or not np.isin(stance, (0, 1)).all():
        raise ValueError(f"stance must be 0/1 of shape ({recording.n_samples}, 4), got {stance.shape}")
    out = Path(out)
    if out.resolve() == Path(recording.path).resolve():
        raise RecordingError(f"{out}: refusing to overwrite the source recording; choose another --out")
    with Path(recording.path).open(newline="", encoding="utf-8-sig") as fh:
        lines = list(csv.reader(fh))
    while lines and not any(c.strip() for c in lines[-1]):
        lines.pop()
    header = [h.strip() for h in lines[0]]
    rows = lines[1:]
    if len(rows) != recording.n_samples:
        raise RecordingError(f"{recording.path}: has {len(rows)} rows but the recording read {recording.n_samples}")
    names = [recording.metadata.limb_mapping[limb] for limb in LIMBS]
    if not any(c in header for c in names):  # an IMU-only source: append the stance columns
        at = len(header) - 1 if header and not header[-1] else len(header)  # before a trailing empty column
        lines[0] = [*lines[0][:at], *names, *lines[0][at:]]
        rows = [[*row[:at], *([""] * 4), *row[at:]] for row in rows]
        header = [h.strip() for h in lines[0]]
    cols = [header.index(c) for c in names]
    values = stance.astype(int).tolist()
    for row, v in zip(rows, values):
        for j, x in zip(cols, v):
            row[j] = str(x)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        csv.writer(fh, lineterminator="\n").writerows([lines[0], *rows])
    tmp.replace(out)
    sidecar = out.with_suffix(".toml")
    meta = recording.metadata
    label = name if name is not None else f"{meta.name} (IMU-inferred)"
    limbs = "\n".join(f"{limb} = {json.dumps(meta.limb_mapping[limb])}" for limb in LIMBS)
    sidecar.write_text(
        f"# metadata of {out.name}: stance inferred from the IMU of {Path(recording.path).name} by sledmj.imu\n"
        f"name = {json.dumps(label)}\nrate_hz = {meta.rate_hz!r}\nmass_kg = {meta.mass_kg!r}\nl0_m = {meta.l0_m!r}\n"
        f"force_zero_percentile = {meta.force_zero_percentile!r}\ng = {meta.g!r}\n\n[limbs]\n{limbs}\n"
        + ("" if alignment is None else "\n" + _alignment_table(alignment)),
        encoding="utf-8",
    )
    return [out, sidecar]


def _alignment_table(alignment) -> str:
    from sledmj.imu.frame import sidecar_text

    return sidecar_text(alignment)
