"""Stride segmentation and gallop classification, exactly as docs/model.md section 3 describes.

Detection (the published analysis, 0-based samples): scan the stance matrix ``[LH, LF, RF, RH]``
forward. An aerial phase (all four feet off) starts at a sample whose predecessor has a foot
down and ends at its last all-off sample. Since the last stride, keep the longest aerial phase
seen so far (a strictly longer one replaces it). Once every leg has both touched down and lifted
off after that phase's start, the detected stride ends on the sample before the next aerial
phase starts, and scanning resumes there. Detected strides are then re-cut mid-flight: labelled
stride ``i`` runs from the midpoint of detected stride ``i``'s aerial phase (the later central
sample when its length is even) to the sample before the midpoint of detected stride
``i + 1``'s. The last detected stride has no successor and is dropped.

Timing vector (``[LH_TD, LH_LO, LF_TD, LF_LO, RF_TD, RF_LO, RH_TD, RH_LO]``): for each leg its
first touchdown and first liftoff after the stride start, each the 0-based index (from the
stride's first sample) of the first sample in the new state, divided by the number of samples
in the stride. A leg still on the ground at the stride's last sample lifts off at index ``n``
(time 1). ``event_convention="authors"`` reproduces the authors' templates instead, whose
touchdown is one sample later (their MATLAB stores the 1-based index of the first stance
sample); liftoffs are the same in both.

Gait from the touchdown order, checked against the signs of the phase lags ``d_f, d_h``
(docs/model.md section 2); a stride with two feet touching down on the same sample is a *tie*: it is
reported and labelled ``"other"`` rather than ordered arbitrarily.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

# the gait table lives in sledmj.data.gaits; its names stay importable from here
from sledmj.data.gaits import GAITS, LABELS, OTHER, TOUCHDOWN_ORDERS, gait_from_signs, gait_of_order  # noqa: F401
from sledmj.errors import RecordingError
from sledmj.model.layout import TIMING_LO, TIMING_TD
from sledmj.model.legs import LIMBS

if TYPE_CHECKING:
    from sledmj.data.recording import Recording

EventConvention = Literal["model", "authors"]


def wrap(x: float) -> float:
    """Wrap a phase difference into [-0.5, 0.5)."""
    return (x + 0.5) % 1.0 - 0.5


@dataclass(frozen=True)
class DetectedStride:
    """A stride as first detected (0-based samples, inclusive): its longest aerial phase and end."""

    flight_start: int
    flight_end: int
    end: int

    @property
    def flight_mid(self) -> int:
        """Midpoint of the aerial phase (the later central sample when its length is even)."""
        return (self.flight_start + self.flight_end + 1) // 2


@dataclass(frozen=True)
class Stride:
    """One labelled (mid-flight to mid-flight) stride.

    Attributes:
        index: position in the labelled list (0-based).
        start, end: first and last sample (0-based, inclusive) in the recording.
        start_s, end_s: recording time of those samples, s.
        n_samples: ``end - start + 1``.
        duration_s: ``n_samples / rate``, s.
        touchdown, liftoff: per leg ``LH, LF, RF, RH``, samples from ``start`` (convention applied).
        timing: the 8-entry normalised timing vector (fractions of the stride).
        duty: duty factor per leg, ``(t_LO - t_TD) mod 1``.
        d_f, d_h, d_p: phase lags (docs/model.md section 2), fractions of the stride in [-0.5, 0.5).
        touchdown_order: legs by first touchdown; tied legs are listed in anatomical order.
        ties: groups of legs that touched down on the same sample.
        gait: ``TranL, TranR, RotL, RotR`` from the touchdown order, or ``"other"``.
        sign_gait: the gallop the signs of ``d_f, d_h`` indicate.
    """

    index: int
    start: int
    end: int
    start_s: float
    end_s: float
    n_samples: int
    duration_s: float
    touchdown: tuple[int, int, int, int]
    liftoff: tuple[int, int, int, int]
    timing: tuple[float, ...]
    duty: tuple[float, float, float, float]
    d_f: float
    d_h: float
    d_p: float
    touchdown_order: tuple[str, ...]
    ties: tuple[tuple[str, ...], ...]
    gait: str
    sign_gait: str

    def __post_init__(self) -> None:
        if self.n_samples != self.end - self.start + 1 or self.n_samples < 2:
            raise ValueError(f"stride {self.index}: n_samples {self.n_samples} inconsistent with {self.start}..{self.end}")
        if len(self.timing) != 8:
            raise ValueError(f"stride {self.index}: timing vector must have 8 entries")
        if self.gait not in LABELS:
            raise ValueError(f"stride {self.index}: unknown gait {self.gait!r}")

    @property
    def signs_agree(self) -> bool:
        """False for a gallop whose phase-lag signs indicate another gallop."""
        return self.gait == OTHER or self.gait == self.sign_gait

    def issues(self) -> list[str]:
        """Readable notes on ties, non-gallop orders and sign disagreements (empty if none)."""
        out = []
        where = f"stride {self.index} (samples {self.start}-{self.end}, t = {self.start_s:.2f} s)"
        for group in self.ties:
            out.append(f"{where}: tie, {' and '.join(group)} touch down on the same sample; labelled other")
        if self.gait == OTHER and not self.ties:
            out.append(f"{where}: touchdown order {', '.join(self.touchdown_order)} is not a gallop")
        if not self.signs_agree:
            out.append(
                f"{where}: touchdown order says {self.gait} but phase-lag signs "
                f"(d_f = {self.d_f:+.3f}, d_h = {self.d_h:+.3f}) say {self.sign_gait}"
            )
        return out


@dataclass(frozen=True)
class Segmentation:
    """All labelled strides of one stance matrix, with the raw detection behind them.

    Attributes:
        strides: labelled strides, in time order.
        detected: every detected stride (one more than ``strides``).
        rate_hz: sample rate used for durations, Hz.
        event_convention: ``"model"`` or ``"authors"`` (see module docstring).
        source: what was segmented (file path or a description), for messages.
    """

    strides: tuple[Stride, ...]
    detected: tuple[DetectedStride, ...]
    rate_hz: float
    event_convention: str = "model"
    source: str = ""

    def __post_init__(self) -> None:
        if len(self.detected) != len(self.strides) + 1:
            raise ValueError("a segmentation has exactly one more detected stride than labelled strides")

    @property
    def gaits(self) -> tuple[str, ...]:
        return tuple(s.gait for s in self.strides)

    def counts(self) -> dict[str, int]:
        """Number of labelled strides per label, all five labels present."""
        c = Counter(self.gaits)
        return {label: c.get(label, 0) for label in LABELS}

    @property
    def tied(self) -> tuple[Stride, ...]:
        return tuple(s for s in self.strides if s.ties)

    @property
    def disagreements(self) -> tuple[Stride, ...]:
        return tuple(s for s in self.strides if not s.signs_agree)

    def issues(self) -> list[str]:
        """Every stride's notes (ties, non-gallops, sign disagreements)."""
        return [line for s in self.strides for line in s.issues()]


