"""``python -m sledmj.imu {align,train,predict,evaluate,delay}``: stance from the harness IMU (see :mod:`sledmj.imu`).

* ``align RECORDING.csv [...] [--json] [--write]`` -- the recording's harness frame and label
  clock (:mod:`sledmj.imu.frame`): ``lateral_axis``, ``mirrored``, ``label_offset_ms`` with its
  standard error, and how each was found (numpy only); ``--write`` stores them in the
  recording's TOML sidecar (``[imu]``; refused for the published recordings, whose alignment is
  in :mod:`sledmj.imu.reference`).
* ``train RECORDING.csv [...] --out MODEL`` -- train on each recording's training block (in the
  canonical frame, with mirror augmentation); writes MODEL and ``MODEL.json`` (settings, training
  time, held-out metrics of each recording).
* ``predict RECORDING.csv [--model MODEL] --out LABELS.csv`` -- inferred stance in the recording
  format (+ ``LABELS.toml`` metadata), so ``python -m sledmj.stats LABELS.csv`` runs on it; the
  recording may have no stance columns (IMU and force only).
* ``evaluate RECORDING.csv [...] [--model MODEL] [--block START:STOP] [--json]`` -- metrics against
  the video labels on the recording's held-out block (a recording the model never saw: all of
  it); ``--json`` prints ``iou_mean, iou_per_limb, order_accuracy, td_error_ms, lo_error_ms,
  footfalls_tested``, ``events`` (precision, recall, F1 at +-1 sample and +-20 ms),
  ``timing_bias_ms``, ``gait_confusion`` and details (one object, or ``{"recordings": [...]}``).
* ``delay RECORDING.csv [...] [--segments 6] [--model MODEL] [--json]`` -- how far the video labels
  sit from the IMU along the recording, per time segment, and their drift
  (:mod:`sledmj.imu.alignment`; numpy only, unless ``--model`` also profiles inferred labels).

Without ``--model``, ``predict`` and ``evaluate`` use ``$SLEDMJ_IMU_MODEL``, else the committed
``models/imu/stance_both.pt`` (both dogs, canonical frame). A bare published file name is looked
up in the data folder (``--data DIR``, else ``$SLEDMJ_DATA``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sledmj.atomic import atomic_write, atomic_write_json, json_safe
from sledmj.cli import common
from sledmj.errors import SledmjError


def build_parser() -> argparse.ArgumentParser:
    parser = common.parser("python -m sledmj.imu", "Stance from the harness IMU alone.")
    sub = parser.add_subparsers(dest="command", required=True)

    al = sub.add_parser("align", help="the recording's harness frame and label clock (no torch needed)")
    al.add_argument("recordings", nargs="+", help="recording CSV files")
    al.add_argument("--block", default=None, metavar="START:STOP", help="measure on these samples only")
    al.add_argument("--bootstrap", type=int, default=200, help="bootstrap resamples for the standard errors (default 200)")
    al.add_argument("--write", action="store_true", help="store the alignment in the recording's TOML sidecar ([imu])")
    common.add_json(al, "the alignment (several recordings: {\"recordings\": [...]})")
    common.add_recording_arguments(al)
    al.set_defaults(runner=run_align)

    tr = sub.add_parser("train", help="train a stance model on the training blocks of recordings")
    tr.add_argument("recordings", nargs="+", help="recording CSV files")
    tr.add_argument("--out", required=True, metavar="MODEL", help="model file to write (.pt); MODEL.json gets its record")
    tr.add_argument("--test-fraction", type=float, default=0.45, help="share of each recording held out (default 0.45; 0: none)")
    tr.add_argument("--test-at", choices=("end", "start"), default="end", help="where the held-out block lies (default end)")
    tr.add_argument("--guard-s", type=float, default=0.5, help="gap between training and held-out blocks, s (default 0.5)")
    tr.add_argument("--steps", type=int, default=None, help="optimiser steps")
    tr.add_argument("--window-s", type=float, default=None, help="training window length, s")
    tr.add_argument("--batch", type=int, default=None, help="windows per step")
    tr.add_argument("--lr", type=float, default=None, help="peak learning rate")
    tr.add_argument("--seed", type=int, default=None, help="random seed")
    tr.add_argument("--members", type=int, default=None, help="ensemble members, trained in parallel (seeds SEED, SEED+1, ...)")
    tr.add_argument("--threads", type=int, default=None, help="torch CPU threads per member")
    tr.add_argument("--threshold", type=_threshold, default=None,
                    help="stance threshold: a number in (0, 1), or 'calibrated' (per limb w/(1+w), w the class weight)")
    tr.add_argument("--max-minutes", type=float, default=None, help="stop training after this long")
    tr.add_argument("--hidden", type=int, default=None, help="recurrent units per direction")
    tr.add_argument("--layers", type=int, default=None, help="recurrent layers")
    tr.add_argument("--kind", choices=("gru", "lstm"), default=None, help="recurrent cell")
    tr.add_argument("--no-mirror", dest="mirror", action="store_false", default=None, help="no mirror augmentation")
    tr.add_argument("--raw-frame", dest="canonical", action="store_false", default=None,
                    help="train in each recording's own IMU frame and label clock (not the canonical ones)")
    tr.add_argument("--gait-balance", dest="gait_balance", action="store_true", default=None,
                    help="draw training windows balanced over the gaits of their strides")
    tr.add_argument("--pair-mirror", dest="pair_mirror", action="store_true", default=None,
                    help="also a copy of every recording with only the fore pair's contacts mirrored: the other gait "
                         "family (TrainConfig.pair_mirror; sledmj.imu.pairs)")
    tr.add_argument("--hind-order", dest="hind_order", action="store_true", default=None,
                    help="two more outputs, the first and second hind foot of each pair, decoded into LH / RH "
                         "(ModelConfig.hind_order; sledmj.imu.hindorder)")
    tr.add_argument("--mirror-tta", action="store_true", help="store mirror test-time averaging as the model's default")
    tr.add_argument("--quiet", action="store_true", help="no progress lines")
    common.add_json(tr, "the model's record (MODEL.json)")
    common.add_recording_arguments(tr)
    tr.set_defaults(runner=run_train)

    pr = sub.add_parser("predict", help="infer the stance of a recording; write it in the recording format")
    pr.add_argument("recording", help="recording CSV file")
    pr.add_argument("--model", default=None, help="model file from `train` (default: $SLEDMJ_IMU_MODEL, else models/imu/stance_both.pt)")
    pr.add_argument("--out", required=True, metavar="LABELS.csv", help="labels file to write (+ LABELS.toml)")
    _add_tta(pr)
    common.add_json(pr, "the files written")
    common.add_recording_arguments(pr)
    pr.set_defaults(runner=run_predict)

    ev = sub.add_parser("evaluate", help="score a model against the video labels, without leakage")
    ev.add_argument("recordings", nargs="+", help="recording CSV files")
    ev.add_argument("--model", default=None, help="model file from `train` (default: $SLEDMJ_IMU_MODEL, else models/imu/stance_both.pt)")
    ev.add_argument("--block", default=None, metavar="START:STOP",
                    help="samples to score (default: the held-out block, or all of an unseen recording)")
    _add_tta(ev)
    common.add_json(ev, "the metrics (several recordings: {\"recordings\": [...]})")
    common.add_recording_arguments(ev)
    ev.set_defaults(runner=run_evaluate)

    de = sub.add_parser("delay", help="does the labelling drift against the IMU along a recording? (no torch needed)")
    de.add_argument("recordings", nargs="+", help="recording CSV files")
    de.add_argument("--segments", type=int, default=6, help="equal time segments (default 6)")
    de.add_argument("--model", default=None, help="also profile this model's inferred labels (needs torch)")
    common.add_json(de, "the delay profiles (several recordings: {\"recordings\": [...]})")
    de.add_argument("--plot", default=None, metavar="FILE.png", help="also draw the delays per segment")
    common.add_recording_arguments(de)
    de.set_defaults(runner=run_delay)
    return parser


def _add_tta(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mirror-tta", choices=("on", "off"), default=None,
                   help="mirror test-time averaging (default: the model's stored setting)")


def _tta(args: argparse.Namespace) -> bool | None:
    return None if args.mirror_tta is None else args.mirror_tta == "on"


def _threshold(text: str) -> float | str:
    if text == "calibrated":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1) or 'calibrated', got {text!r}") from None


def _load(path: str, args: argparse.Namespace):
    return common.load_recording_arg(path, args)


def _load_any(path: str, args: argparse.Namespace):
    """``(recording, labelled)``: a recording with or without stance columns (:func:`sledmj.imu.labels.load_imu_recording`)."""
    from sledmj.data.registry import parse_limbs_option, resolve_metadata
    from sledmj.imu.labels import load_imu_recording

    p = common.recording_paths([str(path)], all_published=False, data=args.data)[0]
    meta = resolve_metadata(p, rate_hz=args.rate_hz, mass_kg=args.mass_kg, l0_m=args.l0_m,
                            limb_mapping=parse_limbs_option(args.limbs))
    return load_imu_recording(p, meta)


def default_model_path() -> Path:
    """``$SLEDMJ_IMU_MODEL``, else the checkout's ``models/imu/stance_both.pt``."""
    import os

    env = os.environ.get("SLEDMJ_IMU_MODEL")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "models" / "imu" / "stance_both.pt"


