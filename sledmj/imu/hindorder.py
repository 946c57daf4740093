"""Hind limbs by order of touchdown: gait-invariant targets and their decoder (``ModelConfig(hind_order=True)``).

On an unseen dog (and on a held-out gait family of one dog) the networks collapse the hind pair:
the two hind touchdowns are predicted 23-32 ms apart against ~45 ms in the video, though every
footfall is found (``docs/imu-experiments.md`` section 14). Which hind foot lands first changes
with the gait family and the lead; that the two hind feet land one after the other, ~45 ms
apart, does not. A network asked for ``LH`` and ``RH`` must solve both at once, and on a gait it
has not seen it blends them. This module gives it the part that does not change as its own target
(section 18):

* :func:`order_targets`: from a recording's ``(n, 4)`` stance labels, two more channels: the
  stance of the *first* hind foot of each hind pair and of the *second*. A hind pair is a
  touchdown of ``LH`` and one of ``RH`` that are each other's nearest and at most ``max_gap``
  samples apart (:func:`sledmj.imu.hindonset.hind_pairs`, the same rule as the hind-gap loss).
  The mask is 0 over every hind footfall that is in no pair, or in a pair whose two touchdowns
  fall on the same sample (its order is undefined), and 1 elsewhere. Mirroring a recording (left
  and right swapped) leaves both channels unchanged: they do not depend on the lead.
* :func:`order_loss`: the recipe's loss (weighted cross-entropy plus soft Dice) on the two order
  channels, with the mask; the network's four identity channels keep the recipe's loss.
* :func:`decode`: the four-limb stance probabilities from the network's six outputs. The order
  channels are binarised; each *first* run is paired with the *second* run that starts at or
  after it, within ``max_gap`` samples, nearest first. Which hind limb is the first is one
  decision per pair, read from the limb outputs ``p_LH``, ``p_RH``:

  - ``identity="onset"`` (the default, section 19): the soft onsets of ``p_LH`` and ``p_RH`` over
    the pair, the centroids of their rises ``max(p_j - p_{j-1}, 0)`` over the samples from
    ``ONSET_RADIUS`` before the first run's start to ``ONSET_RADIUS`` after the second's (the
    first's if unpaired); ``LH`` is first when its onset is earlier. A channel with no rise there,
    or equal onsets, falls back to the sum rule.
  - ``identity="sum"`` (round 16, section 18): ``LH`` is first when
    ``sum_first (p_LH - p_RH) - sum_second (p_LH - p_RH) >= 0`` (sums over each run's samples).

  The time axis is cut halfway between consecutive pairs, and in each piece the ``LH`` and ``RH``
  outputs are the first and second channels in that order or swapped. So the hind footfalls'
  *timing* comes from the order channels and only their *identity*, one decision per stride, from
  the limb outputs. The fore limbs' outputs are never changed; without any pair the limb outputs
  are returned unchanged.
"""

from __future__ import annotations

import numpy as np

from sledmj.imu.hindonset import MAX_GAP, hind_pairs
from sledmj.imu.labels import runs
from sledmj.model.legs import LIMBS

LH, RH = LIMBS.index("LH"), LIMBS.index("RH")
FIRST, SECOND = 4, 5
"""Output columns of the order channels in a six-output network."""
N_ORDER = 2
ONSET_RADIUS = 6
"""Samples before the first hind run and after the second in which ``identity="onset"`` seeks the limb onsets."""
IDENTITY_RULES = ("onset", "sum")


def order_targets(y: np.ndarray, max_gap: int = MAX_GAP) -> tuple[np.ndarray, np.ndarray]:
    """``(targets, mask)``, each ``(n, 2)`` float32, of ``(n, 4)`` stance labels (module docstring)."""
    y = np.asarray(y)
    if y.ndim != 2 or y.shape[1] != len(LIMBS):
        raise ValueError(f"order_targets: stance must have shape (n, {len(LIMBS)}), got {y.shape}")
    n = y.shape[0]
    targets = np.zeros((n, N_ORDER), dtype=np.float32)
    mask = np.ones((n, N_ORDER), dtype=np.float32)
    stop = {k: dict(runs(y[:, k] > 0.5, True)) for k in (LH, RH)}  # each footfall's end, by its touchdown
    paired: dict[int, set[int]] = {LH: set(), RH: set()}
    for _, tl, tr in hind_pairs(y[None].astype(np.float32), radius=1, max_gap=max_gap):
        t = {LH: int(tl), RH: int(tr)}
        for k in (LH, RH):
            paired[k].add(t[k])
        if tl == tr:
            for k in (LH, RH):
                mask[t[k] : stop[k][t[k]]] = 0.0
            continue
        first, second = (LH, RH) if tl < tr else (RH, LH)
        targets[t[first] : stop[first][t[first]], 0] = 1.0
        targets[t[second] : stop[second][t[second]], 1] = 1.0
    for k in (LH, RH):
        for a, b in stop[k].items():
            if a not in paired[k]:
                mask[a:b] = 0.0  # unpaired (or cut by the recording's start): which of the two it is, is unknown
    return targets, mask


