"""Oracle ceilings of a stance prediction: where its footfall IoU is lost (``docs/imu-experiments.md`` section 14).

A diagnostic, numpy only: each oracle repairs one kind of error of an inferred ``(n, 4)`` stance
matrix *with the video labels* and re-scores it with :func:`sledmj.imu.metrics.evaluate_stance`,
so the rise of the mean IoU is what a perfect fix of that kind could give. None of these can
be used as a predictor (they read the labels); they say which component a method must fix.

* **Pair swap** (:func:`pair_swap_oracle`, ``pairs`` ``"hind"`` / ``"fore"``): the inferred stance
  is segmented into strides (mid-flight to mid-flight, :func:`sledmj.data.strides.segment_stance`);
  in each stride whose two limbs of the pair both touch down at distinct samples in the prediction
  and in the video, the pair's two columns are swapped over the stride when the inferred order of
  the pair's touchdowns is the reverse of the video's (the first touchdown of each limb inside the
  stride's span). A perfect per-stride lead (hind) or family classifier given a right fore lead
  gives this; the footfalls' timing is the network's.
* **Constant bias** (:func:`bias_oracle`): per limb and event kind, the mean inferred-minus-video
  touchdown and liftoff error over the matched footfalls (samples, rounded to the nearest
  sample) is subtracted from every inferred footfall of that limb inside the block (a footfall
  kept at least one sample long).
* **Position or duration** (:func:`footfall_oracle`): each matched footfall moved to the video
  footfall's centre with its own duration kept, or given the video footfall's duration about its
  own centre: which part of a footfall's error (where it sits, how long it lasts) costs the IoU.
* **Found footfalls** (:func:`found_oracle`): every inferred footfall matched to a video footfall
  (:func:`sledmj.imu.metrics.match_intervals`) is replaced by the video footfall; an unmatched
  inferred footfall that overlaps a video footfall (a fragment of a split footfall) is dropped,
  the other unmatched ones kept. What is left is missed footfalls (IoU 0) and spurious ones.

:func:`stride_lags` compares the inter-limb touchdown lags of each video stride with the prediction's
(does the prediction follow the dog's stride-to-stride timing, or put a lag at a constant?).

:func:`ceilings` runs the ladder (each oracle alone and combined, the later ones applied to the
earlier ones' output); ``python -m sledmj.imu.ceiling RECORDING... --model MODEL [--json]``
scores a model's predictions as ``python -m sledmj.imu evaluate`` makes them; ``--gait-folds DIR``
scores saved gait-fold networks (:mod:`sledmj.imu.gaitfolds`) on their held-out family instead.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from sledmj.imu.lags import first_onset, stride_lags
from sledmj.imu.metrics import Interval, evaluate_stance, match_intervals, stance_intervals
from sledmj.model.legs import LIMBS

LH, LF, RF, RH = (LIMBS.index(n) for n in ("LH", "LF", "RF", "RH"))
PAIRS = {"hind": (LH, RH), "fore": (LF, RF)}


def pair_swap_oracle(video: np.ndarray, inferred: np.ndarray, *, rate_hz: float, start: int, stop: int,
                     pairs: tuple[str, ...] = ("hind",), mode: str = "order") -> tuple[np.ndarray, dict[str, int]]:
    """``(inferred', counts)``: the pair(s) swapped in every inferred stride whose pair order is the video's reversed.

    ``mode="samples"`` instead swaps wherever the swap makes more of the stride's samples of the pair's two
    columns agree with the video, whatever the order: what a decoder judged by the IoU alone can gain,
    including swaps of a smeared pair that leave the touchdown order wrong (section 13.3).
    ``counts``: ``strides`` segmented in the prediction, and per pair ``<pair>_decided`` (strides with
    distinct touchdowns of both limbs in both matrices) and ``<pair>_swapped``.
    """
    if mode not in ("order", "samples"):
        raise ValueError(f"mode must be 'order' or 'samples', got {mode!r}")
    from sledmj.data.strides import segment_stance
    from sledmj.errors import RecordingError

    video, out = np.asarray(video), np.array(inferred, dtype=np.int8, copy=True)
    counts: dict[str, int] = {"strides": 0}
    for p in pairs:
        if p not in PAIRS:
            raise ValueError(f"pair must be one of {sorted(PAIRS)}, got {p!r}")
        counts[f"{p}_decided"] = counts[f"{p}_swapped"] = 0
    try:
        seg = segment_stance(out[start:stop], rate_hz=rate_hz, source="inferred stance")
    except RecordingError:
        return out, counts
    src = out.copy()
    for s in seg.strides:
        a, b = start + s.start, start + s.end
        counts["strides"] += 1
        for p in pairs:
            i, j = PAIRS[p]
            pi, pj = a + s.touchdown[i], a + s.touchdown[j]
            vi, vj = first_onset(video[:, i], a, b), first_onset(video[:, j], a, b)
            if pi == pj or vi is None or vj is None or vi == vj:
                continue
            counts[f"{p}_decided"] += 1
            sl = slice(a, b + 1)
            if mode == "samples":
                keep = np.sum(src[sl, i] == video[sl, i]) + np.sum(src[sl, j] == video[sl, j])
                swapped = np.sum(src[sl, j] == video[sl, i]) + np.sum(src[sl, i] == video[sl, j])
                flip = bool(swapped > keep)
            else:
                flip = (pi < pj) != (vi < vj)
            if flip:
                out[sl, i], out[sl, j] = src[sl, j], src[sl, i]
                counts[f"{p}_swapped"] += 1
    return out, counts


def _column(intervals: list[Interval], base: np.ndarray, start: int, stop: int) -> np.ndarray:
    """``base`` with its samples ``[start, stop)`` replaced by the union of ``intervals`` (clipped to the block)."""
    col = np.array(base, dtype=np.int8, copy=True)
    col[start:stop] = 0
    for iv in intervals:
        col[max(iv.start, start) : min(iv.stop, stop)] = 1
    return col


def _matched(video_col: np.ndarray, inferred_col: np.ndarray, start: int, stop: int):
    v = [Interval(i.start + start, i.stop + start) for i in stance_intervals(video_col[start:stop])]
    p = [Interval(i.start + start, i.stop + start) for i in stance_intervals(inferred_col[start:stop])]
    return v, p, match_intervals(v, p)


def _limb_bias(video_col: np.ndarray, inferred_col: np.ndarray, start: int, stop: int) -> dict[str, float]:
    v, p, pairs = _matched(video_col, inferred_col, start, stop)
    td = [p[j].start - v[i].start for i, j, _ in pairs]
    lo = [p[j].stop - v[i].stop for i, j, _ in pairs]
    return {"touchdown": float(np.mean(td)) if td else float("nan"),
            "liftoff": float(np.mean(lo)) if lo else float("nan"), "n": len(pairs)}


def limb_biases(video: np.ndarray, inferred: np.ndarray, *, start: int, stop: int) -> dict[str, dict[str, float]]:
    """Per limb: mean inferred-minus-video ``touchdown`` and ``liftoff`` error over the matched footfalls, samples (nan: none)."""
    video, inferred = np.asarray(video), np.asarray(inferred)
    return {name: _limb_bias(video[:, k], inferred[:, k], start, stop) for k, name in enumerate(LIMBS)}


def bias_oracle(video: np.ndarray, inferred: np.ndarray, *, start: int, stop: int,
                pooled: bool = False) -> tuple[np.ndarray, dict[str, Any]]:
    """``(inferred', shifts)``: each limb's mean TD and LO error (rounded, samples) taken off its footfalls in the block.

    ``pooled``: one TD and one LO shift for every limb, the mean over all four limbs' matched footfalls
    (a clock or threshold offset of the whole dog, not a per-limb one).
    """
    video, inferred = np.asarray(video), np.asarray(inferred).astype(np.int8)
    out = inferred.copy()
    shifts: dict[str, Any] = {}
    per = [_limb_bias(video[:, k], inferred[:, k], start, stop) for k in range(4)]
    if pooled:
        n = sum(b["n"] for b in per)
        pool = {e: (sum(b[e] * b["n"] for b in per if b["n"]) / n if n else float("nan")) for e in ("touchdown", "liftoff")}
        per = [pool] * 4
    for k, name in enumerate(LIMBS):
        b = per[k]
        dtd = 0 if np.isnan(b["touchdown"]) else int(np.round(b["touchdown"]))
        dlo = 0 if np.isnan(b["liftoff"]) else int(np.round(b["liftoff"]))
        shifts[name] = {"touchdown": dtd, "liftoff": dlo}
        ivs = []
        for iv in stance_intervals(inferred[start:stop, k]):
            a, z = iv.start + start - dtd, iv.stop + start - dlo
            ivs.append(Interval(a, max(z, a + 1)))
        out[:, k] = _column(ivs, inferred[:, k], start, stop)
    return out, shifts


def footfall_oracle(video: np.ndarray, inferred: np.ndarray, *, start: int, stop: int, fix: str,
                    limbs: tuple[str, ...] = LIMBS) -> tuple[np.ndarray, dict[str, int]]:
    """``(inferred', counts)``: one part of every matched footfall's error of ``limbs`` taken away.

    ``fix="position"``: each matched footfall moved (its duration kept) so that its centre is the video
    footfall's (to the nearest sample): what is left is its duration error. ``fix="duration"``: each given
    the video footfall's duration about its own centre: what is left is its position error.
    Unmatched footfalls are left as they are.
    """
    if fix not in ("position", "duration"):
        raise ValueError(f"fix must be 'position' or 'duration', got {fix!r}")
    video, inferred = np.asarray(video).astype(np.int8), np.asarray(inferred).astype(np.int8)
    out = inferred.copy()
    counts = {"matched": 0}
    for k in (LIMBS.index(n) for n in limbs):
        v, p, pairs = _matched(video[:, k], inferred[:, k], start, stop)
        new = {j: p[j] for j in range(len(p))}
        for i, j, _ in pairs:
            if fix == "position":
                d = int(np.round(((p[j].start + p[j].stop) - (v[i].start + v[i].stop)) / 2.0))
                new[j] = Interval(p[j].start - d, p[j].stop - d)
            else:
                a = int(np.round((p[j].start + p[j].stop - len(v[i])) / 2.0))
                new[j] = Interval(a, a + len(v[i]))
        counts["matched"] += len(pairs)
        out[:, k] = _column(list(new.values()), inferred[:, k], start, stop)
    return out, counts


def found_oracle(video: np.ndarray, inferred: np.ndarray, *, start: int, stop: int,
                 limbs: tuple[str, ...] = LIMBS) -> tuple[np.ndarray, dict[str, int]]:
    """``(inferred', counts)``: matched footfalls at their video times, fragments dropped, spurious ones kept
    (only the columns of ``limbs``; the others are left as they are)."""
    video, inferred = np.asarray(video).astype(np.int8), np.asarray(inferred).astype(np.int8)
    out = inferred.copy()
    counts = {"matched": 0, "fragments_dropped": 0, "unmatched_kept": 0}
    for k in (LIMBS.index(n) for n in limbs):
        v, p, pairs = _matched(video[:, k], inferred[:, k], start, stop)
        used = {j for _, j, _ in pairs}
        ivs = [v[i] for i, _, _ in pairs]
        counts["matched"] += len(pairs)
        for j, iv in enumerate(p):
            if j in used:
                continue
            if any(min(iv.stop, w.stop) > max(iv.start, w.start) for w in v):
                counts["fragments_dropped"] += 1
            else:
                counts["unmatched_kept"] += 1
                ivs.append(iv)
        out[:, k] = _column(ivs, inferred[:, k], start, stop)
    return out, counts



def _score(video, inferred, *, rate_hz, start, stop, epoch_ms) -> dict[str, Any]:
    ev = evaluate_stance(video, inferred, rate_hz=rate_hz, start=start, stop=stop, epoch_ms=epoch_ms).to_json()
    tb = ev["timing_bias_ms"]["all"]
    return {"iou_mean": ev["iou_mean"], "iou_per_limb": ev["iou_per_limb"], "order_accuracy": ev["order_accuracy"],
            "stride_gait_accuracy": ev["stride_gait_accuracy"], "footfalls_tested": ev["footfalls_tested"],
            "footfalls_missed": ev["footfalls_missed"], "footfalls_spurious": ev["footfalls_spurious"],
            "td_bias_ms": tb["touchdown"]["bias"], "td_sd_ms": tb["touchdown"]["sd"],
            "lo_bias_ms": tb["liftoff"]["bias"], "lo_sd_ms": tb["liftoff"]["sd"],
            "timing_sd_ms": {limb: {"touchdown": ev["timing_bias_ms"][limb]["touchdown"]["sd"],
                                    "liftoff": ev["timing_bias_ms"][limb]["liftoff"]["sd"]} for limb in LIMBS}}


LADDER: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("network", ()),
    ("hind_swap", ("hind",)),
    ("hind_swap_samples", ("hind", "samples")),
    ("fore_swap", ("fore",)),
    ("both_swaps", ("hind", "fore")),
    ("bias", ("bias",)),
    ("bias_pooled", ("bias_pooled",)),
    ("hind_swap+bias", ("hind", "bias")),
    ("hind_swap+hind_position", ("hind", "hind_position")),
    ("hind_swap+hind_duration", ("hind", "hind_duration")),
    ("both_swaps+bias", ("hind", "fore", "bias")),
    ("found", ("found",)),
    ("found_fore", ("found_fore",)),
    ("found_hind", ("found_hind",)),
    ("both_swaps+found", ("hind", "fore", "found")),
)
"""The oracles scored by :func:`ceilings`: name and the steps applied in order (swaps, then bias or found;
``hind_swap_samples``: the hind swap by sample agreement, not order; ``bias_pooled``: one shift for all limbs; ``found_fore`` / ``found_hind``: only that pair's footfalls put at their
video times; ``hind_position`` / ``hind_duration``: each matched hind footfall's position / duration error taken away,
:func:`footfall_oracle`)."""


def ceilings(video: np.ndarray, inferred: np.ndarray, *, rate_hz: float, start: int = 0, stop: int | None = None,
             epoch_ms: np.ndarray | None = None) -> dict[str, dict[str, Any]]:
    """Every oracle of :data:`LADDER` on ``inferred`` against ``video`` over ``[start, stop)``: its scores and what it changed."""
    video, inferred = np.asarray(video).astype(np.int8), np.asarray(inferred).astype(np.int8)
    if video.shape != inferred.shape or video.ndim != 2 or video.shape[1] != 4:
        raise ValueError(f"video and inferred stance must both be (n, 4), got {video.shape} and {inferred.shape}")
    stop = video.shape[0] if stop is None else stop
    out = {}
    for name, steps in LADDER:
        y, info = inferred, {}
        swaps = tuple(s for s in steps if s in PAIRS)
        if swaps:
            y, c = pair_swap_oracle(video, y, rate_hz=rate_hz, start=start, stop=stop, pairs=swaps,
                                    mode="samples" if "samples" in steps else "order")
            info["swaps"] = c
        if "bias" in steps:
            y, info["shifts_samples"] = bias_oracle(video, y, start=start, stop=stop)
        if "bias_pooled" in steps:
            y, info["shifts_samples"] = bias_oracle(video, y, start=start, stop=stop, pooled=True)
        for fix in ("position", "duration"):
            if f"hind_{fix}" in steps:
                y, info["footfalls"] = footfall_oracle(video, y, start=start, stop=stop, fix=fix, limbs=("LH", "RH"))
        for step, limbs in (("found", LIMBS), ("found_fore", ("LF", "RF")), ("found_hind", ("LH", "RH"))):
            if step in steps:
                y, info["found"] = found_oracle(video, y, start=start, stop=stop, limbs=limbs)
        out[name] = _score(video, y, rate_hz=rate_hz, start=start, stop=stop, epoch_ms=epoch_ms) | info
    return out


def model_ceilings(model, recordings, *, predictor: Callable | None = None) -> list[dict[str, Any]]:
    """:func:`ceilings` and :func:`stride_lags` of ``model``'s predictions of each recording, on the block
    ``python -m sledmj.imu evaluate`` scores. ``predictor``: a stand-in for :func:`sledmj.imu.predict.predict`
    with its signature ``(model, recording, block=...)`` returning a prediction (e.g. one through a decoder)."""
    from sledmj.imu.predict import evaluation_block, predict

    rows = []
    for rec in recordings:
        block, why = evaluation_block(model, rec)
        pred = (predictor or predict)(model, rec, block=block)
        c = ceilings(rec.stance, pred.full_stance(rec.n_samples), rate_hz=rec.rate_hz, start=block.start,
                     stop=block.stop, epoch_ms=rec.epoch_ms)
        lags = stride_lags(rec.stance, pred.full_stance(rec.n_samples), rate_hz=rec.rate_hz, start=block.start,
                           stop=block.stop)
        rows.append({"recording": rec.name, "file": rec.path.name, "block_kind": why, "block": [block.start, block.stop],
                     "ceilings": c, "lags": lags})
    return rows


def gait_fold_ceilings(recording, folder, seeds) -> list[dict[str, Any]]:
    """:func:`ceilings` and :func:`stride_lags` of saved gait-fold networks (``python -m sledmj.imu.gaitfolds ... --out
    DIR``) on their held-out family's strides, scored as the fold CLI scores them (plain prediction)."""
    from pathlib import Path

    from sledmj.imu.gaitfolds import FOLDS, fold_data, masked_stance
    from sledmj.imu.model import StanceModel
    from sledmj.imu.predict import predict

    rows = []
    for fold in FOLDS:
        for seed in seeds:
            file = Path(folder) / f"{recording.metadata.key}_gaitfold_{fold}_seed{seed}.pt"
            if not file.is_file():
                raise ValueError(f"{file}: no saved network of gait fold {fold}, seed {seed}")
            _, canon, mask, counts = fold_data(recording, fold)
            video = masked_stance(canon.stance, mask)
            inferred = masked_stance(predict(StanceModel.load(file), canon).full_stance(canon.n_samples), mask)
            rows.append({"recording": recording.name, "fold": fold, "seed": seed, "block_kind": f"gait fold {fold}",
                         "block": [0, canon.n_samples],
                         "ceilings": ceilings(video, inferred, rate_hz=canon.rate_hz, epoch_ms=canon.epoch_ms),
                         "lags": stride_lags(video, inferred, rate_hz=canon.rate_hz, start=0, stop=canon.n_samples)})
    return rows


def main(argv: list[str] | None = None) -> int:
    import argparse

    from sledmj.cli import common

    p = common.parser("python -m sledmj.imu.ceiling",
                      "Oracle ceilings of a stance model's predictions: the IoU if its limb assignment, timing bias or "
                      "footfall timing were repaired from the labels (docs/imu-experiments.md section 14).")
    p.add_argument("recordings", nargs="+", help="labelled recording CSV files (held-out block of a training recording, "
                                                  "all of an unseen one, as `python -m sledmj.imu evaluate`)")
    p.add_argument("--model", help="model file from `python -m sledmj.imu train` (needed unless --gait-folds)")
    p.add_argument("--gait-folds", metavar="DIR", help="instead: the gait-fold networks saved in DIR by "
                   "`python -m sledmj.imu.gaitfolds ... --out DIR`, each on its held-out family")
    p.add_argument("--seeds", type=int, nargs="+", default=[13, 14], help="gait-fold seeds to read (default 13 14)")
    common.add_json(p, "every oracle's scores per recording")
    common.add_recording_arguments(p)

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from sledmj.imu import load_model, require_torch

        if args.gait_folds is None and args.model is None:
            raise ValueError("--model MODEL is needed (or --gait-folds DIR)")
        if args.gait_folds is not None:
            if not Path(args.gait_folds).is_dir():
                raise ValueError(f"{args.gait_folds}: no such folder (--gait-folds)")
            require_torch("sledmj.imu.ceiling", " to predict")
            model = None
        else:
            model = load_model(args.model, "sledmj.imu.ceiling")
        recs = [common.load_recording_arg(r, args) for r in args.recordings]
        if model is None:
            rows = [row for rec in recs for row in gait_fold_ceilings(rec, args.gait_folds, args.seeds)]
        else:
            rows = model_ceilings(model, recs)
        if args.json:
            from sledmj.atomic import json_safe

            common.print_json({"model": args.model, "gait_folds": args.gait_folds, "recordings": json_safe(rows)})
            return 0
        for r in rows:
            print(f"{r['recording']} ({r['block_kind']}{', seed %d' % r['seed'] if 'seed' in r else ''}, samples {r['block'][0]}-{r['block'][1]}):")
            for name, c in r["ceilings"].items():
                limbs = " ".join(f"{k} {v:.3f}" for k, v in c["iou_per_limb"].items())
                print(f"  {name:24s} IoU {c['iou_mean']:.4f} ({limbs}), order {100 * (c['order_accuracy'] or 0):.1f} %, "
                      f"missed {c['footfalls_missed']}, spurious {c['footfalls_spurious']}, "
                      f"TD {c['td_bias_ms']:+.1f} +- {c['td_sd_ms']:.1f} ms, LO {c['lo_bias_ms']:+.1f} +- {c['lo_sd_ms']:.1f} ms")
            for name, g in r["lags"].items():
                if isinstance(g, dict) and "slope" in g:
                    print(f"  lag {name:16s} video {g['video_mean_ms']:.1f} +- {g['video_sd_ms']:.1f} ms, inferred "
                          f"{g['inferred_mean_ms']:.1f} +- {g['inferred_sd_ms']:.1f} ms, r {g['correlation']:.2f}, slope {g['slope']:.2f}")
        return 0

    return common.run(lambda: p, argv, runner=run)


__all__ = ["LADDER", "PAIRS", "bias_oracle", "ceilings", "footfall_oracle", "found_oracle", "gait_fold_ceilings", "limb_biases", "main", "model_ceilings", "stride_lags",
           "pair_swap_oracle"]


if __name__ == "__main__":
    raise SystemExit(main())
