"""Hind-edge weighting of the training loss (``TrainConfig(hind_edge_weight=...)``; ``docs/imu-experiments.md`` 16).

On an unseen dog the networks collapse the hind pair: the two hind touchdowns are predicted
23-32 ms apart against ~45 ms in the video (section 14). The recipe's per-sample cross-entropy
charges a footfall whose onset is one or two samples off only those one or two samples, among
the ~1,000 of a window, so little of the gradient goes to *where* a hind footfall starts and
ends. This module marks the samples next to every hind touchdown and liftoff of the labels:
:func:`hind_edge_mask` is 1 on the hind limbs' columns within ``radius`` samples of a change of
that column's label (``radius`` samples on each side of the boundary, so ``2 * radius`` per
edge) and 0 elsewhere, the fore columns always 0. :func:`edge_weighted_ce` is the recipe's
weighted cross-entropy with the marked samples counted ``1 + weight`` times; the recipe's loss
(``sledmj.imu.train._loss``) takes it in place of its own and adds its soft Dice term::

    loss = mean(bce) + weight * mean(bce * mask) + dice_weight * dice

With ``weight = 0`` it equals the recipe's loss; the training code does not call it then, so the
committed recipe's arithmetic is untouched. The mask depends on the labels only (no random
draw), so switching it on changes no window, augmentation or initial weight of a seeded run.
"""

from __future__ import annotations

import numpy as np

from sledmj.model.legs import LIMBS

HIND = tuple(LIMBS.index(n) for n in ("LH", "RH"))
"""Stance columns of the hind limbs (:data:`sledmj.model.legs.LIMBS` order)."""


def hind_edge_mask(stance: np.ndarray, radius: int) -> np.ndarray:
    """``(n, 4)`` float32: 1 on a hind column within ``radius`` samples of one of its label changes, else 0.

    A label change between samples ``i - 1`` and ``i`` (a touchdown or a liftoff) marks samples
    ``i - radius .. i + radius - 1`` (clipped to the array). The first sample is no edge.
    """
    y = np.asarray(stance)
    if y.ndim != 2 or y.shape[1] != len(LIMBS):
        raise ValueError(f"hind_edge_mask: stance must have shape (n, {len(LIMBS)}), got {y.shape}")
    if int(radius) != radius or radius < 1:
        raise ValueError(f"hind_edge_mask: radius must be a whole number of samples >= 1, got {radius!r}")
    n = y.shape[0]
    mask = np.zeros(y.shape, dtype=np.float32)
    for k in HIND:
        col = (y[:, k] > 0.5).astype(np.int8)
        for i in np.flatnonzero(np.diff(col)) + 1:
            mask[max(0, i - radius) : min(n, i + radius), k] = 1.0
    return mask


def edge_weighted_ce(logits, y, pos_weight, mask, weight: float):
    """The recipe's weighted cross-entropy with the masked samples counted ``1 + weight`` times,
    ``mean(bce) + weight * mean(bce * mask)`` (module docstring; the recipe's loss adds its soft Dice
    term to it: ``sledmj.imu.train._loss(..., ce=...)``).

    ``logits``, ``y``, ``mask``: ``(batch, length, 4)`` tensors; ``pos_weight``: ``(4,)``.
    """
    import torch

    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, y, pos_weight=pos_weight, reduction="none")
    return bce.mean() + weight * (bce * mask).mean()


__all__ = ["HIND", "edge_weighted_ce", "hind_edge_mask"]
