"""Hind-gap re-spacing: a post-processor that undoes the collapse of the hind pair (``docs/imu-experiments.md`` section 15).

On a dog it has never seen, a stance network puts the two hind touchdowns of a stride 23-32 ms
apart where both dogs put about 45 ms (section 14.2: the earlier hind touchdown late, the later
one early). This post-processor of the network's stance probabilities, on the canonical clock
(the ``post`` hook of :func:`sledmj.imu.predict.predict`), re-spaces them; the network is not
retrained and the fore channels are never changed:

* **Target gap** (:func:`training_gap`, :func:`model_gap`): the mean hind touchdown gap
  ``|TD_LH - TD_RH|`` (ms) over the video-labelled strides of a model's *training split only*
  (mid-flight to mid-flight, :func:`sledmj.data.strides.segment_stance`) whose two hind
  touchdowns are distinct.
* **Re-spacing** (:func:`respace`): the probabilities are binarised as the model would
  (:func:`sledmj.imu.labels.binarise`) and segmented into strides; in every stride whose hind
  limbs touch down at distinct samples with a gap ``g`` shorter than ``G = round(gap_ms * rate /
  1000)`` samples, the two hind footfalls move apart about their common centre by ``d = G - g``
  samples: the earlier ``ceil(d/2)`` earlier, the later ``floor(d/2)`` later. A footfall moves
  whole (its probability run shifted with the swing about it, between the midpoints of the
  swings on either side, edge values repeated), so its duration is kept. Ties, and strides
  already spaced at least ``G`` apart, are left alone.

:func:`predict_respaced` is :func:`sledmj.imu.predict.predict` with :func:`respace` as its hook;
``python -m sledmj.imu.hindgap RECORDING... --model MODEL [--json]`` scores a model through it as
``python -m sledmj.imu evaluate`` scores it (the plain prediction beside it), with the hind-gap
lags (:func:`hind_lags`, the hind part of :func:`sledmj.imu.lags.stride_lags`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from sledmj.imu.lags import stride_lags
from sledmj.model.legs import LIMBS

if TYPE_CHECKING:  # pragma: no cover
    from sledmj.data.recording import Recording
    from sledmj.imu.model import StanceModel
    from sledmj.imu.windows import Block

LH, LF, RF, RH = (LIMBS.index(n) for n in ("LH", "LF", "RF", "RH"))
HIND = (LH, RH)


@dataclass(frozen=True)
class HindGap:
    """The target hind touchdown gap learned from training labels.

    Attributes:
        gap_ms: mean ``|TD_LH - TD_RH|`` over the strides counted, ms.
        sd_ms: its standard deviation (ddof 1; nan under two strides), ms.
        strides: labelled strides with two distinct hind touchdowns that it was learned from.
        parts: per training split ``(source, strides, mean ms)``.
    """

    gap_ms: float
    sd_ms: float
    strides: int
    parts: tuple[tuple[str, int, float], ...] = field(default=())

    def to_json(self) -> dict[str, Any]:
        return {"gap_ms": self.gap_ms, "sd_ms": self.sd_ms, "strides": self.strides,
                "parts": [{"source": s, "strides": n, "gap_ms": g} for s, n, g in self.parts]}


def stride_gaps_ms(stance: np.ndarray, rate_hz: float, *, source: str = "stance") -> np.ndarray:
    """Hind touchdown gap (ms) of every labelled stride of ``stance`` with two distinct hind touchdowns."""
    from sledmj.data.strides import segment_stance
    from sledmj.errors import RecordingError

    try:
        seg = segment_stance(np.asarray(stance).astype(np.int8), rate_hz=rate_hz, source=source)
    except RecordingError:
        return np.zeros(0)
    g = [abs(int(s.touchdown[LH]) - int(s.touchdown[RH])) for s in seg.strides]
    return 1000.0 / rate_hz * np.array([v for v in g if v > 0], dtype=float)


def training_gap(parts: list[tuple[np.ndarray, float, str]]) -> HindGap:
    """:class:`HindGap` of training splits ``(stance, rate_hz, source)`` pooled (each read at its own rate).

    Raises ValueError when no split has a stride with two distinct hind touchdowns.
    """
    all_g, rows = [], []
    for stance, rate, source in parts:
        g = stride_gaps_ms(stance, rate, source=source)
        all_g.append(g)
        rows.append((source, int(g.size), float(g.mean()) if g.size else float("nan")))
    g = np.concatenate(all_g) if all_g else np.zeros(0)
    if g.size == 0:
        raise ValueError(f"{', '.join(s for _, _, s in parts) or 'no training split'}: no labelled stride with two "
                         "distinct hind touchdowns to learn the hind gap from")
    return HindGap(gap_ms=float(g.mean()), sd_ms=float(g.std(ddof=1)) if g.size > 1 else float("nan"),
                   strides=int(g.size), parts=tuple(rows))


def _region(runs: list[tuple[int, int]], i: int, n: int) -> tuple[int, int]:
    """Samples ``[m0, m1)`` of run ``i``'s column that move with it: to the midpoints of the swings either side."""
    a, b = runs[i]
    m0 = 0 if i == 0 else (runs[i - 1][1] + a) // 2
    m1 = n if i == len(runs) - 1 else (b + runs[i + 1][0] + 1) // 2
    return m0, m1


