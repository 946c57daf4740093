"""Timing of the IMU stance model: training, and prediction of a whole recording.

    python benchmarks/bench_imu.py [--data DIR] [--model MODEL] [--train-steps N] [--threads T] [--tiny] [--json]

* training: the committed model's own recipe (``TrainConfig()`` defaults on Individual 1's
  training block: an ensemble of members trained at once in worker processes);
  ``--train-steps N`` times only the first N steps and extrapolates to the full run (process
  start-up once, plus the slowest member's time per step; ``--train-steps 0`` skips training);
* prediction: load the model file, then infer all samples of each published recording (features,
  network, labels): the first (cold) call and the median of five warm calls;
* ``--tiny``: the unit tests' tiny training (``tests/test_imu_train.py``: a one-layer net with 16
  units on the first 3000 samples of Individual 1, 120 steps, one thread), whose wall time the
  test used to assert (under 60 s).

Targets (issue 6): training <= 10 min and prediction of a whole recording <= 5 s on the project's
2-core machine (the unit test of the committed model used to assert the 5 s). Timings on a shared machine vary with the other jobs on it; the load average is
printed with them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def tiny_training(rec, samples: int = 3000) -> dict[str, object]:
    """Wall time of the tiny training of ``tests/test_imu_train.py`` (the fixture ``tiny``)."""
    from sledmj.imu.model import ModelConfig
    from sledmj.imu.train import TrainConfig, train

    cut = lambda a: None if a is None else a[:samples]  # noqa: E731
    head = dataclasses.replace(rec, epoch_ms=cut(rec.epoch_ms), stance=cut(rec.stance), force_raw_n=cut(rec.force_raw_n),
                               accel_g=cut(rec.accel_g), gyro_dps=cut(rec.gyro_dps), frame=cut(rec.frame))
    config = TrainConfig(test_fraction=1 / 3, guard_s=0.3, window_s=1.0, batch=16, steps=120, lr=1e-2, threads=1, seed=0,
                         members=1)
    res = train([head], config, ModelConfig(conv_channels=8, hidden=16, layers=1))
    return {"samples": samples, "steps": res.steps_done, "seconds": res.seconds}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", help="data folder (else $SLEDMJ_DATA, else ../shared/data/sled-dogs)")
    parser.add_argument("--model", default=str(ROOT / "models" / "imu" / "stance_individual_1.pt"))
    parser.add_argument("--train-steps", type=int, default=None, help="time only this many training steps (0: skip)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads per member (default: the recipe's)")
    parser.add_argument("--members", type=int, default=None, help="ensemble members (default: the recipe's)")
    parser.add_argument("--tiny", action="store_true", help="also time the unit tests' tiny training")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    import torch

    from sledmj.data import load_recording, published_paths
    from sledmj.imu.model import StanceModel
    from sledmj.imu.predict import predict
    from sledmj.imu.train import TrainConfig, train

    data = args.data or os.environ.get("SLEDMJ_DATA") or ROOT.parent / "shared" / "data" / "sled-dogs"
    paths = published_paths(data)
    recs = [load_recording(p) for p in paths]
    out: dict[str, object] = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                              "torch": torch.__version__, "load_average_start": os.getloadavg()}

    full = TrainConfig(**{k: v for k, v in (("threads", args.threads), ("members", args.members)) if v is not None})
    steps = full.steps if args.train_steps is None else args.train_steps
    if steps:
        cfg = dataclasses.replace(full, steps=steps)
        res = train([recs[0]], cfg)
        slowest = max(res.model.settings["member_seconds"])
        per_step = slowest / res.steps_done
        startup = res.seconds - slowest  # worker start-up and collection (0 for one member in-process)
        out["train"] = {"recording": recs[0].name, "steps_timed": res.steps_done, "threads": cfg.threads,
                        "members": cfg.members, "seconds": res.seconds, "startup_seconds": startup,
                        "seconds_per_step": per_step,
                        "full_run_seconds": startup + per_step * full.steps if steps != full.steps else res.seconds,
                        "full_run_steps": full.steps}

    if args.tiny:
        out["tiny_train"] = tiny_training(recs[0])

    t0 = time.perf_counter()
    model = StanceModel.load(args.model)
    load_s = time.perf_counter() - t0
    out["model"] = {"file": str(Path(args.model).relative_to(ROOT)) if Path(args.model).is_relative_to(ROOT) else args.model,
                    "bytes": Path(args.model).stat().st_size, "load_seconds": load_s}
    pred = []
    for rec in recs:
        cold = predict(model, rec).seconds
        warm = [predict(model, rec).seconds for _ in range(5)]
        pred.append({"recording": rec.name, "samples": rec.n_samples, "cold_seconds": cold,
                     "warm_median_seconds": statistics.median(warm)})
    out["predict_whole_recording"] = pred
    out["load_average_end"] = os.getloadavg()

    if args.json:
        print(json.dumps(out, indent=2))
    else:
        if "train" in out:
            t = out["train"]
            print(f"training ({t['recording']}, {t['members']} member(s) at once, {t['threads']} thread(s) each): "
                  f"{t['steps_timed']} steps in {t['seconds']:.1f} s ({t['startup_seconds']:.1f} s start-up, "
                  f"{t['seconds_per_step']:.3f} s/step) -> full {t['full_run_steps']}-step run {t['full_run_seconds'] / 60:.1f} min")
        if "tiny_train" in out:
            t = out["tiny_train"]
            print(f"tiny training ({t['samples']} samples, {t['steps']} steps, 1 thread): {t['seconds']:.1f} s")
        print(f"model file {out['model']['bytes'] / 1024:.0f} kB, loaded in {load_s:.2f} s")
        for p in pred:
            print(f"predict {p['recording']} ({p['samples']} samples): cold {p['cold_seconds']:.2f} s, "
                  f"warm {p['warm_median_seconds']:.3f} s")
        print(f"load average {out['load_average_start']} -> {out['load_average_end']} on {out['cpus']} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