def _model(args: argparse.Namespace):
    from sledmj.imu.model import StanceModel

    path = Path(args.model) if args.model else default_model_path()
    if not args.model and not path.is_file():
        raise SledmjError(f"no --model given and no default model at {path}; pass --model MODEL or set SLEDMJ_IMU_MODEL")
    return StanceModel.load(path), path


def _options(args: argparse.Namespace, names: Sequence[str]) -> dict[str, Any]:
    return {n: getattr(args, n) for n in names if getattr(args, n) is not None}


def run_train(args: argparse.Namespace) -> int:
    from sledmj.imu.model import ModelConfig
    from sledmj.imu.train import TrainConfig, iter_info, train

    recs = [_load(p, args) for p in args.recordings]
    config = TrainConfig(test_fraction=args.test_fraction, test_at=args.test_at, guard_s=args.guard_s,
                         **_options(args, ("steps", "window_s", "batch", "lr", "seed", "members", "threads", "threshold", "max_minutes",
                                            "mirror", "canonical", "gait_balance", "pair_mirror")))
    model_config = ModelConfig(**_options(args, ("hidden", "layers", "kind", "hind_order")))
    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    result = train(recs, config, model_config, progress=progress)
    if args.mirror_tta:
        result.model.settings["mirror_tta"] = True
    out = Path(args.out)
    result.model.save(out)
    record = {"model": out.name, "size_bytes": out.stat().st_size, "model_config": model_config.to_json(),
              "settings": result.model.settings, "training": iter_info(result),
              "trained_on": [r.to_json() for r in result.model.trained_on], "held_out": {}}
    for rec in recs:
        if result.model.training_record(rec.path.name, rec.n_samples).test_block is not None:
            record["held_out"][rec.name] = _evaluate(result.model, rec, None)
    _write_json(out.with_suffix(".json"), record)
    if args.json:
        common.print_json(record)
        return 0
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} kB, {result.n_parameters} parameters) and "
          f"{out.with_suffix('.json')}; {result.message} in {result.seconds:.0f} s")
    for name, ev in record["held_out"].items():
        print(f"  {name} held-out: {_one_line(ev)}")
    return 0


