"""Gait statistics of a recording: usage, transitions, stance/swing, stride frequency.

Definitions (all over the labelled strides of :func:`sledmj.data.strides.segment`):

* gait occupancy: labelled strides per gait (``TranL, TranR, RotL, RotR, other``);
* transitions: counts over consecutive labelled strides ``(i, i + 1)``, self-transitions
  included; percentages are per row (of the strides that have a successor, the share whose
  successor has each gait);
* stance and swing: for every labelled stride and every leg, the stance that starts at the
  leg's first touchdown in the stride and the swing that follows it (to the leg's next
  touchdown), in samples / nominal rate; pooled over the four legs: mean, sample SD, CV;
* stride frequency: ``1 / interval`` between consecutive touchdowns of the same hind limb (each
  labelled stride's first LH and RH touchdown to that limb's next one); the summary value is
  the mean of these frequencies (pooled LH and RH), the series is plotted at each interval's
  midpoint, and transition times are the start times of strides whose gait differs from their
  predecessor's.

The command line is :mod:`sledmj.cli.stats` (``python -m sledmj.stats``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sledmj.data.recording import Recording
from sledmj.data.strides import LABELS, Segmentation, segment

HIND = (0, 3)  # LH, RH in the LH, LF, RF, RH order


@dataclass(frozen=True)
class Spread:
    """Mean, sample SD and coefficient of variation of a pooled set of durations, s."""

    mean: float
    sd: float
    cv: float
    n: int

    @classmethod
    def of(cls, values: Sequence[float] | np.ndarray) -> Spread:
        v = np.asarray(values, dtype=float)
        if v.size == 0:
            return cls(mean=float("nan"), sd=float("nan"), cv=float("nan"), n=0)
        mean = float(v.mean())
        sd = float(v.std(ddof=1)) if v.size > 1 else 0.0
        return cls(mean=mean, sd=sd, cv=sd / mean if mean else float("nan"), n=int(v.size))

    def to_json(self) -> dict[str, float]:
        return {"mean": self.mean, "sd": self.sd, "cv": self.cv}


@dataclass(frozen=True, eq=False)
class FrequencySeries:
    """Stride frequency over time.

    Attributes:
        time_s: ``(k,)`` midpoint of each hind-limb touchdown interval, s (recording time).
        frequency_hz: ``(k,)`` ``1 / interval``, Hz.
        limb: ``(k,)`` ``"LH"`` or ``"RH"``.
        stride: ``(k,)`` index of the labelled stride the interval starts in.
        transitions: ``(time_s, from_gait, to_gait)`` at each change of gait.
    """

    time_s: np.ndarray
    frequency_hz: np.ndarray
    limb: np.ndarray
    stride: np.ndarray
    transitions: tuple[tuple[float, str, str], ...]


@dataclass(frozen=True, eq=False)
class RecordingStats:
    """Statistics of one recording (see the module docstring for definitions)."""

    recording: str
    file: str
    strides: int
    gaits: dict[str, int]
    transitions: dict[str, dict[str, int]]
    stance_s: Spread
    swing_s: Spread
    stride_frequency_hz: float
    stride_frequency_sd_hz: float
    frequency: FrequencySeries
    issues: tuple[str, ...] = field(default=())

    @property
    def transition_percent(self) -> dict[str, dict[str, float]]:
        """Row percentages of :attr:`transitions` (0 for a gait never followed by another)."""
        out = {}
        for a, row in self.transitions.items():
            total = sum(row.values())
            out[a] = {b: (100.0 * n / total if total else 0.0) for b, n in row.items()}
        return out

    @property
    def gait_percent(self) -> dict[str, float]:
        return {g: 100.0 * n / self.strides for g, n in self.gaits.items()}

    def to_json(self) -> dict[str, Any]:
        return {
            "recording": self.recording,
            "file": self.file,
            "strides": self.strides,
            "gaits": dict(self.gaits),
            "transitions": {a: dict(r) for a, r in self.transitions.items()},
            "transition_percent": self.transition_percent,
            "stance_s": self.stance_s.to_json(),
            "swing_s": self.swing_s.to_json(),
            "stride_frequency_hz": self.stride_frequency_hz,
            "stride_frequency_sd_hz": self.stride_frequency_sd_hz,
            "issues": list(self.issues),
        }


def _touchdowns(stance: np.ndarray) -> list[np.ndarray]:
    return [np.flatnonzero(np.diff(stance[:, leg].astype(np.int8)) == 1) + 1 for leg in range(4)]


def compute_stats(recording: Recording, segmentation: Segmentation | None = None) -> RecordingStats:
    """Statistics of ``recording`` (segmented here with the model event convention if not given)."""
    seg = segmentation if segmentation is not None else segment(recording)
    if seg.event_convention != "model":
        seg = segment(recording)  # durations must be sample counts, not the authors' shifted indices
    rate, t = recording.rate_hz, recording.time_s
    tds = _touchdowns(recording.stance)
    stance, swing = [], []
    f_time, f_hz, f_limb, f_stride = [], [], [], []
    for s in seg.strides:
        for leg in range(4):
            td = s.start + s.touchdown[leg]
            lo = s.start + s.liftoff[leg]
            k = np.searchsorted(tds[leg], lo)
            stance.append((lo - td) / rate)
            if k < tds[leg].size:
                nxt = int(tds[leg][k])
                swing.append((nxt - lo) / rate)
                if leg in HIND:
                    f_time.append(0.5 * (t[td] + t[nxt]))
                    f_hz.append(rate / (nxt - td))
                    f_limb.append("LH" if leg == 0 else "RH")
                    f_stride.append(s.index)
    gaits = seg.gaits
    transitions = {a: {b: 0 for b in LABELS} for a in LABELS}
    changes = []
    for prev, nxt in zip(seg.strides[:-1], seg.strides[1:]):
        transitions[prev.gait][nxt.gait] += 1
        if prev.gait != nxt.gait:
            changes.append((nxt.start_s, prev.gait, nxt.gait))
    freq = np.asarray(f_hz)
    series = FrequencySeries(
        time_s=np.asarray(f_time), frequency_hz=freq, limb=np.asarray(f_limb), stride=np.asarray(f_stride, dtype=int),
        transitions=tuple(changes),
    )
    return RecordingStats(
        recording=recording.name, file=recording.path.name, strides=len(gaits), gaits=seg.counts(),
        transitions=transitions, stance_s=Spread.of(stance), swing_s=Spread.of(swing),
        stride_frequency_hz=float(freq.mean()) if freq.size else float("nan"),
        stride_frequency_sd_hz=float(freq.std(ddof=1)) if freq.size > 1 else float("nan"),
        frequency=series, issues=tuple(seg.issues()),
    )
