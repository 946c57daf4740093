"""Stance from the harness IMU alone: a bidirectional recurrent model of the four stance channels.

Needs the optional extra ``pip install sledmj[imu]`` (PyTorch, CPU) for training and prediction;
the windowing (:mod:`~sledmj.imu.windows`), metrics (:mod:`~sledmj.imu.metrics`), label
writing (:mod:`~sledmj.imu.labels`) and the label-delay check (:mod:`~sledmj.imu.alignment`)
are numpy-only and import without it.

* :mod:`sledmj.imu.windows` -- per-recording standardisation of ``ax, ay, az, gx, gy, gz``,
  contiguous time blocks, windows and stitching;
* :mod:`sledmj.imu.model` -- :class:`StanceNet` (conv front end + bidirectional GRU), ensembles, model files;
* :mod:`sledmj.imu.train` -- imbalance-aware training on a training block, leak checks;
  :mod:`sledmj.imu.sampling` -- gait-balanced window starts and time stretch (training options);
* :mod:`sledmj.imu.predict` -- prediction in the canonical frame, the block a model is scored on;
* :mod:`sledmj.imu.metrics` -- footfall IoU, touchdown order, TD/LO timing, gait comparison;
* :mod:`sledmj.imu.labels` -- probabilities to labels, labels to a recording CSV;
* :mod:`sledmj.imu.alignment` -- does the labelling drift against the IMU along a recording
  (label delay per time segment, clock drift; numpy only);
* :mod:`sledmj.imu.frame` -- the canonical harness frame and label clock: lateral axis, mirror
  and absolute label offset of a recording, mirror augmentation (numpy only);
  :mod:`sledmj.imu.reference` holds the canonical responses and the published recordings'
  alignments;
* :mod:`sledmj.imu.folds` -- validation folds inside a training block (how recipes are chosen).
* :mod:`sledmj.imu.gaitfolds` -- gait-held-out validation folds (train on one gait family, score the
  other).
* :mod:`sledmj.imu.pairs` -- pair-mirror augmentation (one limb pair's contacts mirrored: the other gait
  family; ``TrainConfig(pair_mirror=True)``, off in the committed models; numpy only).
* :mod:`sledmj.imu.hinddecoder` -- structured hind decoder: each stride's hind pair from the network's fore
  lead and a gait-family classifier at the hind impacts (a post-processor; not adopted, ``docs/imu-experiments.md``
  section 13; ``python -m sledmj.imu.hinddecoder RECORDING... --model MODEL``).
* :mod:`sledmj.imu.ceiling` -- oracle ceilings of a prediction (limb swap, timing bias, found footfalls,
  inter-limb lags) that say where its IoU is lost (a diagnostic, numpy only; ``python -m sledmj.imu.ceiling
  RECORDING... --model MODEL``, ``docs/imu-experiments.md`` section 14).
* :mod:`sledmj.imu.hindedges` -- hind-edge loss weighting (``TrainConfig(hind_edge_weight=...)``, off in the
  committed models; round 14, ``docs/imu-experiments.md`` section 16).
* :mod:`sledmj.imu.hindonset` -- soft-onset loss on the hind touchdown gap (``TrainConfig(hind_gap_weight=...)``, off
  in the committed models; round 15, ``docs/imu-experiments.md`` section 17).
* :mod:`sledmj.imu.hindorder` -- hind limbs by order of touchdown: two more outputs (the first and second hind
  foot of each pair, gait-invariant targets) and a decoder that takes the hind timing from them and one
  identity decision per stride from the limb outputs (``ModelConfig(hind_order=True)``, off in the committed
  models; rounds 16-19, ``docs/imu-experiments.md`` sections 18-21).
* :mod:`sledmj.imu.lags` -- inter-limb touchdown lags per stride, video against a prediction (numpy only).
* :mod:`sledmj.imu.hindgap` -- hind-gap re-spacing: a collapsed hind pair moved apart to the training
  labels' mean gap (a post-processor; not adopted, ``docs/imu-experiments.md`` section 15;
  ``python -m sledmj.imu.hindgap RECORDING... --model MODEL``).

Command line::

    python -m sledmj.imu align RECORDING.csv [...] [--json] [--write]
    python -m sledmj.imu train RECORDING.csv [...] --out MODEL [--test-fraction 0.45] [...]
    python -m sledmj.imu predict RECORDING.csv [--model MODEL] --out LABELS.csv   # default: stance_both.pt
    python -m sledmj.imu evaluate RECORDING.csv [...] [--model MODEL] [--block START:STOP] [--json]
    python -m sledmj.imu delay RECORDING.csv [...] [--segments 6] [--model MODEL] [--json]
    python -m sledmj.stats LABELS.csv          # the whole gait pipeline on inferred labels

Committed models (``models/imu/``, 1.35 MB each: an ensemble of three GRU networks, 340,908
float32 weights in all; each with a ``.json`` record of its settings, training time and held-out
metrics; every recording in the canonical frame and clock, with mirror augmentation), reproduced -- bit for bit on the
same torch build and thread count -- by (``--data`` pointing at the published recordings)::

    # trained on the first 55 % of Individual 1; its last 45 % is the held-out block
    python -m sledmj.imu train Individual_1_GX010290_120_Hz.csv --out models/imu/stance_individual_1.pt --max-minutes 45
    # the same for Individual 2
    python -m sledmj.imu train Individual_2_GX010293_125_Hz.csv --out models/imu/stance_individual_2.pt --max-minutes 45
    # both training blocks together (one model for the published recordings)
    python -m sledmj.imu train Individual_1_GX010290_120_Hz.csv Individual_2_GX010293_125_Hz.csv \
        --out models/imu/stance_both.pt --max-minutes 45

(``--max-minutes 45`` only lets every member finish its 1200 steps on a loaded 2-core machine;
``--mirror-tta`` is off, by the rule of ``docs/imu-experiments.md`` section 8) and scored with
``python -m sledmj.imu evaluate RECORDING.csv --model MODEL --json`` (held-out block of a training
recording; all of a recording the model never saw, e.g. Individual 2 with
``stance_individual_1.pt``: leave-one-dog-out).

(all other options at their defaults: :class:`sledmj.imu.train.TrainConfig`,
:class:`sledmj.imu.model.ModelConfig`).
"""

