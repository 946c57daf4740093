"""Mirror test-time averaging: what ``predict(..., mirror_tta=True)`` computes, and the CLI's override."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from sledmj.data import load_recording  # noqa: E402
from sledmj.imu.frame import mirror_features, mirror_stance  # noqa: E402
from sledmj.imu.model import ModelConfig  # noqa: E402
from sledmj.imu.predict import predict  # noqa: E402
from sledmj.imu.train import TrainConfig, canonical_features, train  # noqa: E402
from sledmj.imu.windows import Block  # noqa: E402

IND1 = "Individual_1_GX010290_120_Hz.csv"
TINY = ModelConfig(conv_channels=8, hidden=16, layers=1)


@pytest.fixture(scope="module")
def tiny(data_dir: Path):
    rec = load_recording(data_dir / IND1)
    n = 1500
    cut = lambda a: None if a is None else a[:n]  # noqa: E731
    head = dataclasses.replace(rec, epoch_ms=cut(rec.epoch_ms), stance=cut(rec.stance), force_raw_n=cut(rec.force_raw_n),
                               accel_g=cut(rec.accel_g), gyro_dps=cut(rec.gyro_dps), frame=cut(rec.frame))
    # the raw frame keeps the test fast (a cut recording's alignment would be measured, with a bootstrap)
    config = TrainConfig(test_fraction=0.4, guard_s=0.3, batch=8, steps=20, lr=1e-2, threads=1, seed=0, members=1,
                         canonical=False)
    return rec, head, train([head], config, TINY).model


def test_mirror_tta_is_the_mean_of_the_plain_and_the_swapped_mirrored_probabilities(tiny) -> None:
    rec, head, model = tiny
    block = Block(950, 1500)
    x = canonical_features(head, None)
    expected = 0.5 * (model.predict_proba(x, block=block) + mirror_stance(model.predict_proba(mirror_features(x), block=block)))
    tta = predict(model, head, block=block, mirror_tta=True)
    plain = predict(model, head, block=block, mirror_tta=False)
    np.testing.assert_allclose(tta.probability, expected, rtol=1e-6, atol=1e-7)
    assert not np.allclose(tta.probability, plain.probability)  # a real network is not exactly mirror-equivariant
    # the model's stored setting is the default; an explicit argument overrides it
    np.testing.assert_array_equal(predict(model, head, block=block).probability, plain.probability)
    model.settings["mirror_tta"] = True
    try:
        np.testing.assert_array_equal(predict(model, head, block=block).probability, tta.probability)
    finally:
        model.settings.pop("mirror_tta")


def test_evaluate_mirror_tta_option_overrides_the_model(tiny, tmp_path: Path, data_dir: Path, capsys) -> None:
    from sledmj.cli.imu import main

    rec, head, model = tiny
    path = tmp_path / "tiny.pt"
    model.save(path)
    out = {}
    for flag in ("on", "off", None):
        argv = ["evaluate", IND1, "--model", str(path), "--block", "0:600", "--json", "--data", str(data_dir)]
        assert main(argv + (["--mirror-tta", flag] if flag else [])) == 0
        out[flag] = json.loads(capsys.readouterr().out)
    assert out["on"]["mirror_tta"] is True and out["off"]["mirror_tta"] is False and out[None]["mirror_tta"] is False
    assert out["off"]["iou_mean"] == out[None]["iou_mean"]