def run_predict(args: argparse.Namespace) -> int:
    from sledmj.imu.labels import write_labels
    from sledmj.imu.predict import predict

    model, model_path = _model(args)
    rec, labelled = _load_any(args.recording, args)
    pred = predict(model, rec, mirror_tta=_tta(args))
    written = write_labels(rec, pred.stance, args.out, alignment=pred.alignment)
    seen = model.training_record(rec.path.name, rec.n_samples)
    note = f"; note: samples {seen.train_block[0]}-{seen.train_block[1]} were training data" if seen else ""
    al = pred.alignment.to_json() if pred.alignment else None
    if al:
        al.pop("how", None)
    if args.json:
        common.print_json({"labels": str(written[0]), "metadata": str(written[1]), "samples": rec.n_samples,
                           "seconds": pred.seconds, "model": str(model_path), "labelled_source": labelled,
                           "alignment": al, "training_block": list(seen.train_block) if seen else None})
        return 0
    frame = (f"; frame: lateral {al['lateral_axis']}, mirrored {al['mirrored']}, label clock {al['clock_offset_ms']:+.1f} ms "
             f"from canonical ({al['source']})") if al else ""
    print(f"wrote {written[0]} and {written[1]}: {rec.n_samples} samples inferred in {pred.seconds:.2f} s by "
          f"{model_path.name}{frame}{note}")
    return 0


