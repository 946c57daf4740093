"""How well inferred stance matches the video labels: footfalls, order, timing, gaits.

Every metric compares two ``(n, 4)`` 0/1 stance matrices (``LH, LF, RF, RH``) over one block of
samples; nothing here needs torch.

* **Footfalls** (:func:`stance_intervals`): maximal runs of stance samples, half-open
  ``[touchdown, liftoff)``. A video footfall is *tested* when it lies wholly inside the block and
  touches neither block edge (so its touchdown and liftoff are both observed).
* **Matching** (:func:`match_intervals`): per limb, video and inferred footfalls are paired one
  to one, greedily by decreasing IoU among overlapping pairs. The IoU of a pair is
  ``|V & P| / |V | P|`` in samples. A tested video footfall with no partner is *missed* and
  scores IoU 0 in the mean (so the mean IoU punishes missed steps); an inferred footfall with no
  partner, inside the tested range, is *spurious*.
* **Timing** (:func:`timing_errors`): for matched pairs, inferred minus video touchdown and
  liftoff sample times, in ms from the ``epoch`` clock (and in samples).
* **Order** (:func:`order_accuracy`): for each labelled video stride inside the block
  (:func:`sledmj.data.strides.segment_stance`), the touchdown order is the legs grouped by their first
  stance sample in the stride (tied legs form one group), in both matrices. The stride is correct
  when the groups agree exactly; a leg with no inferred stance in the stride makes it wrong.
* **Gaits** (:func:`gait_comparison`): both matrices segmented on their own over the block; gait
  counts and the transition-count matrix of each, and their differences.
* **Events** (:func:`event_detection`): touchdowns and liftoffs as events (the first stance, or
  swing, sample of a run), per limb and kind. Video and inferred events are paired one to one,
  nearest first, within a tolerance (``+-1`` sample, and ``+-20`` ms on the epoch clock, both
  inclusive); precision = pairs / inferred events, recall = pairs / video events, F1 their
  harmonic mean. Events in the block's first or last sample are left out (a run cut by the edge).
  Timing bias +- SD (ms, inferred minus video) per limb and kind comes from the footfall matches.
* **Gait confusion** (:func:`order_accuracy`): for each video stride, its video gait against the
  gait of the inferred touchdown order in the same samples (rows video, columns inferred).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sledmj.data.gaits import LABELS, OTHER, gait_of_order
from sledmj.data.strides import segment_stance
from sledmj.errors import RecordingError
from sledmj.model.legs import LIMBS


@dataclass(frozen=True)
class Interval:
    """One footfall of one limb: stance samples ``[start, stop)`` (``start`` = touchdown sample)."""

    start: int
    stop: int

    def __len__(self) -> int:
        return self.stop - self.start


def stance_intervals(column: np.ndarray) -> list[Interval]:
    """Maximal runs of 1 in a 0/1 column, as half-open intervals (a run may touch either end)."""
    col = np.asarray(column).astype(np.int8).ravel()
    if col.size and not np.isin(col, (0, 1)).all():
        raise ValueError("stance values must be 0 or 1")
    d = np.diff(np.concatenate([[0], col, [0]]))
    return [Interval(int(a), int(b)) for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1))]


def iou(a: Interval, b: Interval) -> float:
    """Intersection over union of two sample intervals (0 when disjoint)."""
    inter = max(0, min(a.stop, b.stop) - max(a.start, b.start))
    union = len(a) + len(b) - inter
    return inter / union if union else 0.0


def match_intervals(video: Sequence[Interval], inferred: Sequence[Interval]) -> list[tuple[int, int, float]]:
    """One-to-one pairs ``(i_video, j_inferred, iou)`` of overlapping intervals, greedy by IoU.

    Both lists must be sorted and non-overlapping within themselves (as from
    :func:`stance_intervals`). Ties in IoU go to the earlier video, then inferred, interval.
    """
    candidates = []
    j0 = 0
    for i, v in enumerate(video):
        while j0 < len(inferred) and inferred[j0].stop <= v.start:
            j0 += 1
        j = j0
        while j < len(inferred) and inferred[j].start < v.stop:
            candidates.append((-iou(v, inferred[j]), i, j))
            j += 1
    candidates.sort()
    used_v, used_p, pairs = set(), set(), []
    for neg, i, j in candidates:
        if i not in used_v and j not in used_p:
            used_v.add(i)
            used_p.add(j)
            pairs.append((i, j, -neg))
    return sorted(pairs)


@dataclass(frozen=True)
class LimbFootfalls:
    """Matched footfalls of one limb in one block (indices are absolute samples).

    Attributes:
        limb: ``LH``, ``LF``, ``RF`` or ``RH``.
        tested: the tested video footfalls.
        ious: ``(len(tested),)`` IoU of each with its partner, 0 if missed.
        td_error, lo_error: ``(m,)`` inferred minus video touchdown / liftoff sample, for the
            ``m`` matched footfalls (in samples).
        td_error_ms, lo_error_ms: the same on the epoch clock, ms.
        missed: tested video footfalls without a partner.
        spurious: inferred footfalls inside the tested range without a partner.
    """

    limb: str
    tested: tuple[Interval, ...]
    ious: np.ndarray
    td_error: np.ndarray
    lo_error: np.ndarray
    td_error_ms: np.ndarray
    lo_error_ms: np.ndarray
    missed: int
    spurious: int


def limb_footfalls(
    video: np.ndarray, inferred: np.ndarray, *, limb: str, start: int, stop: int, epoch_ms: np.ndarray | None = None
) -> LimbFootfalls:
    """Match one limb's footfalls inside samples ``[start, stop)`` (see the module docstring).

    Args:
        video, inferred: ``(n,)`` 0/1 columns over the whole recording.
        epoch_ms: ``(n,)`` sample times, ms (default: sample index, i.e. errors in samples).
    """
    n = len(video)
    t = np.arange(n, dtype=float) if epoch_ms is None else np.asarray(epoch_ms, dtype=float)
    v_all = stance_intervals(video[start:stop])
    p_all = stance_intervals(inferred[start:stop])
    length = stop - start
    tested_idx = [i for i, iv in enumerate(v_all) if iv.start > 0 and iv.stop < length]
    pairs = match_intervals(v_all, p_all)
    partner = {i: (j, s) for i, j, s in pairs}
    ious = np.array([partner[i][1] if i in partner else 0.0 for i in tested_idx])
    matched = [(v_all[i], p_all[partner[i][0]]) for i in tested_idx if i in partner]
    td = np.array([p.start - v.start for v, p in matched], dtype=float)
    lo = np.array([p.stop - v.stop for v, p in matched], dtype=float)
    td_ms = np.array([_time_at(t, start + p.start) - _time_at(t, start + v.start) for v, p in matched], dtype=float)
    lo_ms = np.array([_time_at(t, start + p.stop) - _time_at(t, start + v.stop) for v, p in matched], dtype=float)
    if tested_idx:
        lo_edge, hi_edge = v_all[tested_idx[0]].start, v_all[tested_idx[-1]].stop
    else:
        lo_edge = hi_edge = 0
    used = {j for _, j, _ in pairs}
    spurious = sum(1 for j, p in enumerate(p_all) if j not in used and p.start >= lo_edge and p.stop <= hi_edge)
    return LimbFootfalls(
        limb=limb, tested=tuple(Interval(v_all[i].start + start, v_all[i].stop + start) for i in tested_idx),
        ious=ious, td_error=td, lo_error=lo, td_error_ms=td_ms, lo_error_ms=lo_ms,
        missed=sum(1 for i in tested_idx if i not in partner), spurious=spurious,
    )


def _time_at(t: np.ndarray, k: int) -> float:
    """Time of sample ``k``; one past the end (a liftoff at the recording's end) extrapolates one mean period."""
    if k < len(t):
        return float(t[k])
    return float(t[-1] + (k - len(t) + 1) * (t[-1] - t[0]) / max(len(t) - 1, 1))


# -------------------------------------------------------------------------- order


def touchdown_groups(stance: np.ndarray, start: int, end: int) -> tuple[frozenset[str], ...] | None:
    """Legs grouped by first stance sample in ``[start, end]`` (inclusive), earliest first.

    None when a leg has no stance sample there.
    """
    seg = np.asarray(stance)[start : end + 1]
    first = []
    for leg in range(4):
        on = np.flatnonzero(seg[:, leg])
        if on.size == 0:
            return None
        first.append(int(on[0]))
    return tuple(frozenset(LIMBS[k] for k in range(4) if first[k] == v) for v in sorted(set(first)))


def gait_of_groups(groups: tuple[frozenset[str], ...] | None) -> str:
    """The gallop of a touchdown order (``"other"`` for ties, non-gallops or None)."""
    if groups is None or any(len(g) > 1 for g in groups):
        return OTHER
    return gait_of_order([next(iter(g)) for g in groups])


@dataclass(frozen=True)
class OrderResult:
    """Touchdown-order agreement over the video strides of a block.

    Attributes:
        strides: number of video strides tested.
        correct: strides whose inferred touchdown order equals the video one.
        gait_agree: strides whose gait from the inferred order equals the video gait.
        confusion: ``confusion[video_gait][inferred_gait]`` stride counts (every label of
            :data:`sledmj.data.gaits.LABELS` on both axes).
    """

    strides: int
    correct: int
    gait_agree: int
    confusion: dict[str, dict[str, int]] = field(default_factory=dict)

    @property
    def accuracy(self) -> float:
        return self.correct / self.strides if self.strides else float("nan")

    @property
    def gait_accuracy(self) -> float:
        return self.gait_agree / self.strides if self.strides else float("nan")


def order_accuracy(video: np.ndarray, inferred: np.ndarray, *, start: int, stop: int, rate_hz: float) -> OrderResult:
    """Touchdown-order accuracy per labelled video stride in ``[start, stop)`` (module docstring)."""
    try:
        seg = segment_stance(video[start:stop], rate_hz=rate_hz, source="video block")
    except RecordingError:
        return OrderResult(0, 0, 0, _empty_confusion())
    correct = agree = 0
    confusion = _empty_confusion()
    for s in seg.strides:
        a, b = start + s.start, start + s.end
        g_video = touchdown_groups(video, a, b)
        g_inf = touchdown_groups(inferred, a, b)
        correct += g_video == g_inf
        inferred_gait = gait_of_groups(g_inf)
        agree += s.gait == inferred_gait
        confusion[s.gait][inferred_gait] += 1
    return OrderResult(strides=len(seg.strides), correct=correct, gait_agree=agree, confusion=confusion)


def _empty_confusion() -> dict[str, dict[str, int]]:
    return {a: {b: 0 for b in LABELS} for a in LABELS}


# ------------------------------------------------------------------------- events

EVENT_KINDS = ("touchdown", "liftoff")
TOLERANCES = {"1_sample": ("samples", 1.0), "20_ms": ("ms", 20.0)}
"""Event-detection tolerances: name -> (unit, half-width), inclusive."""


def event_samples(column: np.ndarray, kind: str) -> np.ndarray:
    """Samples of one limb's touchdowns (first stance sample of a run) or liftoffs (first swing sample)."""
    col = np.asarray(column).astype(np.int8)
    d = np.diff(col)
    return np.flatnonzero(d == (1 if kind == "touchdown" else -1)) + 1


def match_events(video: np.ndarray, inferred: np.ndarray, tolerance: float) -> list[tuple[int, int]]:
    """One-to-one pairs ``(i, j)`` of event positions with ``|inferred[j] - video[i]| <= tolerance``, nearest first."""
    video = np.asarray(video, dtype=float)
    inferred = np.asarray(inferred, dtype=float)
    cand = []
    for i, v in enumerate(video):
        lo, hi = np.searchsorted(inferred, v - tolerance - 1e-9), np.searchsorted(inferred, v + tolerance + 1e-9, side="right")
        cand.extend((abs(inferred[j] - v), i, j) for j in range(lo, hi))
    cand.sort()
    used_v, used_p, pairs = set(), set(), []
    for _, i, j in cand:
        if i not in used_v and j not in used_p:
            used_v.add(i)
            used_p.add(j)
            pairs.append((i, j))
    return sorted(pairs)


def _prf(tp: int, n_video: int, n_inferred: int) -> dict[str, float | int]:
    p = tp / n_inferred if n_inferred else float("nan")
    r = tp / n_video if n_video else float("nan")
    f1 = 2 * p * r / (p + r) if n_inferred and n_video and (p + r) > 0 else (0.0 if n_video or n_inferred else float("nan"))
    return {"precision": p, "recall": r, "f1": f1, "matched": tp, "video": n_video, "inferred": n_inferred}


def event_detection(video: np.ndarray, inferred: np.ndarray, *, start: int, stop: int,
                    epoch_ms: np.ndarray) -> dict[str, Any]:
    """Precision, recall and F1 of touchdown and liftoff events at each tolerance (module docstring).

    Returns ``{tolerance: {"touchdown": {...}, "liftoff": {...}, "all": {...}, "per_limb": {limb: {kind: {...}}}}}``.
    """
    t = np.asarray(epoch_ms, dtype=float)
    out: dict[str, Any] = {}
    for name, (unit, tol) in TOLERANCES.items():
        per_limb: dict[str, dict[str, Any]] = {}
        totals = {k: [0, 0, 0] for k in EVENT_KINDS}
        for k, limb in enumerate(LIMBS):
            per_limb[limb] = {}
            for kind in EVENT_KINDS:
                v = start + event_samples(np.asarray(video)[start:stop, k], kind)
                p = start + event_samples(np.asarray(inferred)[start:stop, k], kind)
                v, p = v[(v > start) & (v < stop - 1)], p[(p > start) & (p < stop - 1)]
                pv, pp = (v.astype(float), p.astype(float)) if unit == "samples" else (t[v], t[p])
                tp = len(match_events(pv, pp, tol))
                per_limb[limb][kind] = _prf(tp, len(v), len(p))
                for i, val in enumerate((tp, len(v), len(p))):
                    totals[kind][i] += val
        entry = {kind: _prf(*totals[kind]) for kind in EVENT_KINDS}
        entry["all"] = _prf(*(sum(totals[k][i] for k in EVENT_KINDS) for i in range(3)))
        entry["per_limb"] = per_limb
        entry["tolerance"] = {"unit": unit, "half_width": tol}
        out[name] = entry
    return out


# -------------------------------------------------------------------------- gaits


def _gait_table(stance: np.ndarray, rate_hz: float, source: str) -> tuple[dict[str, int], dict[str, dict[str, int]], int]:
    try:
        seg = segment_stance(stance, rate_hz=rate_hz, source=source)
    except RecordingError:
        return {g: 0 for g in LABELS}, {a: {b: 0 for b in LABELS} for a in LABELS}, 0
    trans = {a: {b: 0 for b in LABELS} for a in LABELS}
    for p, q in zip(seg.gaits[:-1], seg.gaits[1:]):
        trans[p][q] += 1
    return seg.counts(), trans, len(seg.strides)


def gait_comparison(video: np.ndarray, inferred: np.ndarray, *, start: int, stop: int, rate_hz: float) -> dict[str, Any]:
    """Gait counts and transition matrices of both matrices over ``[start, stop)``, each segmented alone.

    Returns a JSON-ready dict: ``strides``, ``gaits`` and ``transitions`` (each ``{"video": ...,
    "inferred": ...}``), ``gait_count_abs_diff`` (sum over labels of ``|video - inferred|``) and
    ``transition_abs_diff`` (sum over cells).
    """
    cv, tv, nv = _gait_table(video[start:stop], rate_hz, "video block")
    ci, ti, ni = _gait_table(inferred[start:stop], rate_hz, "inferred block")
    return {
        "strides": {"video": nv, "inferred": ni},
        "gaits": {"video": cv, "inferred": ci},
        "transitions": {"video": tv, "inferred": ti},
        "gait_count_abs_diff": int(sum(abs(cv[g] - ci[g]) for g in LABELS)),
        "transition_abs_diff": int(sum(abs(tv[a][b] - ti[a][b]) for a in LABELS for b in LABELS)),
    }


# ------------------------------------------------------------------------ summary


@dataclass(frozen=True)
class Evaluation:
    """All metrics of inferred against video stance over one block.

    ``to_json()`` gives the ``evaluate --json`` object: ``iou_mean``, ``iou_per_limb``,
    ``order_accuracy``, ``td_error_ms``, ``lo_error_ms`` (medians of the absolute errors, ms),
    ``footfalls_tested``, and the details behind them: ``events`` (precision, recall and F1 of
    touchdowns and liftoffs at +-1 sample and +-20 ms, :func:`event_detection`),
    ``timing_bias_ms`` (bias +- SD per limb and event kind), ``gait_confusion`` (video gait ->
    gait of the inferred order, per video stride).
    """

    limbs: tuple[LimbFootfalls, ...]
    order: OrderResult
    gaits: dict[str, Any]
    block: tuple[int, int]
    mean_period_ms: float
    events: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def timing_bias(self) -> dict[str, dict[str, dict[str, float | int]]]:
        """Per limb and event kind (and pooled, ``"all"``): mean +- SD of inferred minus video time, ms, and n."""
        def ms(v: np.ndarray) -> dict[str, float | int]:
            return {"bias": float(v.mean()) if v.size else float("nan"),
                    "sd": float(v.std(ddof=1)) if v.size > 1 else float("nan"), "n": int(v.size)}

        out = {lf.limb: {"touchdown": ms(lf.td_error_ms), "liftoff": ms(lf.lo_error_ms)} for lf in self.limbs}
        out["all"] = {"touchdown": ms(self._pooled("td_error_ms")), "liftoff": ms(self._pooled("lo_error_ms"))}
        return out

    @property
    def footfalls_tested(self) -> int:
        return sum(len(lf.tested) for lf in self.limbs)

    @property
    def iou_mean(self) -> float:
        v = np.concatenate([lf.ious for lf in self.limbs])
        return float(v.mean()) if v.size else float("nan")

    def _pooled(self, attr: str) -> np.ndarray:
        return np.concatenate([getattr(lf, attr) for lf in self.limbs])

    def to_json(self) -> dict[str, Any]:
        def med(v: np.ndarray) -> float:
            return float(np.median(np.abs(v))) if v.size else float("nan")

        def stats(v: np.ndarray) -> dict[str, float]:
            a = np.abs(v)
            if not v.size:
                return {"median": float("nan"), "mean": float("nan"), "p90": float("nan"), "bias": float("nan")}
            return {"median": float(np.median(a)), "mean": float(a.mean()), "p90": float(np.percentile(a, 90)),
                    "bias": float(v.mean())}

        td, lo = self._pooled("td_error"), self._pooled("lo_error")
        td_ms, lo_ms = self._pooled("td_error_ms"), self._pooled("lo_error_ms")
        both = np.concatenate([td, lo])
        out = {
            "iou_mean": self.iou_mean,
            "iou_per_limb": {lf.limb: float(lf.ious.mean()) if lf.ious.size else float("nan") for lf in self.limbs},
            "order_accuracy": self.order.accuracy,
            "td_error_ms": med(td_ms),
            "lo_error_ms": med(lo_ms),
            "footfalls_tested": self.footfalls_tested,
            "footfalls_missed": sum(lf.missed for lf in self.limbs),
            "footfalls_spurious": sum(lf.spurious for lf in self.limbs),
            "timing_error_samples": {"td": stats(td), "lo": stats(lo), "median_all": med(both)},
            "timing_error_ms": {"td": stats(td_ms), "lo": stats(lo_ms)},
            "sample_period_ms": self.mean_period_ms,
            "strides_tested": self.order.strides,
            "stride_gait_accuracy": self.order.gait_accuracy,
            "gait_comparison": self.gaits,
            "gait_confusion": self.order.confusion,
            "events": self.events,
            "timing_bias_ms": self.timing_bias(),
            "block": list(self.block),
        }
        out.update(self.extra)
        return out


def evaluate_stance(
    video: np.ndarray,
    inferred: np.ndarray,
    *,
    rate_hz: float,
    start: int = 0,
    stop: int | None = None,
    epoch_ms: np.ndarray | None = None,
) -> Evaluation:
    """Every metric of the module docstring for ``inferred`` against ``video`` over ``[start, stop)``.

    Args:
        video, inferred: ``(n, 4)`` 0/1 stance, ``LH, LF, RF, RH``.
        rate_hz: nominal sample rate (stride segmentation).
        epoch_ms: ``(n,)`` sample times for the ms timing errors (default ``1000 * k / rate_hz``).
    """
    video = np.asarray(video).astype(np.int8)
    inferred = np.asarray(inferred).astype(np.int8)
    if video.shape != inferred.shape or video.ndim != 2 or video.shape[1] != 4:
        raise ValueError(f"video and inferred stance must both be (n, 4), got {video.shape} and {inferred.shape}")
    n = video.shape[0]
    stop = n if stop is None else stop
    if not 0 <= start < stop <= n:
        raise ValueError(f"block [{start}, {stop}) is not inside the {n} samples")
    if epoch_ms is None:
        epoch_ms = 1000.0 * np.arange(n) / rate_hz
    limbs = tuple(
        limb_footfalls(video[:, k], inferred[:, k], limb=LIMBS[k], start=start, stop=stop, epoch_ms=epoch_ms)
        for k in range(4)
    )
    period = float(np.diff(np.asarray(epoch_ms, dtype=float)[start:stop]).mean()) if stop - start > 1 else float("nan")
    return Evaluation(
        limbs=limbs, order=order_accuracy(video, inferred, start=start, stop=stop, rate_hz=rate_hz),
        gaits=gait_comparison(video, inferred, start=start, stop=stop, rate_hz=rate_hz), block=(start, stop),
        mean_period_ms=period, events=event_detection(video, inferred, start=start, stop=stop, epoch_ms=epoch_ms),
    )
