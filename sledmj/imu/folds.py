"""Validation folds inside a recording's training block (how recipes are chosen; ``docs/imu-experiments.md``).

Fold A trains on the first 70 % of the training block and scores its last 30 %; fold B trains on
the last 70 % and scores the first 30 % (0.5 s guard gaps). Nothing of the recording's test block
(by default its last 45 %) is read, and no other recording is scored::

    python -m sledmj.imu.folds Individual_1_GX010290_120_Hz.csv --fold A B [--members 1] [--steps 1200] \\
        [--no-mirror] [--no-canonical] [--gait-balance] [--hind-edge-weight W] [--hind-gap-weight W] [--hind-decoder family|gap] [--out DIR | --load DIR] [--json]

Each fold prints the mean stance IoU with and without mirror test-time averaging
(:func:`sledmj.imu.predict.predict`, ``mirror_tta``).

These folds hold out time, so their two parts run the same gaits in the same mix; folds that hold
out a gait family instead (train on the transverse strides, score the rotary ones, and the other
way round: what fails on an unseen dog) are :mod:`sledmj.imu.gaitfolds`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

from sledmj.cli import common
from sledmj.imu.hindorder import IDENTITY_RULES


def training_block_only(recording, config) -> Any:
    """The recording cut to its training block under ``config`` (a recording of that many samples)."""
    from sledmj.imu.train import plan_split

    train_block, _ = plan_split(recording, config)
    n = train_block.stop
    cut = lambda a: None if a is None else a[:n]  # noqa: E731
    return dataclasses.replace(recording, epoch_ms=cut(recording.epoch_ms), stance=cut(recording.stance),
                               force_raw_n=cut(recording.force_raw_n), accel_g=cut(recording.accel_g),
                               gyro_dps=cut(recording.gyro_dps), frame=cut(recording.frame))


def run_fold(recording, fold: str, config, model_config, out: Path | None = None, *, hind_decoder: str = "none",
             load: Path | None = None) -> dict[str, Any]:
    """Train (or, with ``load``, reuse the network an earlier ``out`` saved) and score one time fold.

    ``hind_decoder="family"`` also scores the plain prediction through :mod:`sledmj.imu.hinddecoder`, its
    classifier fitted on the fold's training part only; ``hind_decoder="gap"`` scores the plain prediction and
    its hind-gap re-spacing (:mod:`sledmj.imu.hindgap`, the target gap from the fold's training labels only).
    """
    from sledmj.imu.metrics import evaluate_stance
    from sledmj.imu.model import StanceModel
    from sledmj.imu.predict import evaluation_block, predict
    from sledmj.imu.train import TrainConfig, train

    inner = training_block_only(recording, TrainConfig())
    cfg = dataclasses.replace(config, test_fraction=0.3, test_at="end" if fold == "A" else "start")
    t0 = time.perf_counter()
    file = f"{recording.metadata.key}_fold_{fold}.pt"
    if load is not None:
        if not (load / file).is_file():
            raise ValueError(f"{load / file}: no saved network of fold {fold} (save one with --out)")
        model, steps_done, message = StanceModel.load(load / file).with_hind_identity(model_config.hind_identity), None, f"loaded {load / file}"
        seed = model.settings.get("train", {}).get("seed")
        if seed is not None and seed != cfg.seed:
            raise ValueError(f"{load / file}: saved with seed {seed}, not --seed {cfg.seed}")
    else:
        result = train([inner], cfg, model_config)
        model, steps_done, message = result.model, result.steps_done, result.message
    block, _ = evaluation_block(model, inner)

    def score(pred) -> dict[str, Any]:
        ev = evaluate_stance(inner.stance, pred.full_stance(inner.n_samples), rate_hz=inner.rate_hz, start=block.start,
                             stop=block.stop, epoch_ms=inner.epoch_ms)
        return {"iou_mean": ev.iou_mean, "footfalls": ev.footfalls_tested}

    scores = {"mirror_tta" if tta else "plain": score(predict(model, inner, block=block, mirror_tta=tta)) for tta in (False, True)}
    if hind_decoder == "family":
        from sledmj.imu.hinddecoder import model_classifier, predict_decoded

        clf = model_classifier(model, [inner])
        pred, dec = predict_decoded(model, inner, clf, block=block)
        scores["hind_decoder"] = {**score(pred), "decoder": dec, "classifier": clf.counts, "pair_mirrored": clf.pair_mirrored}
    if hind_decoder == "gap":
        from sledmj.imu.hindgap import model_gap, predict_respaced
        from sledmj.imu.hindgap import score as gap_score

        gap = model_gap(model, [inner])
        kw = {"rate_hz": inner.rate_hz, "start": block.start, "stop": block.stop, "epoch_ms": inner.epoch_ms}
        plain = predict(model, inner, block=block, mirror_tta=False).full_stance(inner.n_samples)
        pred, c = predict_respaced(model, inner, gap.gap_ms, block=block)
        scores["hind_gap"] = {"plain": gap_score(inner.stance, plain, **kw),
                              "respaced": gap_score(inner.stance, pred.full_stance(inner.n_samples), **kw),
                              "respace": c, "target": gap.to_json()}
    if out is not None and load is None:
        out.mkdir(parents=True, exist_ok=True)
        model.save(out / file)
    return {"recording": recording.name, "fold": fold, "block": block.to_json(), "seconds": time.perf_counter() - t0,
            "members": cfg.members, "steps": cfg.steps, "mirror": cfg.mirror, "canonical": cfg.canonical,
            "gait_balance": cfg.gait_balance, "seed": cfg.seed,
            "pair_mirror": cfg.pair_mirror, "hind_edge_weight": cfg.hind_edge_weight, "hind_edge_radius": cfg.hind_edge_radius,
            "hind_gap_weight": cfg.hind_gap_weight, "hind_gap_radius": cfg.hind_gap_radius,
            "hind_head": model_config.hind_head, "hind_order": model_config.hind_order,
            "hind_identity": model_config.hind_identity, "steps_done": steps_done, "message": message, **scores}


def add_fold_arguments(p: argparse.ArgumentParser, *, seed: int) -> None:
    """The training and scoring flags of both fold commands (this one and :mod:`sledmj.imu.gaitfolds`)."""
    p.add_argument("--members", type=int, default=1)
    p.add_argument("--steps", type=int, default=None)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seed", type=int, default=seed)
    p.add_argument("--no-mirror", action="store_true")
    p.add_argument("--max-minutes", type=float, default=45.0,
                   help="guard against a runaway run (default 45; a loaded machine must not cut a fold short)")
    p.add_argument("--gait-balance", action="store_true", help="gait-balanced window sampling (TrainConfig.gait_balance)")
    p.add_argument("--pair-mirror", action="store_true", help="pair-mirror augmentation (TrainConfig.pair_mirror)")
    p.add_argument("--hind-edge-weight", type=float, default=0.0,
                   help="extra cross-entropy weight next to hind label edges (TrainConfig.hind_edge_weight; 0: off)")
    p.add_argument("--hind-edge-radius", type=int, default=2, help="TrainConfig.hind_edge_radius, samples (default 2)")
    p.add_argument("--hind-gap-weight", type=float, default=0.0,
                   help="weight of the soft-onset hind-gap loss (TrainConfig.hind_gap_weight; 0: off)")
    p.add_argument("--hind-gap-radius", type=int, default=6, help="TrainConfig.hind_gap_radius, samples (default 6)")
    p.add_argument("--hind-head", choices=("rnn", "local"), default="rnn", help="ModelConfig.hind_head (default rnn)")
    p.add_argument("--hind-order", action="store_true",
                   help="hind-order outputs and their decoder (ModelConfig.hind_order, sledmj.imu.hindorder)")
    p.add_argument("--hind-identity", choices=IDENTITY_RULES, default="onset",
                   help="the hind-order decoder's identity rule (ModelConfig.hind_identity; default onset)")
    p.add_argument("--out", default=None, help="also save each fold's network here")
    p.add_argument("--load", default=None, help="reuse the networks an earlier --out saved here (no training)")
    p.add_argument("--hind-decoder", choices=("none", "family", "gap"), default="none",
                   help="also score through the structured hind decoder (family: sledmj.imu.hinddecoder) or the "
                        "hind-gap re-spacing (gap: sledmj.imu.hindgap)")


def fold_configs(args: argparse.Namespace, **extra):
    """``(TrainConfig, ModelConfig)`` of :func:`add_fold_arguments`' flags (``extra``: more TrainConfig fields)."""
    from sledmj.imu.model import ModelConfig
    from sledmj.imu.train import TrainConfig

    config = TrainConfig(members=args.members, threads=args.threads, seed=args.seed, mirror=not args.no_mirror,
                         gait_balance=args.gait_balance, pair_mirror=args.pair_mirror, max_minutes=args.max_minutes,
                         hind_edge_weight=args.hind_edge_weight, hind_edge_radius=args.hind_edge_radius,
                         hind_gap_weight=args.hind_gap_weight, hind_gap_radius=args.hind_gap_radius,
                         **({"steps": args.steps} if args.steps else {}), **extra)
    return config, ModelConfig(hind_head=args.hind_head, hind_order=args.hind_order,
                                 hind_identity=args.hind_identity)


def main(argv: list[str] | None = None) -> int:
    p = common.parser("python -m sledmj.imu.folds", "Validation folds inside a recording's training block.")
    p.add_argument("recordings", nargs="+")
    p.add_argument("--fold", nargs="+", choices=("A", "B"), default=["A", "B"])
    add_fold_arguments(p, seed=0)
    p.add_argument("--no-canonical", action="store_true")
    common.add_json(p, "the fold scores")
    common.add_recording_arguments(p)

    def run(args: argparse.Namespace) -> int:
        config, model_config = fold_configs(args, canonical=not args.no_canonical)
        rows = []
        for path in args.recordings:
            rec = common.load_recording_arg(path, args)
            for fold in args.fold:
                row = run_fold(rec, fold, config, model_config, Path(args.out) if args.out else None,
                               hind_decoder=args.hind_decoder, load=Path(args.load) if args.load else None)
                rows.append(row)
                print(json.dumps(row), file=sys.stderr, flush=True)
        if args.json:
            common.print_json({"folds": rows})
        else:
            for r in rows:
                print(f"{r['recording']} fold {r['fold']}: IoU {r['plain']['iou_mean']:.3f} (mirror TTA "
                      f"{r['mirror_tta']['iou_mean']:.3f}) on {r['plain']['footfalls']} footfalls, {r['seconds']:.0f} s"
                      + (f"; hind decoder {r['hind_decoder']['iou_mean']:.4f}" if "hind_decoder" in r else "")
                      + (f"; hind gap: hind IoU {r['hind_gap']['plain']['iou_hind']:.4f} -> "
                         f"{r['hind_gap']['respaced']['iou_hind']:.4f}" if "hind_gap" in r else ""))
        return 0

    return common.run(lambda: p, argv, runner=run)


if __name__ == "__main__":
    raise SystemExit(main())
