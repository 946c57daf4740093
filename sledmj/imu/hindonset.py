"""A soft-onset loss on the hind touchdown gap (``TrainConfig(hind_gap_weight=...)``; ``docs/imu-experiments.md`` 17).

On an unseen dog (and on a held-out gait family of one dog) the networks collapse the hind pair:
the two hind touchdowns are predicted 23-32 ms apart against ~45 ms in the video (section 14).
The recipe's per-sample loss never sees that gap as a quantity; this module makes it one.

* :func:`hind_pairs` finds, in each training window's labels, the *hind pairs*: a touchdown of
  ``LH`` and one of ``RH`` that are each other's nearest (mutual nearest neighbours) and at most
  ``max_gap`` samples apart (one stride's two hind touchdowns), both at least ``radius + 1``
  samples from the window's start and ``radius`` from its end. A touchdown is the first stance
  sample of a run (``y[t - 1] = 0``, ``y[t] = 1``). Labels only: no random draw.
* :func:`soft_onset_offsets`: for limb ``k`` and its labelled touchdown ``t``, the *soft onset*
  of the predicted stance probability ``p`` is the centroid of its rises near ``t``::

      r_j = max(p_j - p_{j-1}, 0),  j = t - radius .. t + radius
      o   = sum_j (j - t) r_j / (sum_j r_j + eps)        (samples, relative to t)

  A clean step of ``p`` from 0 to 1 at sample ``t + d`` gives ``o = d`` exactly; falls (a liftoff)
  do not count; no rise at all gives ``o ~ 0`` (no pull either way). ``o`` is differentiable in ``p``.
* :func:`hind_gap_loss`: the predicted gap minus the label's gap is ``o_RH - o_LH`` (the labelled
  touchdowns cancel), penalised by a smooth L1 (Huber, ``beta = 1`` sample) and averaged over the
  batch's pairs (0 when there is none). It is signed, so a reversed or collapsed pair costs, and
  it is invariant to moving both onsets together: it supervises the *spacing* of the pair, not
  where the pair sits (which the per-sample loss already charges).

The training loss is ``recipe loss + hind_gap_weight * hind_gap_loss``; with the weight 0 the
training code does not call this module, so the committed recipe's arithmetic is untouched.
"""

from __future__ import annotations

import numpy as np

from sledmj.model.legs import LIMBS

LH, RH = LIMBS.index("LH"), LIMBS.index("RH")
EPS = 1e-3
"""Added to the sum of rises, so a window without a predicted rise gives a finite offset near 0."""
MAX_GAP = 18
"""Most samples between the two touchdowns of a hind pair (0.15 s at 120 Hz; the video gaps are 45 +- 9 ms)."""


def _touchdowns(col: np.ndarray) -> np.ndarray:
    c = np.asarray(col) > 0.5
    return np.flatnonzero(~c[:-1] & c[1:]) + 1


def hind_pairs(y: np.ndarray, radius: int, max_gap: int = MAX_GAP) -> np.ndarray:
    """``(m, 3)`` int64 rows ``(window, t_LH, t_RH)`` of the labelled hind pairs of ``(batch, length, 4)`` stance.

    See the module docstring for the pairing rule. ``radius`` and ``max_gap`` are whole samples >= 1.
    """
    y = np.asarray(y)
    if y.ndim != 3 or y.shape[2] != len(LIMBS):
        raise ValueError(f"hind_pairs: stance must have shape (batch, length, {len(LIMBS)}), got {y.shape}")
    for name, v in (("radius", radius), ("max_gap", max_gap)):
        if int(v) != v or v < 1:
            raise ValueError(f"hind_pairs: {name} must be a whole number of samples >= 1, got {v!r}")
    length = y.shape[1]
    rows = []
    for b in range(y.shape[0]):
        ok = lambda t: t[(t >= radius + 1) & (t <= length - 1 - radius)]  # noqa: E731
        tl, tr = ok(_touchdowns(y[b, :, LH])), ok(_touchdowns(y[b, :, RH]))
        if not tl.size or not tr.size:
            continue
        near_r = tr[np.abs(tr[None, :] - tl[:, None]).argmin(axis=1)]  # each LH touchdown's nearest RH one
        near_l = tl[np.abs(tl[None, :] - tr[:, None]).argmin(axis=1)]
        for a, c in zip(tl, near_r):
            if abs(int(c) - int(a)) <= max_gap and near_l[np.searchsorted(tr, c)] == a:
                rows.append((b, int(a), int(c)))
    return np.array(rows, dtype=np.int64).reshape(-1, 3)


def soft_onset_offsets(prob, window, t, limb: int, radius: int):
    """Soft onsets (samples, relative to each ``t``) of ``prob[window, :, limb]`` near ``t`` (module docstring).

    ``prob``: ``(batch, length, 4)`` tensor of stance probabilities; ``window``, ``t``: ``(m,)`` long tensors.
    """
    import torch

    j = torch.arange(-radius, radius + 1, device=prob.device)
    idx = t[:, None] + j[None, :]
    col = prob[..., limb]
    rise = torch.relu(col[window[:, None], idx] - col[window[:, None], idx - 1])
    return (rise * j.to(prob.dtype)).sum(dim=1) / (rise.sum(dim=1) + EPS)


def hind_gap_loss(logits, y, radius: int, max_gap: int = MAX_GAP):
    """Mean smooth-L1 error (samples) of the predicted hind touchdown gap against the label's (module docstring).

    ``logits``: ``(batch, length, 4)`` tensor; ``y``: its ``(batch, length, 4)`` labels (numpy or tensor).
    """
    import torch

    pairs = torch.from_numpy(hind_pairs(np.asarray(y), radius, max_gap))
    if not len(pairs):
        return logits.sum() * 0.0
    prob = torch.sigmoid(logits)
    w = pairs[:, 0]
    err = soft_onset_offsets(prob, w, pairs[:, 2], RH, radius) - soft_onset_offsets(prob, w, pairs[:, 1], LH, radius)
    return torch.nn.functional.smooth_l1_loss(err, torch.zeros_like(err), beta=1.0)


def check_config(weight: float, radius: int) -> None:
    """ValueError unless ``weight >= 0`` and ``radius`` is a whole number of samples >= 1."""
    if weight < 0 or int(radius) != radius or radius < 1:
        raise ValueError(f"hind_gap_weight must be >= 0 and hind_gap_radius a whole number >= 1, got {weight!r}, {radius!r}")


__all__ = ["MAX_GAP", "check_config", "hind_gap_loss", "hind_pairs", "soft_onset_offsets"]