def detect_strides(stance: np.ndarray) -> list[DetectedStride]:
    """Detected strides of a ``(n, 4)`` 0/1 stance matrix (module docstring, first paragraph)."""
    rows = [tuple(r) for r in np.asarray(stance, dtype=np.int8).tolist()]
    n = len(rows)
    down = [any(r) for r in rows]
    out: list[DetectedStride] = []
    i, in_flight, fs, best = 1, False, -1, None  # best = (length, start, end) of the longest flight
    touched = [False] * 4
    lifted = [False] * 4
    while i < n:
        if down[i - 1] and not down[i]:
            in_flight, fs = True, i
        new_best = False
        if in_flight and not down[i - 1] and down[i]:
            in_flight = False
            length = i - fs
            if best is None or length > best[0]:
                best, new_best = (length, fs, i - 1), True
                touched = [bool(v) for v in rows[i]]
                lifted = [False] * 4
        if best is not None and not new_best:
            prev, cur = rows[i - 1], rows[i]
            for leg in range(4):
                if prev[leg] == 0 and cur[leg] == 1:
                    touched[leg] = True
                elif prev[leg] == 1 and cur[leg] == 0 and touched[leg]:
                    lifted[leg] = True
        if best is not None and all(lifted):
            t = i
            while t < n and not (down[t - 1] and not down[t]):
                t += 1
            if t >= n:
                break  # no further aerial phase: this stride never ends
            out.append(DetectedStride(flight_start=best[1], flight_end=best[2], end=t - 1))
            i, in_flight, best = t, False, None
            continue
        i += 1
    return out