def _evaluate(model, rec, block, mirror_tta: bool | None = None) -> dict[str, Any]:
    from dataclasses import replace

    from sledmj.imu.metrics import evaluate_stance
    from sledmj.imu.predict import evaluation_block, predict

    block, why = evaluation_block(model, rec, block)
    pred = predict(model, rec, block=block, mirror_tta=mirror_tta)
    ev = evaluate_stance(rec.stance, pred.full_stance(rec.n_samples), rate_hz=rec.rate_hz, start=block.start,
                         stop=block.stop, epoch_ms=rec.epoch_ms)
    out = ev.to_json()
    tta = bool(model.settings.get("mirror_tta", False)) if mirror_tta is None else mirror_tta
    out.update({"recording": rec.name, "file": rec.path.name, "block_kind": why, "predict_seconds": pred.seconds,
                "mirror_tta": tta})
    if pred.alignment is not None:
        al = pred.alignment.to_json()
        al.pop("how", None)
        out["alignment"] = al | {"label_shift_samples": pred.alignment.label_shift(rec.measured_rate_hz)}
        if pred.alignment.label_shift(rec.measured_rate_hz) != 0:
            # the same prediction left on the canonical clock (what a recording without labels gets)
            plain = replace(pred.alignment, label_offset_ms=pred.alignment.reference_offset_ms)
            p2 = predict(model, rec, block=block, alignment=plain, mirror_tta=mirror_tta)
            e2 = evaluate_stance(rec.stance, p2.full_stance(rec.n_samples), rate_hz=rec.rate_hz, start=block.start,
                                 stop=block.stop, epoch_ms=rec.epoch_ms).to_json()
            out["canonical_clock_only"] = {"iou_mean": e2["iou_mean"], "order_accuracy": e2["order_accuracy"],
                                           "events_f1_20ms": e2["events"]["20_ms"]["all"]["f1"],
                                           "timing_bias_ms": e2["timing_bias_ms"]["all"]}
    return json_safe(out)


def _one_line(ev: dict[str, Any]) -> str:
    f1 = ev.get("events", {}).get("20_ms", {}).get("all", {}).get("f1")
    extra = f", event F1 {f1:.3f} at +-20 ms" if f1 is not None else ""
    return (f"IoU {ev['iou_mean']:.3f} on {ev['footfalls_tested']} footfalls, order {100 * (ev['order_accuracy'] or 0):.1f} % "
            f"of {ev['strides_tested']} strides, TD {ev['td_error_ms']} ms, LO {ev['lo_error_ms']} ms (median |error|){extra}")


def run_evaluate(args: argparse.Namespace) -> int:
    from sledmj.imu.windows import Block

    model, _ = _model(args)
    results = []
    for path in args.recordings:
        rec, labelled = _load_any(path, args)
        if not labelled:
            raise SledmjError(f"{rec.path}: no stance columns; evaluate needs video labels (predict works without them)")
        block = Block.parse(args.block, rec.n_samples) if args.block else None
        results.append(_evaluate(model, rec, block, _tta(args)))
    if args.json:
        common.print_json(common.one_or_many(results, "recordings"))
    else:
        for ev in results:
            print(f"{ev['recording']} ({ev['block_kind']}, samples {ev['block'][0]}-{ev['block'][1]}): {_one_line(ev)}")
            g = ev["gait_comparison"]
            print(f"  gaits video {g['gaits']['video']}\n  gaits IMU   {g['gaits']['inferred']}\n"
                  f"  transition matrix |difference| {g['transition_abs_diff']} of {max(g['strides']['video'] - 1, 0)} pairs")
    return 0