def order_loss(logits, y, mask, pos_weight, dice_weight: float):
    """Masked weighted cross-entropy plus ``dice_weight`` x masked soft Dice of the two order channels.

    ``logits``, ``y``, ``mask``: ``(batch, length, 2)`` tensors; ``pos_weight``: ``(2,)``.
    """
    import torch

    ce = torch.nn.functional.binary_cross_entropy_with_logits(logits, y, pos_weight=pos_weight, reduction="none")
    ce = (ce * mask).sum() / mask.sum().clamp_min(1.0)
    if not dice_weight:
        return ce
    p = torch.sigmoid(logits) * mask
    ym = y * mask
    dice = 1.0 - (2.0 * (p * ym).sum(dim=1) + 1.0) / (p.sum(dim=1) + ym.sum(dim=1) + 1.0)
    return ce + dice_weight * dice.mean()


def _order_runs(prob: np.ndarray, threshold: float, min_stance: int, min_swing: int) -> tuple[list, list]:
    from sledmj.imu.labels import binarise

    # binarise takes four columns: the two order channels twice
    two = np.column_stack([prob[:, FIRST], prob[:, SECOND], prob[:, FIRST], prob[:, SECOND]])
    b = binarise(two, threshold=threshold, min_stance=min_stance, min_swing=min_swing)
    return runs(b[:, 0]), runs(b[:, 1])


def pairs_of_runs(first: list, second: list, max_gap: int = MAX_GAP) -> list[tuple[tuple[int, int], tuple[int, int] | None]]:
    """Each first-hind run with the second-hind run that starts at or after it within ``max_gap`` samples (or None).

    Greedy in time: a second run is used once, by the earliest first run it can pair with.
    """
    used: set[int] = set()
    out = []
    for a1, b1 in first:
        match = None
        for k, (a2, b2) in enumerate(second):
            if k not in used and a1 <= a2 <= a1 + max_gap:
                match = k
                break
        if match is not None:
            used.add(match)
        out.append(((int(a1), int(b1)), None if match is None else tuple(int(v) for v in second[match])))
    return out


def soft_onset(col: np.ndarray, lo: int, hi: int) -> float | None:
    """Centroid (sample index) of the rises ``max(col[j] - col[j - 1], 0)`` for ``j`` in ``[lo, hi)``; None without a rise."""
    lo, hi = max(int(lo), 1), min(int(hi), len(col))
    if hi <= lo:
        return None
    rise = np.maximum(np.diff(col[lo - 1 : hi]), 0.0)
    total = rise.sum()
    return None if total < 1e-6 else float((np.arange(lo, hi) * rise).sum() / total)


def lh_first(prob: np.ndarray, first: tuple[int, int], second: tuple[int, int] | None, identity: str = "onset") -> bool:
    """Whether ``LH`` is the first hind foot of the pair of runs ``first``, ``second`` (module docstring)."""
    d = prob[:, LH] - prob[:, RH]
    by_sum = bool(d[slice(*first)].sum() - (d[slice(*second)].sum() if second else 0.0) >= 0)
    if identity == "sum":
        return by_sum
    lo, hi = first[0] - ONSET_RADIUS, (second or first)[0] + ONSET_RADIUS + 1
    cl, cr = soft_onset(prob[:, LH], lo, hi), soft_onset(prob[:, RH], lo, hi)
    return by_sum if cl is None or cr is None or cl == cr else cl < cr


def decode(prob: np.ndarray, *, threshold: float | list[float] = 0.5, min_stance: int = 3, min_swing: int = 3,
           max_gap: int = MAX_GAP, identity: str = "onset") -> np.ndarray:
    """``(n, 4)`` stance probabilities ``LH, LF, RF, RH`` from ``(n, 6)`` outputs (module docstring)."""
    if identity not in IDENTITY_RULES:
        raise ValueError(f"identity must be one of {IDENTITY_RULES}, got {identity!r}")
    prob = np.asarray(prob, dtype=float)
    if prob.ndim != 2 or prob.shape[1] != len(LIMBS) + N_ORDER:
        raise ValueError(f"hind-order decoding needs (n, {len(LIMBS) + N_ORDER}) probabilities, got {prob.shape}")
    thr = float(np.mean([threshold[LH], threshold[RH]])) if np.ndim(threshold) else float(threshold)
    out = prob[:, : len(LIMBS)].copy()
    pairs = pairs_of_runs(*_order_runs(prob, thr, min_stance, min_swing), max_gap=max_gap)
    if not pairs:
        return out
    n = prob.shape[0]
    ends = [max(r1[1], r2[1]) if r2 else r1[1] for r1, r2 in pairs]
    for i, (r1, r2) in enumerate(pairs):
        lo = 0 if i == 0 else (ends[i - 1] + r1[0]) // 2
        hi = n if i == len(pairs) - 1 else (ends[i] + pairs[i + 1][0][0]) // 2
        a, b = (FIRST, SECOND) if lh_first(prob, r1, r2, identity) else (SECOND, FIRST)
        out[lo:hi, LH] = prob[lo:hi, a]
        out[lo:hi, RH] = prob[lo:hi, b]
    return out


__all__ = ["FIRST", "IDENTITY_RULES", "N_ORDER", "ONSET_RADIUS", "SECOND", "decode", "lh_first", "order_loss",
           "order_targets", "pairs_of_runs", "soft_onset"]