def _first_change(column: Sequence[int], start: int, value: int) -> int | None:
    for k in range(start, len(column)):
        if column[k] == value:
            return k
    return None


def _stride(
    index: int, start: int, end: int, stance: np.ndarray, time_s: np.ndarray, rate_hz: float, convention: str
) -> Stride:
    n = end - start + 1
    seg = stance[start : end + 1]
    td, lo = [], []
    for leg in range(4):
        col = seg[:, leg].tolist()
        t = _first_change(col, 0, 1)
        if t is None:  # cannot happen for a detected stride; guards hand-made input
            raise RecordingError(f"stride {index}: leg {LIMBS[leg]} never touches down between samples {start} and {end}")
        off = _first_change(col, t, 0)
        td.append(t)
        lo.append(n if off is None else off)
    td_event = [t + 1 for t in td] if convention == "authors" else td
    timing = tuple(float(x) / n for pair in zip(td_event, lo) for x in pair)
    t_td = [timing[j] for j in TIMING_TD]
    t_lo = [timing[j] for j in TIMING_LO]
    duty = tuple((b - a) % 1.0 for a, b in zip(t_td, t_lo))
    mid = [a + d / 2 for a, d in zip(t_td, duty)]
    lh, lf, rf, rh = range(4)
    d_f = wrap(t_td[lf] - t_td[rf])
    d_h = wrap(t_td[lh] - t_td[rh])
    d_p = wrap(0.5 * (mid[lh] + mid[rh] - mid[lf] - mid[rf]))
    order = tuple(LIMBS[k] for k in sorted(range(4), key=lambda k: (td[k], k)))
    groups = Counter(td)
    ties = tuple(tuple(LIMBS[k] for k in range(4) if td[k] == v) for v in sorted(groups) if groups[v] > 1)
    gait = OTHER if ties else gait_of_order(order)
    return Stride(
        index=index, start=start, end=end, start_s=float(time_s[start]), end_s=float(time_s[end]), n_samples=n,
        duration_s=n / rate_hz, touchdown=tuple(td_event), liftoff=tuple(lo), timing=timing, duty=duty,  # type: ignore[arg-type]
        d_f=d_f, d_h=d_h, d_p=d_p, touchdown_order=order, ties=ties, gait=gait, sign_gait=gait_from_signs(d_f, d_h),
    )


def segment_stance(
    stance: np.ndarray,
    *,
    rate_hz: float,
    time_s: np.ndarray | None = None,
    event_convention: EventConvention = "model",
    source: str = "stance matrix",
) -> Segmentation:
    """Segment a ``(n, 4)`` 0/1 stance matrix (``LH, LF, RF, RH``) sampled at ``rate_hz``.

    Args:
        time_s: ``(n,)`` sample times for ``start_s``/``end_s`` (default ``arange(n) / rate_hz``).

    Raises:
        RecordingError: no complete (labelled) stride.
    """
    stance = np.asarray(stance)
    if stance.ndim != 2 or stance.shape[1] != 4:
        raise RecordingError(f"{source}: stance matrix must have shape (n, 4), got {stance.shape}")
    if not np.isin(stance, (0, 1)).all():
        raise RecordingError(f"{source}: stance values must be 0 or 1")
    if event_convention not in ("model", "authors"):
        raise ValueError(f"event_convention must be 'model' or 'authors', got {event_convention!r}")
    if time_s is None:
        time_s = np.arange(stance.shape[0]) / rate_hz
    detected = detect_strides(stance)
    if len(detected) < 2:
        raise RecordingError(
            f"{source}: no complete stride (found {len(detected)} detected stride(s); a labelled stride runs "
            "from mid-flight to mid-flight and needs two aerial phases with every foot touching down and lifting off between)"
        )
    strides = tuple(
        _stride(k, a.flight_mid, b.flight_mid - 1, stance, time_s, rate_hz, event_convention)
        for k, (a, b) in enumerate(zip(detected[:-1], detected[1:]))
    )
    return Segmentation(
        strides=strides, detected=tuple(detected), rate_hz=rate_hz, event_convention=event_convention, source=source
    )


def segment(recording: Recording, *, event_convention: EventConvention = "model") -> Segmentation:
    """Segment a recording's stance matrix (durations from its nominal rate)."""
    return segment_stance(
        recording.stance, rate_hz=recording.rate_hz, time_s=recording.time_s,
        event_convention=event_convention, source=str(recording.path),
    )
