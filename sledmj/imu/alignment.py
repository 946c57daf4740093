"""Is the stance labelling in step with the IMU all along a recording? Label delay per time segment.

Video stance labels and the harness IMU run on two clocks. If their alignment drifts, a model
trained on one part of a recording meets labels shifted against the IMU in another part, and
every touchdown and liftoff there is scored against a moved target -- at one sample per footfall
end, a large part of the stance IoU. This module measures that shift from the data alone, with
no model.

Method (:func:`label_delay`): the IMU's response to a footfall event is locked to the event
itself, whatever clock the label is on. Around every labelled touchdown (and, separately, every
liftoff) of any limb, take the window of the sample-to-sample differences of the six
standardised IMU channels (sharp at impacts), ``half_window`` samples either side. Average these
windows over all events of the recording (the reference pattern) and over the events of each
time segment. The segment's *delay* is the shift, in samples, that best aligns the segment
pattern with the reference (greatest correlation over a fine grid of fractional shifts, linear
interpolation): a positive delay means that segment's labels sit later against the IMU than
the recording's average. A straight line through the delays against time gives the drift of the
label clock against the IMU (:attr:`DelayProfile.drift_ppm`). Delays are relative, so a constant
offset between the clocks is invisible here; only changes along the recording are measured.

Accuracy, on synthetic recordings with a known label clock (``tests/test_imu_alignment.py``):
segment delays within 0.1 sample of the truth (interpolation on the sample grid biases a single
delay by up to ~0.07 samples, pushing small delays away from zero), the drift within 20 %; a
bootstrap over each segment's events gives its standard error. What it measured on the published
recordings: ``docs/imu-experiments.md`` (section 6, label clock).

Command line: ``python -m sledmj.imu delay RECORDING.csv [--segments 6] [--json]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from sledmj.imu.windows import Standardiser

if TYPE_CHECKING:
    from sledmj.data.recording import Recording

EVENTS = ("touchdown", "liftoff")


@dataclass(frozen=True)
class SegmentDelay:
    """Label delay in one time segment of a recording.

    Attributes:
        start, stop: the segment's samples ``[start, stop)``.
        centre_s: its middle, s from the recording's start.
        events: ``{"touchdown": n, "liftoff": n}`` events of all limbs used.
        delay: ``{"touchdown": d, "liftoff": d}`` delay of the labels in samples against the
            recording's average (positive: labelled later); NaN with fewer than ``min_events``.
        delay_se: bootstrap standard error of ``delay`` (events resampled), samples.
        delay_ms: ``delay`` in ms (at the recording's mean sample period).
        correlation: correlation of the aligned segment pattern with the reference (1 = same shape).
    """

    start: int
    stop: int
    centre_s: float
    events: dict[str, int]
    delay: dict[str, float]
    delay_se: dict[str, float]
    delay_ms: dict[str, float]
    correlation: dict[str, float]


@dataclass(frozen=True)
class DelayProfile:
    """Label delay along a recording (module docstring).

    Attributes:
        segments: the time segments, in order.
        rate_hz: mean sample rate, Hz.
        drift_ms_per_min: slope of a least-squares line through the segment delays (touchdown
            and liftoff pooled, weighted by their event counts) against time, ms per minute.
        drift_ppm: the same slope as a clock-rate difference, parts per million.
        span_samples: largest minus smallest segment delay (touchdown and liftoff pooled), samples.
    """

    segments: tuple[SegmentDelay, ...]
    rate_hz: float
    drift_ms_per_min: float
    drift_ppm: float
    span_samples: float

    def to_json(self) -> dict[str, Any]:
        return {
            "rate_hz": self.rate_hz, "drift_ms_per_min": self.drift_ms_per_min, "drift_ppm": self.drift_ppm,
            "span_samples": self.span_samples,
            "segments": [{"start": s.start, "stop": s.stop, "centre_s": s.centre_s, "events": s.events, "delay": s.delay,
                          "delay_se": s.delay_se, "delay_ms": s.delay_ms, "correlation": s.correlation} for s in self.segments],
        }


def _event_samples(stance: np.ndarray) -> dict[str, np.ndarray]:
    """Touchdown samples (first stance sample) and liftoff samples (first swing sample) of all limbs."""
    col = np.asarray(stance).astype(np.int8)
    padded = np.concatenate([col[:1], col], axis=0)  # no event at sample 0
    d = np.diff(padded, axis=0)
    return {"touchdown": np.sort(np.nonzero(d == 1)[0]), "liftoff": np.sort(np.nonzero(d == -1)[0])}


def _shift_matrices(m: int, shifts: np.ndarray) -> np.ndarray:
    """``(len(shifts), m, m)``: ``M[i] @ p`` is ``p(x - shifts[i])`` by linear interpolation (clamped at the ends)."""
    pos = np.clip(np.arange(m)[None, :] - shifts[:, None], 0, m - 1)  # (S, m) where each output sample reads
    lo = np.minimum(np.floor(pos).astype(int), m - 2)
    frac = pos - lo
    M = np.zeros((len(shifts), m, m))
    i = np.arange(len(shifts))[:, None]
    j = np.arange(m)[None, :]
    M[i, j, lo] = 1.0 - frac
    M[i, j, lo + 1] += frac
    return M


def _best_shift(patterns: np.ndarray, reference: np.ndarray, shifts: np.ndarray, M: np.ndarray, edge: int) -> tuple[np.ndarray, np.ndarray]:
    """Per pattern in ``(k, m, c)``: the shift of ``shifts`` best correlated with ``reference``, and that correlation."""
    inner = slice(edge, reference.shape[0] - edge)
    ref = reference[inner].ravel()
    ref = ref / np.linalg.norm(ref)
    q = np.einsum("smn,knc->ksmc", M, patterns)[:, :, inner, :]
    q = q.reshape(q.shape[0], q.shape[1], -1)
    norm = np.linalg.norm(q, axis=2)
    r = np.where(norm > 0, q @ ref / np.where(norm > 0, norm, 1.0), -np.inf)  # (k, S)
    best = np.argmax(r, axis=1)
    return shifts[best], r[np.arange(len(best)), best]


def label_delay(
    imu: np.ndarray,
    stance: np.ndarray,
    *,
    rate_hz: float,
    segments: int = 6,
    half_window: int = 8,
    max_shift: float = 2.0,
    resolution: float = 0.01,
    min_events: int = 20,
    bootstrap: int = 200,
    seed: int = 0,
) -> DelayProfile:
    """Delay of the stance labels against the IMU in ``segments`` equal time segments (module docstring).

    Args:
        imu: ``(n, 6)`` raw IMU (``ax, ay, az, gx, gy, gz``; standardised here).
        stance: ``(n, 4)`` 0/1 stance labels (any limb order; all limbs are pooled).
        rate_hz: mean sample rate, Hz.
        segments: number of equal time segments.
        half_window: samples either side of an event in its pattern.
        max_shift: largest delay searched, samples.
        resolution: step of the shift grid, samples.
        min_events: a segment with fewer events of a kind gets NaN for it.
        bootstrap: resamples of each segment's events for the standard error of its delay (0: none).
        seed: seed of the resampling.

    Raises:
        ValueError: shapes that do not match, or too few segments or events to measure anything.
    """
    imu = np.asarray(imu, dtype=float)
    stance = np.asarray(stance)
    n = imu.shape[0]
    if imu.ndim != 2 or imu.shape[1] != 6 or stance.shape != (n, 4):
        raise ValueError(f"need an (n, 6) IMU and (n, 4) stance array of equal length, got {imu.shape} and {stance.shape}")
    if segments < 2:
        raise ValueError(f"segments must be >= 2 (a delay is relative to the recording), got {segments}")
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz!r}")
    signal = np.diff(Standardiser.fit(imu).apply(imu).astype(float), axis=0)
    signal = np.concatenate([np.zeros((1, 6)), signal])  # signal[k] = x[k] - x[k-1], the change arriving at sample k
    w = half_window
    events = {kind: k[(k >= w) & (k < n - w)] for kind, k in _event_samples(stance).items()}
    for kind, k in events.items():
        if len(k) < 2 * min_events:
            raise ValueError(f"only {len(k)} {kind}s in the labels: too few to measure a label delay")
    offsets = np.arange(-w, w + 1)
    patterns = {kind: signal[k[:, None] + offsets[None, :]] for kind, k in events.items()}  # (events, 2w+1, 6)
    reference = {kind: p.mean(axis=0) for kind, p in patterns.items()}
    edges = np.linspace(0, n, segments + 1).round().astype(int)
    period_ms = 1000.0 / rate_hz
    shifts = np.arange(-max_shift, max_shift + resolution / 2, resolution)
    M = _shift_matrices(2 * w + 1, shifts)
    edge = int(np.ceil(max_shift)) + 1
    rng = np.random.default_rng(seed)
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        counts, delay, se, corr = {}, {}, {}, {}
        for kind in EVENTS:
            sel = np.flatnonzero((events[kind] >= a) & (events[kind] < b))
            counts[kind] = int(sel.size)
            if sel.size < min_events:
                delay[kind] = se[kind] = corr[kind] = float("nan")
                continue
            p = patterns[kind][sel]
            d, r = _best_shift(p.mean(axis=0)[None], reference[kind], shifts, M, edge)
            delay[kind], corr[kind] = float(d[0]), float(r[0])
            if bootstrap:
                draws = rng.integers(0, sel.size, size=(bootstrap, sel.size))
                boot, _ = _best_shift(p[draws].mean(axis=1), reference[kind], shifts, M, edge)
                se[kind] = float(np.std(boot, ddof=1))
            else:
                se[kind] = float("nan")
        out.append(SegmentDelay(start=int(a), stop=int(b), centre_s=(a + b) / 2 / rate_hz, events=counts, delay=delay,
                                delay_se=se, delay_ms={k: v * period_ms for k, v in delay.items()}, correlation=corr))
    slope, _, span = _delay_line(out)
    return DelayProfile(segments=tuple(out), rate_hz=float(rate_hz), drift_ms_per_min=slope * period_ms * 60.0,
                        drift_ppm=slope / rate_hz * 1e6, span_samples=span)


def _delay_line(segments: list[SegmentDelay] | tuple[SegmentDelay, ...]) -> tuple[float, float, float]:
    """``(slope, intercept, span)``: least-squares line through the segment delays (touchdown and
    liftoff pooled, weighted by event counts) against segment time -- samples per s and samples --
    and the largest minus smallest delay."""
    t = np.array([s.centre_s for s in segments for _ in EVENTS])
    d = np.array([s.delay[k] for s in segments for k in EVENTS])
    wts = np.array([s.events[k] for s in segments for k in EVENTS], dtype=float)
    ok = np.isfinite(d)
    if ok.sum() < 2 or np.ptp(t[ok]) == 0:
        raise ValueError("fewer than two segments have enough events to measure a drift")
    slope, intercept = np.polyfit(t[ok], d[ok], 1, w=np.sqrt(wts[ok]))
    return float(slope), float(intercept), float(np.ptp(d[ok]))


@dataclass(frozen=True)
class LabelClock:
    """A straight-line model of the label delay against the IMU, fitted on one block of a recording.

    ``delay(t) = intercept + slope * t`` samples (``t`` in s from the recording's start), relative
    to the fitted block's average alignment -- the alignment a model trained on that block has
    learned. :func:`to_label_clock` delays a model's stance probabilities by it, which puts
    predictions made on the IMU clock onto the labels' clock for scoring.

    Attributes:
        intercept: delay at ``t = 0``, samples.
        slope: delay change per second, samples / s.
        fitted_on: the block ``(start, stop)`` whose labels and IMU it was fitted to.
        rate_hz: that recording's mean sample rate, Hz.
    """

    intercept: float
    slope: float
    fitted_on: tuple[int, int]
    rate_hz: float

    def delay_at(self, samples: np.ndarray) -> np.ndarray:
        """Delay, samples, at the given sample indices."""
        return self.intercept + self.slope * np.asarray(samples, dtype=float) / self.rate_hz

    def to_json(self) -> dict[str, Any]:
        return {"intercept_samples": self.intercept, "slope_samples_per_s": self.slope,
                "drift_ppm": self.slope / self.rate_hz * 1e6, "fitted_on": list(self.fitted_on)}


def fit_label_clock(imu: np.ndarray, stance: np.ndarray, *, rate_hz: float, start: int, stop: int,
                    segment_s: float = 8.0, **kwargs: Any) -> LabelClock:
    """Fit a :class:`LabelClock` to samples ``[start, stop)`` only (``max(3, duration / segment_s)`` segments)."""
    segments = max(3, round((stop - start) / rate_hz / segment_s))
    profile = label_delay(imu[start:stop], stance[start:stop], rate_hz=rate_hz, segments=segments,
                          **({"bootstrap": 0} | kwargs))
    slope, intercept, _ = _delay_line(profile.segments)
    t0 = start / rate_hz  # the profile's times start at the block's start
    return LabelClock(intercept=intercept - slope * t0, slope=slope, fitted_on=(int(start), int(stop)),
                      rate_hz=float(rate_hz))


def to_label_clock(probability: np.ndarray, clock: LabelClock, *, start: int) -> np.ndarray:
    """Stance probabilities of samples ``start, start + 1, ...`` delayed by ``clock`` (linear interpolation)."""
    p = np.asarray(probability, dtype=float)
    k = np.arange(p.shape[0], dtype=float)
    src = k - clock.delay_at(start + k)
    return np.stack([np.interp(src, k, p[:, j]) for j in range(p.shape[1])], axis=1)


def recording_delay(recording: Recording, *, stance: np.ndarray | None = None, **kwargs: Any) -> DelayProfile:
    """:func:`label_delay` of a recording's video labels (or of ``stance``, e.g. inferred labels, on its IMU)."""
    from sledmj.imu.windows import imu_matrix

    labels = recording.stance if stance is None else stance
    return label_delay(imu_matrix(recording), labels, rate_hz=recording.measured_rate_hz, **kwargs)


def format_profile(profile: DelayProfile, title: str) -> str:
    """A few lines for the terminal."""
    lines = [f"{title}: label delay against the IMU, relative to the recording's average (+: labelled later)"]
    for s in profile.segments:
        parts = [f"{k} {s.delay[k]:+.2f} +- {s.delay_se[k]:.2f} samples ({s.delay_ms[k]:+.1f} ms, {s.events[k]} events, r {s.correlation[k]:.2f})"
                 for k in EVENTS]
        lines.append(f"  samples {s.start:>5}-{s.stop:<5}  " + "   ".join(parts))
    lines.append(f"  drift {profile.drift_ms_per_min:+.2f} ms/min ({profile.drift_ppm:+.0f} ppm); "
                 f"span {profile.span_samples:.2f} samples")
    return "\n".join(lines)


__all__ = ["DelayProfile", "LabelClock", "fit_label_clock", "to_label_clock", "SegmentDelay", "format_profile", "label_delay", "recording_delay"]
