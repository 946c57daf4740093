"""Gait-held-out validation folds inside a recording's training block (``docs/imu-experiments.md`` section 10).

The time folds of :mod:`sledmj.imu.folds` cut one dog's training block by time, so their
training and scored parts run the same gaits in the same mix, and they cannot see what fails
on an unseen dog: gallops the training dog does not run. A gait fold holds out a gait family:

* the training block is put in the canonical frame and on the canonical label clock
  (:func:`canonical_copy`) and segmented into labelled strides (mid-flight to mid-flight,
  :func:`sledmj.data.strides.segment_stance`, so every footfall lies wholly inside one stride);
  each stride is *transverse* (``TranL``, ``TranR``) or *rotary* (``RotL``, ``RotR``)
  (:data:`FAMILIES`, :func:`gait_mask`);
* the strides of the training family are spliced end to end at their mid-flight boundaries
  into one sequence (:func:`splice`): no sample of a held-out stride is in it, not even as
  unlabelled input. Its features are standardised over the spliced sequence itself, as those of a
  dog that runs only that gait would be; the model is trained on it with the given recipe
  (mirror augmentation included: both leads of the training family);
* the model predicts the whole block (standardised over the block, as an unseen dog is), and is
  scored on the footfalls of the held-out family's strides only: video and inferred stance are
  set to swing outside them (:func:`masked_stance`).

``T->R`` (train transverse, score rotary) is the situation of Individual 2's model (209 of 211
strides transverse) facing Individual 1; ``R->T`` is the other way round::

    python -m sledmj.imu.gaitfolds Individual_1_GX010290_120_Hz.csv --fold T-R R-T [--members 1] \\
        [--steps 1200] [--seed 7] [--gait-balance] [--hind-edge-weight W] [--hind-gap-weight W] [--hind-decoder family|gap] [--out DIR | --load DIR] [--json]

Each fold prints the mean stance IoU of the held-out family with and without mirror test-time
averaging (:func:`sledmj.imu.predict.predict`, ``mirror_tta``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sledmj.cli import common

if TYPE_CHECKING:  # pragma: no cover
    from sledmj.data.recording import Recording

FAMILIES: dict[str, frozenset[str]] = {
    "transverse": frozenset({"TranL", "TranR"}),
    "rotary": frozenset({"RotL", "RotR"}),
}
"""Gait families: a mirror image keeps a stride in its family (TranL <-> TranR, RotL <-> RotR)."""

FOLDS: dict[str, tuple[str, str]] = {"T-R": ("transverse", "rotary"), "R-T": ("rotary", "transverse")}
"""Fold name -> (family trained on, family scored)."""


def gait_mask(stance: np.ndarray, rate_hz: float, gaits: frozenset[str] | set[str], *,
              source: str = "stance") -> np.ndarray:
    """``(n,)`` bool: True on the samples of the labelled strides of ``stance`` whose gait is in ``gaits``.

    Strides run mid-flight to mid-flight (:func:`sledmj.data.strides.segment_stance`; ``end``
    inclusive), so a footfall is either wholly inside the mask or wholly outside it.
    """
    from sledmj.data.strides import segment_stance

    seg = segment_stance(np.asarray(stance), rate_hz=rate_hz, source=source)
    mask = np.zeros(np.asarray(stance).shape[0], dtype=bool)
    for s in seg.strides:
        if s.gait in gaits:
            mask[s.start : s.end + 1] = True
    return mask


def masked_stance(stance: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``stance`` with every sample outside ``mask`` set to swing (0)."""
    stance = np.asarray(stance)
    if mask.shape != (stance.shape[0],):
        raise ValueError(f"mask of shape {mask.shape} does not fit stance of {stance.shape[0]} samples")
    return (stance * mask[:, None]).astype(stance.dtype)


def canonical_copy(recording: Recording, alignment) -> Recording:
    """The recording with its IMU in the canonical frame and its labels on the canonical clock.

    A model trained with ``canonical=False`` on such copies sees what the canonical recipe sees
    (:func:`sledmj.imu.frame.canonical_imu`, :func:`sledmj.imu.frame.to_canonical_clock`).
    """
    from sledmj.imu.frame import canonical_imu, to_canonical_clock
    from sledmj.imu.windows import imu_matrix

    imu = canonical_imu(imu_matrix(recording), alignment)
    stance = to_canonical_clock(recording.stance, alignment, recording.measured_rate_hz).astype(np.int8)
    return dataclasses.replace(recording, stance=stance, accel_g=imu[:, :3].copy(), gyro_dps=imu[:, 3:].copy())