def _shift(seg: np.ndarray, delta: int) -> np.ndarray:
    """``seg`` moved ``delta`` samples later (negative: earlier), its edge values repeated."""
    idx = np.clip(np.arange(seg.size) - delta, 0, seg.size - 1)
    return seg[idx]


def respace(prob: np.ndarray, rate_hz: float, gap_ms: float, *, threshold=0.5, min_stance: int = 3,
            min_swing: int = 3) -> tuple[np.ndarray, dict[str, Any]]:
    """``(prob', counts)``: ``prob`` ``(n, 4)`` with every collapsed hind pair re-spaced to ``gap_ms`` (module docstring).

    ``counts``: ``strides`` segmented, ``hind_ties`` (left alone), ``decided`` (distinct hind touchdowns),
    ``respaced``, ``no_room`` (a footfall would leave its swing region; left alone), ``target_samples``,
    ``gap_before_ms`` / ``gap_after_ms`` (mean predicted gap over the decided strides).
    """
    from sledmj.data.strides import segment_stance
    from sledmj.errors import RecordingError
    from sledmj.imu.labels import binarise, runs as stance_runs

    prob = np.asarray(prob, dtype=float)
    if prob.ndim != 2 or prob.shape[1] != 4:
        raise ValueError(f"hind gap: stance probabilities must have shape (n, 4), got {prob.shape}")
    if not np.isfinite(gap_ms) or gap_ms <= 0:
        raise ValueError(f"hind gap: gap_ms must be a positive number of ms, got {gap_ms!r}")
    n = prob.shape[0]
    target = int(round(gap_ms * rate_hz / 1000.0))
    out = prob.copy()
    counts: dict[str, Any] = {"strides": 0, "hind_ties": 0, "decided": 0, "respaced": 0, "no_room": 0,
                              "target_samples": target}
    before, after = [], []
    stance = binarise(prob, threshold=threshold, min_stance=min_stance, min_swing=min_swing)
    try:
        seg = segment_stance(stance, rate_hz=rate_hz, source="predicted stance")
    except RecordingError:
        return out, counts | {"gap_before_ms": None, "gap_after_ms": None}
    runs = {k: stance_runs(stance[:, k]) for k in HIND}
    starts = {k: {a: i for i, (a, _) in enumerate(runs[k])} for k in HIND}
    ms = 1000.0 / rate_hz
    for s in seg.strides:
        counts["strides"] += 1
        td = {k: s.start + int(s.touchdown[k]) for k in HIND}
        if td[LH] == td[RH]:
            counts["hind_ties"] += 1
            continue
        counts["decided"] += 1
        g = abs(td[LH] - td[RH])
        before.append(g * ms)
        if g >= target:
            after.append(g * ms)
            continue
        d = target - g
        first, second = (LH, RH) if td[LH] < td[RH] else (RH, LH)
        moves = ((first, -((d + 1) // 2)), (second, d // 2))
        plan = []
        for k, delta in moves:
            i = starts[k].get(td[k])
            if i is None:  # the stride's touchdown is not the start of a run (cannot happen after binarise)
                plan = None
                break
            m0, m1 = _region(runs[k], i, n)
            a, b = runs[k][i]
            if delta and (a + delta < m0 or b + delta > m1):
                plan = None
                break
            plan.append((k, m0, m1, delta))
        if plan is None:
            counts["no_room"] += 1
            after.append(g * ms)
            continue
        for k, m0, m1, delta in plan:
            if delta:
                out[m0:m1, k] = _shift(prob[m0:m1, k], delta)
        counts["respaced"] += 1
        after.append(target * ms)
    counts["gap_before_ms"] = float(np.mean(before)) if before else None
    counts["gap_after_ms"] = float(np.mean(after)) if after else None
    return out, counts


def predict_respaced(model: StanceModel, recording: Recording, gap_ms: float, *, block: Block | None = None,
                     alignment=None) -> tuple[Any, dict[str, Any]]:
    """:func:`sledmj.imu.predict.predict` (plain, no mirror TTA) with :func:`respace` on the canonical clock."""
    from sledmj.imu.predict import predict_post_processed

    return predict_post_processed(model, recording, lambda prob, x, rate_hz, **kw: respace(prob, rate_hz, gap_ms, **kw),
                                  block=block, alignment=alignment)


def model_gap(model: StanceModel, recordings: list[Recording]) -> HindGap:
    """The target gap of a trained model: learned from the labels of its training blocks in ``recordings`` (a recording it
    was not trained on is not read)."""
    from pathlib import Path

    from sledmj.imu.hinddecoder import training_arrays

    canonical = model.settings.get("frame") == "canonical"
    parts = []
    for rec in recordings:
        record = model.training_record(Path(rec.path).name, rec.n_samples)
        if record is not None:
            _, y = training_arrays(rec, record.train_block, canonical=canonical)
            parts.append((y, rec.measured_rate_hz, f"{rec.path.name} training block"))
    if not parts:
        raise ValueError("hind gap: none of the recordings given is one the model was trained on; "
                         "the target gap is learned from the model's own training block(s)")
    return training_gap(parts)


def hind_lags(video: np.ndarray, inferred: np.ndarray, *, rate_hz: float, start: int, stop: int) -> dict[str, Any]:
    """The hind part of :func:`sledmj.imu.lags.stride_lags`: ``strides``, ``hind_gap`` (video and inferred mean
    and SD, ms, their correlation and slope; limb identity ignored) and the mean and SD of the error of the pair's
    earlier and later touchdown (``hind_first_td_error_ms``, ``hind_second_td_error_ms``)."""
    lags = stride_lags(video, inferred, rate_hz=rate_hz, start=start, stop=stop)
    keep = ("strides", "hind_gap", "hind_first_td_error_ms", "hind_second_td_error_ms")
    return {k: lags[k] for k in keep if k in lags}


def score(video: np.ndarray, inferred: np.ndarray, *, rate_hz: float, start: int, stop: int,
          epoch_ms: np.ndarray | None = None) -> dict[str, Any]:
    """The metrics section 15.1 judges a re-spacing by: mean and hind IoU, per limb, touchdown order, and the hind-gap
    lags (:func:`hind_lags`: ``hind_gap``, earlier / later hind touchdown errors)."""
    from sledmj.imu.metrics import evaluate_stance

    ev = evaluate_stance(video, inferred, rate_hz=rate_hz, start=start, stop=stop, epoch_ms=epoch_ms)
    js = ev.to_json()
    per = js.get("iou_per_limb") or {}
    hind = [per.get(n) for n in ("LH", "RH")]
    lags = hind_lags(video, inferred, rate_hz=rate_hz, start=start, stop=stop)
    return {"iou_mean": ev.iou_mean, "iou_hind": float(np.mean(hind)) if None not in hind else None,
            "iou_per_limb": per, "footfalls": ev.footfalls_tested, "order_accuracy": js.get("order_accuracy"),
            "hind_gap": lags.get("hind_gap"), "hind_first_td_error_ms": lags.get("hind_first_td_error_ms"),
            "hind_second_td_error_ms": lags.get("hind_second_td_error_ms"), "lag_strides": lags.get("strides")}


def evaluate_respaced(model: StanceModel, recordings: list[Recording]) -> list[dict[str, Any]]:
    """Score ``model`` plainly and through :func:`respace` on each recording as ``python -m sledmj.imu evaluate`` does
    (held-out block of a training recording, all of an unseen one), the target gap from the model's training blocks."""
    from sledmj.imu.metrics import evaluate_stance
    from sledmj.imu.predict import evaluation_block, predict

    gap = model_gap(model, recordings)
    out = []
    for rec in recordings:
        block, why = evaluation_block(model, rec)
        kw = {"rate_hz": rec.rate_hz, "start": block.start, "stop": block.stop, "epoch_ms": rec.epoch_ms}
        plain = predict(model, rec, block=block, mirror_tta=False).full_stance(rec.n_samples)
        pred, counts = predict_respaced(model, rec, gap.gap_ms, block=block)
        inferred = pred.full_stance(rec.n_samples)
        ev = evaluate_stance(rec.stance, inferred, **kw).to_json()
        ev.update({"recording": rec.name, "file": rec.path.name, "block_kind": why, "hind_gap_target": gap.to_json(),
                   "respace": counts, "plain": score(rec.stance, plain, **kw), "respaced": score(rec.stance, inferred, **kw)})
        out.append(ev)
    return out


def _line(r: dict[str, Any]) -> str:
    pl, rs, c = r["plain"], r["respaced"], r["respace"]
    gp, gr = pl["hind_gap"] or {}, rs["hind_gap"] or {}
    return (f"{r['recording']} ({r['block_kind']}): IoU {pl['iou_mean']:.4f} -> {rs['iou_mean']:.4f}, hind "
            f"{pl['iou_hind']:.4f} -> {rs['iou_hind']:.4f} on {rs['footfalls']} footfalls; hind gap "
            f"{gp.get('inferred_mean_ms', float('nan')):.1f} -> {gr.get('inferred_mean_ms', float('nan')):.1f} ms "
            f"(video {gr.get('video_mean_ms', float('nan')):.1f}, target {r['hind_gap_target']['gap_ms']:.1f}); "
            f"respaced {c['respaced']} of {c['decided']} strides, order {pl['order_accuracy']} -> {rs['order_accuracy']}")


def main(argv: list[str] | None = None) -> int:
    from sledmj.imu import scoring_command

    return scoring_command(argv, "sledmj.imu.hindgap",
                           "Score a stance model through the hind-gap re-spacing (docs/imu-experiments.md section 15).",
                           "recording CSV files; the model's training recordings among them give its target gap",
                           evaluate_respaced, _line)


__all__ = ["HIND", "HindGap", "evaluate_respaced", "hind_lags", "main", "model_gap", "predict_respaced", "respace", "score",
           "stride_gaps_ms", "training_gap"]


if __name__ == "__main__":
    raise SystemExit(main())
