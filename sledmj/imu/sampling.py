"""Where the training windows come from: gait-balanced window starts and random time stretch.

Both are options of :class:`sledmj.imu.train.TrainConfig` (``gait_balance``, ``stretch``), off in the
committed recipe (``docs/imu-experiments.md`` sections 6 and 10).
"""

from __future__ import annotations

import numpy as np

from sledmj.imu.windows import Block


def gait_start_weights(y: np.ndarray, block: Block, length: int, rate_hz: float, floor: int) -> np.ndarray:
    """Probabilities of the window starts ``block.start .. block.stop - length`` for gait-balanced sampling.

    A start weighs ``1 / max(n_g, floor)``, ``g`` the gait of the stride of ``y[block]`` (segmented by
    :func:`sledmj.data.strides.segment_stance`) that holds the window's centre sample, ``n_g`` the
    strides of that gait; a centre outside every stride weighs as the most common gait.
    """
    from collections import Counter

    from sledmj.data.strides import segment_stance

    seg = segment_stance(y[block.slice], rate_hz=rate_hz, source="training block")
    counts = Counter(s.gait for s in seg.strides)
    if not counts:
        raise ValueError("gait_balance: no labelled stride in the training block")
    w = np.full(len(block), 1.0 / max(max(counts.values()), floor))
    for s in seg.strides:
        w[s.start : s.end] = 1.0 / max(counts[s.gait], floor)
    n_starts = len(block) - length + 1
    p = w[length // 2 : length // 2 + n_starts]
    return p / p.sum()


def stretched_window(s, length: int, stretch: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A window of source ``s`` (its ``x``, ``y`` arrays and ``block``) resampled in time by a random factor.

    The factor is log-uniform in ``[1 / (1 + stretch), 1 + stretch]``.

    Features are interpolated linearly, labels taken from the nearest source sample, so a
    stride is seen faster or slower than it was: augmentation for changes of speed.
    """
    f = float(np.exp(rng.uniform(-np.log1p(stretch), np.log1p(stretch))))
    span = (length - 1) * f
    a = float(rng.uniform(s.block.start, s.block.stop - 1 - span))
    pos = a + f * np.arange(length)
    lo = np.floor(pos).astype(int)
    hi = np.minimum(lo + 1, s.block.stop - 1)
    w = (pos - lo)[:, None].astype(np.float32)
    x = s.x[lo] * (1 - w) + s.x[hi] * w
    y = s.y[np.minimum(np.rint(pos).astype(int), s.block.stop - 1)]
    return x, y


__all__ = ["gait_start_weights", "stretched_window"]