def splice(recording: Recording, mask: np.ndarray, *, tag: str) -> Recording:
    """The samples of ``recording`` where ``mask`` holds, end to end, on a uniform clock at its measured rate.

    The copy's path is the recording's with ``#tag`` appended (so a model records what it was
    trained on). Raises ValueError when fewer than two samples are selected.
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != (recording.n_samples,):
        raise ValueError(f"{recording.path}: mask of shape {mask.shape} does not fit {recording.n_samples} samples")
    idx = np.flatnonzero(mask)
    if idx.size < 2:
        raise ValueError(f"{recording.path}: the {tag} strides give {idx.size} sample(s); a gait fold needs strides to train on")
    epoch = float(recording.epoch_ms[0]) + 1000.0 * np.arange(idx.size) / recording.measured_rate_hz
    take = lambda a: None if a is None else np.array(a[idx])  # noqa: E731
    return dataclasses.replace(recording, path=Path(f"{recording.path}#{tag}"), epoch_ms=epoch,
                               stance=take(recording.stance), force_raw_n=take(recording.force_raw_n),
                               accel_g=take(recording.accel_g), gyro_dps=take(recording.gyro_dps),
                               frame=take(recording.frame))


def fold_data(recording: Recording, fold: str) -> tuple[Recording, Recording, np.ndarray, dict[str, Any]]:
    """``(spliced training copy, canonical block, scored mask, counts)`` of one gait fold.

    ``recording`` is cut to its training block under the default split first; nothing after it is read.
    """
    from sledmj.imu.folds import training_block_only
    from sledmj.imu.frame import recording_alignment
    from sledmj.imu.train import TrainConfig

    if fold not in FOLDS:
        raise ValueError(f"unknown gait fold {fold!r}; choose from {', '.join(FOLDS)}")
    train_family, score_family = FOLDS[fold]
    inner = training_block_only(recording, TrainConfig())
    canon = canonical_copy(inner, recording_alignment(inner))
    src = f"{recording.path} (training block)"
    train_mask = gait_mask(canon.stance, canon.rate_hz, FAMILIES[train_family], source=src)
    score_mask = gait_mask(canon.stance, canon.rate_hz, FAMILIES[score_family], source=src)
    if not score_mask.any():
        raise ValueError(f"{recording.path}: no {score_family} stride in the training block to score")
    spliced = splice(canon, train_mask, tag=train_family)
    counts = {"train_family": train_family, "score_family": score_family,
              "train_samples": int(train_mask.sum()), "score_samples": int(score_mask.sum()),
              "splices": int(np.count_nonzero(np.diff(np.flatnonzero(train_mask)) > 1)),
              "block": [0, inner.n_samples]}
    return spliced, canon, score_mask, counts


def _score(video: np.ndarray, pred, canon: Recording, score_mask: np.ndarray) -> dict[str, Any]:
    from sledmj.imu.metrics import evaluate_stance

    ev = evaluate_stance(video, masked_stance(pred.full_stance(canon.n_samples), score_mask),
                         rate_hz=canon.rate_hz, epoch_ms=canon.epoch_ms)
    js = ev.to_json()
    return {"iou_mean": ev.iou_mean, "footfalls": ev.footfalls_tested, "iou_per_limb": js.get("iou_per_limb"),
            "order_accuracy": js.get("order_accuracy"),
            "stride_gait_accuracy": js.get("stride_gait_accuracy"), "gait_confusion": js.get("gait_confusion")}


def run_gait_fold(recording: Recording, fold: str, config, model_config, *, hind_decoder: str = "none",
                  out: Path | None = None, load: Path | None = None) -> dict[str, Any]:
    """Train on one family's spliced strides (``config``, its split ignored) and score the other's (module docstring).

    ``hind_decoder="family"`` also scores the network's plain prediction through the structured hind
    decoder (:mod:`sledmj.imu.hinddecoder`), its classifier fitted on the spliced training strides only;
    ``hind_decoder="gap"`` scores it plainly and through the hind-gap re-spacing (:mod:`sledmj.imu.hindgap`), the
    target gap learned from the spliced training strides' labels only.
    ``out``: save the fold's network there; ``load``: reuse a network saved there by an earlier run
    of the same fold (nothing is trained; ``config`` is then only recorded).
    """
    from sledmj.imu.model import StanceModel
    from sledmj.imu.predict import predict
    from sledmj.imu.train import train

    from sledmj.imu.windows import samples_for

    spliced, canon, score_mask, counts = fold_data(recording, fold)
    if spliced.n_samples < samples_for(config.window_s, spliced.measured_rate_hz) + 2:
        raise ValueError(f"{recording.path}: its training block has only {spliced.n_samples} samples of "
                         f"{counts['train_family']} strides, less than one {config.window_s} s training window; "
                         f"no {fold} gait fold for this recording")
    cfg = dataclasses.replace(config, test_fraction=0.0, canonical=False)  # the copies are canonical already
    t0 = time.perf_counter()
    c0 = time.process_time()
    file = f"{recording.metadata.key}_gaitfold_{fold}_seed{cfg.seed}.pt"
    if load is not None:
        if not (load / file).is_file():
            raise ValueError(f"{load / file}: no saved network of gait fold {fold}, seed {cfg.seed} (save one with --out)")
        model, steps_done, message = StanceModel.load(load / file).with_hind_identity(model_config.hind_identity), None, f"loaded {load / file}"
    else:
        result = train([spliced], cfg, model_config)
        model, steps_done, message = result.model, result.steps_done, result.message
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            model.save(out / file)
    video = masked_stance(canon.stance, score_mask)
    scores = {"mirror_tta" if tta else "plain": _score(video, predict(model, canon, mirror_tta=tta), canon, score_mask)
              for tta in (False, True)}
    if hind_decoder == "family":
        from sledmj.imu.hinddecoder import fit_family, predict_decoded
        from sledmj.imu.windows import features

        clf = fit_family(features(spliced), spliced.stance, spliced.measured_rate_hz, source=str(spliced.path))
        pred, dec = predict_decoded(model, canon, clf)
        scores["hind_decoder"] = {**_score(video, pred, canon, score_mask), "decoder": dec, "classifier": clf.counts,
                                  "pair_mirrored": clf.pair_mirrored}
    if hind_decoder == "gap":
        from sledmj.imu.hindgap import predict_respaced, training_gap
        from sledmj.imu.hindgap import score as gap_score

        gap = training_gap([(spliced.stance, spliced.measured_rate_hz, str(spliced.path))])
        kw = {"rate_hz": canon.rate_hz, "start": 0, "stop": canon.n_samples, "epoch_ms": canon.epoch_ms}
        plain = masked_stance(predict(model, canon, mirror_tta=False).full_stance(canon.n_samples), score_mask)
        pred, c = predict_respaced(model, canon, gap.gap_ms)
        scores["hind_gap"] = {"plain": gap_score(video, plain, **kw),
                              "respaced": gap_score(video, masked_stance(pred.full_stance(canon.n_samples), score_mask), **kw),
                              "respace": c, "target": gap.to_json()}
    return {"recording": recording.name, "fold": fold, **counts, "seconds": time.perf_counter() - t0,
            "cpu_seconds_parent": time.process_time() - c0, "members": cfg.members, "seed": cfg.seed,
            "steps": cfg.steps, "mirror": cfg.mirror, "gait_balance": cfg.gait_balance, "pair_mirror": cfg.pair_mirror,
            "hind_edge_weight": cfg.hind_edge_weight, "hind_edge_radius": cfg.hind_edge_radius, "hind_gap_weight": cfg.hind_gap_weight,
            "hind_gap_radius": cfg.hind_gap_radius, "hind_head": model_config.hind_head, "hind_order": model_config.hind_order,
            "hind_identity": model_config.hind_identity,
            "steps_done": steps_done, "message": message, **scores}


def main(argv: list[str] | None = None) -> int:
    from sledmj.imu.folds import add_fold_arguments, fold_configs

    p = common.parser("python -m sledmj.imu.gaitfolds", "Gait-held-out validation folds inside a recording's training block.")
    p.add_argument("recordings", nargs="+")
    p.add_argument("--fold", nargs="+", choices=tuple(FOLDS), default=list(FOLDS))
    add_fold_arguments(p, seed=7)
    common.add_json(p, "the fold scores")
    common.add_recording_arguments(p)

    def run(args: argparse.Namespace) -> int:
        config, model_config = fold_configs(args)
        rows = []
        for path in args.recordings:
            rec = common.load_recording_arg(path, args)
            for fold in args.fold:
                row = run_gait_fold(rec, fold, config, model_config, hind_decoder=args.hind_decoder,
                                    out=Path(args.out) if args.out else None, load=Path(args.load) if args.load else None)
                rows.append(row)
                print(json.dumps(row), file=sys.stderr, flush=True)
        if args.json:
            common.print_json({"gait_folds": rows})
        else:
            for r in rows:
                print(f"{r['recording']} gait fold {r['fold']}: IoU {r['plain']['iou_mean']:.4f} (mirror TTA "
                      f"{r['mirror_tta']['iou_mean']:.4f}) on {r['plain']['footfalls']} {r['score_family']} footfalls, "
                      f"{r['seconds']:.0f} s" + (f"; hind decoder {r['hind_decoder']['iou_mean']:.4f}" if "hind_decoder" in r else "")
                      + (f"; hind gap: hind IoU {r['hind_gap']['plain']['iou_hind']:.4f} -> "
                         f"{r['hind_gap']['respaced']['iou_hind']:.4f}" if "hind_gap" in r else ""))
        return 0

    return common.run(lambda: p, argv, runner=run)


if __name__ == "__main__":
    raise SystemExit(main())