def run_align(args: argparse.Namespace) -> int:
    from sledmj.imu.frame import measure_alignment, recording_alignment, write_sidecar_alignment
    from sledmj.imu.windows import Block

    results = []
    for path in args.recordings:
        rec, labelled = _load_any(path, args)
        if labelled:
            block = Block.parse(args.block, rec.n_samples) if args.block else None
            al = measure_alignment(rec, block=(block.start, block.stop) if block else None, bootstrap=args.bootstrap)
        else:
            al = recording_alignment(rec, labelled=False)
        stored = None
        try:
            known = recording_alignment(rec, labelled=False)
            if known.source in ("published", "sidecar"):
                stored = known.to_json()
                stored.pop("how", None)
        except SledmjError:
            stored = None
        entry = {"recording": rec.name, "file": rec.path.name, "labelled": labelled, **al.to_json(), "stored": stored}
        if args.write:
            entry["sidecar"] = str(write_sidecar_alignment(rec.path, al))
        results.append(json_safe(entry))
    if args.json:
        common.print_json(common.one_or_many(results, "recordings"))
        return 0
    for e in results:
        se = e["label_offset_se_ms"]
        how = e["how"]
        print(f"{e['recording']} ({e['file']}, {e['source']}):")
        print(f"  lateral_axis    {e['lateral_axis']}   ({how['lateral_axis']['method']})")
        m = how.get("mirrored", {})
        extra = ""
        if m.get("correlation") is not None:
            extra = f"; r {m['correlation']:+.3f} over {m['strides']} strides"
            if m.get("sign_agreement") is not None:
                extra += f", sign kept in {100 * m['sign_agreement']:.0f} % of resamples"
        print(f"  mirrored        {str(e['mirrored']).lower()}   ({m.get('method', '')}{extra})")
        lo = how.get("label_offset", {})
        extra = (f"; {lo['touchdowns']} touchdowns, r {lo['correlation']:.3f}, own peak {lo['own_peak_ms']:.0f} ms"
                 if "touchdowns" in lo else "")
        se_text = f" +- {se:.2f}" if se is not None else ""
        print(f"  label_offset_ms {e['label_offset_ms']:.2f}{se_text}   (canonical {e['reference_offset_ms']:.2f}: labels "
              f"{e['clock_offset_ms']:+.2f} ms earlier than the canonical clock; {lo.get('method', '')}{extra})")
        if e.get("stored"):
            s = e["stored"]
            print(f"  stored ({s['source']}): lateral {s['lateral_axis']}, mirrored {str(s['mirrored']).lower()}, "
                  f"label_offset_ms {s['label_offset_ms']:.2f}")
        if e.get("sidecar"):
            print(f"  wrote {e['sidecar']}")
    return 0


def run_delay(args: argparse.Namespace) -> int:
    from sledmj.imu.alignment import format_profile, recording_delay

    model = None
    if args.model:
        from sledmj.imu.model import StanceModel

        model = StanceModel.load(args.model)
    results, profiles, held_out = [], {}, {}
    for path in args.recordings:
        rec = _load(path, args)
        video = recording_delay(rec, segments=args.segments)
        entry = {"recording": rec.name, "file": rec.path.name, "video_labels": video.to_json()}
        text = [format_profile(video, f"{rec.name}, video labels")]
        if model is not None:
            from sledmj.imu.predict import predict

            inferred = recording_delay(rec, stance=predict(model, rec).stance, segments=args.segments)
            entry["inferred_labels"] = inferred.to_json()
            text.append(format_profile(inferred, f"{rec.name}, labels inferred by {Path(args.model).name}"))
            seen = model.training_record(rec.path.name, rec.n_samples)
            if seen is None or seen.test_block is not None:
                a, b = seen.test_block if seen else (0, rec.n_samples)
                held_out[rec.name] = (float(rec.time_s[a]), float(rec.time_s[b - 1]))
        results.append((json_safe(entry), "\n".join(text)))
        profiles[rec.name] = {"video labels": video} | ({f"inferred ({Path(args.model).name})": inferred} if model else {})
    if args.plot:
        from sledmj.figures.imu import label_delay_figure

        fig = label_delay_figure(profiles, held_out=held_out, title="Delay of the stance labels against the IMU, per time segment "
                                                 "(relative to each recording's average; + = labelled later)")
        try:
            fmt = Path(args.plot).suffix.lstrip(".") or "png"
            atomic_write(args.plot, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110, metadata={"Creator": "sledmj"}))
        except OSError as exc:
            raise common.cannot_write(args.plot, exc) from None
        print(f"wrote {args.plot}", file=sys.stderr)
    if args.json:
        common.print_json(common.one_or_many([r for r, _ in results], "recordings"))
    else:
        print("\n".join(t for _, t in results))
    return 0


def _write_json(path: Path, obj: Any) -> None:
    atomic_write_json(path, json_safe(obj))


def _needs_torch(runner: common.Runner) -> common.Runner:
    def run(args: argparse.Namespace) -> int | None:
        try:
            return runner(args)
        except ModuleNotFoundError as exc:
            if exc.name == "torch":
                raise SledmjError("sledmj.imu needs PyTorch: pip install 'sledmj[imu]'") from None
            raise

    return run


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv, runner=lambda args: _needs_torch(args.runner)(args))


if __name__ == "__main__":
    raise SystemExit(main())