from __future__ import annotations

from typing import Any

from sledmj.imu.labels import binarise, write_labels
from sledmj.imu.metrics import Evaluation, evaluate_stance
from sledmj.imu.windows import CHANNELS, Block, Standardiser, features, split_blocks

_TORCH_NAMES = {
    "ModelConfig": "sledmj.imu.model",
    "StanceModel": "sledmj.imu.model",
    "StanceNet": "sledmj.imu.model",
    "TrainConfig": "sledmj.imu.train",
    "evaluation_block": "sledmj.imu.predict",
    "predict": "sledmj.imu.predict",
    "train": "sledmj.imu.train",
}

__all__ = ["CHANNELS", "Block", "Evaluation", "Standardiser", "binarise", "evaluate_stance", "features",
           "split_blocks", "write_labels", *_TORCH_NAMES]


def __getattr__(name: str) -> Any:
    """Import the torch-backed names on first use, so numpy-only users never import torch."""
    if name in _TORCH_NAMES:
        import importlib

        try:
            module = importlib.import_module(_TORCH_NAMES[name])
        except ModuleNotFoundError as exc:
            if exc.name == "torch":
                raise ModuleNotFoundError(
                    f"sledmj.imu.{name} needs PyTorch: pip install 'sledmj[imu]' (or pip install torch)", name="torch"
                ) from None
            raise
        return getattr(module, name)
    raise AttributeError(f"module 'sledmj.imu' has no attribute {name!r}")


def require_torch(prog: str, purpose: str = "") -> None:
    """Import PyTorch's part of the package, or raise a one-line :class:`~sledmj.errors.SledmjError`
    saying that ``prog`` needs it (``purpose``, e.g. ``" to predict"``) and how to install it."""
    from sledmj.errors import SledmjError

    try:
        import sledmj.imu.model  # noqa: F401
    except ModuleNotFoundError as exc:
        if exc.name == "torch":
            raise SledmjError(f"{prog} needs PyTorch{purpose}: pip install 'sledmj[imu]'") from None
        raise


def load_model(path: str, prog: str) -> Any:
    """The :class:`~sledmj.imu.model.StanceModel` saved at ``path``; a one-line error naming the file
    if there is none, or (:func:`require_torch`) naming ``prog`` if PyTorch is missing."""
    from pathlib import Path

    if not Path(path).is_file():
        raise ValueError(f"{path}: no such model file")
    require_torch(prog)
    from sledmj.imu.model import StanceModel

    return StanceModel.load(path)


def scoring_command(argv, prog: str, description: str, recordings_help: str, evaluate, line) -> int:
    """The command line of a diagnostic that scores a stance model's predictions of recordings
    (``python -m <prog> RECORDING... --model MODEL [--json]``): ``evaluate(model, recordings)`` gives
    one row per recording, printed as ``{"model", "recordings"}`` with ``--json``, else a ``line(row)`` each."""
    from sledmj.cli import common

    p = common.parser(f"python -m {prog}", description)
    p.add_argument("recordings", nargs="+", help=recordings_help)
    p.add_argument("--model", required=True, help="model file from `python -m sledmj.imu train`")
    common.add_json(p, "the metrics of each recording")
    common.add_recording_arguments(p)

    def run(args) -> int:
        model = load_model(args.model, prog)
        rows = evaluate(model, [common.load_recording_arg(r, args) for r in args.recordings])
        if args.json:
            from sledmj.atomic import json_safe

            common.print_json({"model": args.model, "recordings": json_safe(rows)})
        else:
            for r in rows:
                print(line(r))
        return 0

    return common.run(lambda: p, argv, runner=run)
