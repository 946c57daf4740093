"""Stance predicted by a trained model: on a recording's block, in the canonical harness frame
(:class:`Prediction`, :func:`predict`), and the block a model is scored on (:func:`evaluation_block`)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import torch

from sledmj.imu.labels import binarise
from sledmj.imu.frame import Alignment, from_canonical_clock, mirror_features, mirror_stance, recording_alignment
from sledmj.imu.model import StanceModel
from sledmj.imu.train import canonical_features
from sledmj.imu.windows import Block

if TYPE_CHECKING:  # pragma: no cover
    from sledmj.data.recording import Recording


@dataclass(frozen=True, eq=False)
class Prediction:
    """Inferred stance of one recording (or one block of it).

    Attributes:
        block: the samples predicted.
        probability: ``(len(block), 4)`` stance probabilities, ``LH, LF, RF, RH``.
        stance: ``(len(block), 4)`` int8 labels after :func:`binarise`.
        seconds: wall-clock time of feature extraction + network + labels, s.
        alignment: the recording's frame and clock the prediction used (None: raw frame, legacy model).
    """

    block: Block
    probability: np.ndarray
    stance: np.ndarray
    seconds: float
    alignment: Alignment | None = None

    def full_stance(self, n: int) -> np.ndarray:
        """``(n, 4)`` stance with the predicted block filled in (zeros, i.e. swing, elsewhere)."""
        out = np.zeros((n, 4), dtype=np.int8)
        out[self.block.slice] = self.stance
        return out


def predict(model: StanceModel, recording: Recording, *, block: Block | None = None,
            alignment: Alignment | None = None, mirror_tta: bool | None = None,
            post: Callable[[np.ndarray, np.ndarray, float], np.ndarray] | None = None) -> Prediction:
    """Infer the stance of ``recording`` (default: all of it) from its IMU alone.

    A model trained in the canonical frame (``settings["frame"] == "canonical"``) sees the
    recording in that frame (``alignment``, default :func:`sledmj.imu.frame.recording_alignment`),
    and its output is moved from the canonical clock back onto the recording's label clock.
    ``mirror_tta`` (default: the model's ``settings["mirror_tta"]``, else off) also runs the
    network on the mirrored recording and averages its left/right-swapped probabilities in.
    ``post(prob, x, rate_hz)``: a post-processing of the block's probabilities on the network's
    clock (``x`` the block's features), before the move back to the label clock (e.g.
    :func:`sledmj.imu.hinddecoder.decode`).
    """
    t0 = time.perf_counter()
    torch.set_num_threads(int(model.settings.get("train", {}).get("threads", 2)))
    block = Block(0, recording.n_samples) if block is None else block
    s = model.settings
    canonical = s.get("frame") == "canonical"
    if canonical and alignment is None:
        alignment = recording_alignment(recording)
    x = canonical_features(recording, alignment if canonical else None)
    prob = model.predict_proba(x, block=block)
    if mirror_tta is None:
        mirror_tta = bool(s.get("mirror_tta", False))
    if mirror_tta:
        prob = 0.5 * (prob + mirror_stance(model.predict_proba(mirror_features(x), block=block)))
    if post is not None:
        prob = post(prob, x[block.slice], recording.measured_rate_hz)
    if canonical and alignment is not None:
        prob = from_canonical_clock(prob, alignment, recording.measured_rate_hz)
    stance = binarise(prob, threshold=s["threshold"], min_stance=s["min_stance"], min_swing=s["min_swing"])
    return Prediction(block=block, probability=prob, stance=stance, seconds=time.perf_counter() - t0,
                      alignment=alignment if canonical else None)


def predict_post_processed(model: StanceModel, recording: Recording, process: Callable[..., tuple[np.ndarray, dict]], *,
                           block: Block | None = None, alignment: Alignment | None = None) -> tuple[Prediction, dict]:
    """:func:`predict` (plain, no mirror TTA) with a post-processor that also reports what it did.

    ``process(prob, x, rate_hz, threshold=, min_stance=, min_swing=)`` (the model's binarisation
    settings) returns ``(prob, counts)`` on the network's clock; the result is ``(prediction, counts)``.
    """
    st = model.settings
    kw = {"threshold": st["threshold"], "min_stance": st["min_stance"], "min_swing": st["min_swing"]}
    counts: dict = {}

    def post(prob, x, rate_hz):
        out, c = process(prob, x, rate_hz, **kw)
        counts.update(c)
        return out

    return predict(model, recording, block=block, alignment=alignment, mirror_tta=False, post=post), counts


def evaluation_block(model: StanceModel, recording: Recording, requested: Block | None = None) -> tuple[Block, str]:
    """The block to score ``model`` on in ``recording``, and why, refusing any leak.

    A recording the model never saw is scored whole (or on ``requested``). For a training
    recording the default is its held-out test block; a requested block that overlaps the
    training block is refused.

    Raises:
        ValueError: the requested block overlaps training samples, or the recording was
            trained on whole (no held-out block).
    """
    record = model.training_record(Path(recording.path).name, recording.n_samples)
    if record is None:
        return (requested or Block(0, recording.n_samples)), "unseen recording"
    train_block = Block(*record.train_block)
    if requested is None:
        if record.test_block is None:
            raise ValueError(
                f"{recording.path}: the model was trained on all of this recording; there is no held-out block to score"
            )
        return Block(*record.test_block), "held-out block"
    if requested.overlaps(train_block):
        raise ValueError(
            f"{recording.path}: block [{requested.start}, {requested.stop}) overlaps the model's training block "
            f"[{train_block.start}, {train_block.stop}); scoring it would leak training data"
        )
    return requested, "requested block (disjoint from training)"


__all__ = ["Prediction", "evaluation_block", "predict", "predict_post_processed"]
