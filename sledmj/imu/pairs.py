"""Pair-mirror augmentation: one limb pair's contacts mirrored, the other's kept (``docs/imu-experiments.md`` section 11).

A whole-recording mirror (:func:`sledmj.imu.frame.mirror_features`, :func:`mirror_stance`) turns a
gallop into the other lead of the *same* family (``TranR <-> TranL``, ``RotL <-> RotR``): it
cannot show a model trained on transverse strides what a rotary one looks like. The two families
differ in the lead of one pair relative to the other, and in these recordings the two pairs'
contacts are separate in time: a stride (mid-flight to mid-flight,
:func:`sledmj.data.strides.segment_stance`) holds the hind pair's contacts, then the fore pair's,
with no sample where a hind and a fore foot are both down in 99 of Individual 1's 102 training
strides and 106 of Individual 2's 112 (canonical clock; ``docs/imu-experiments.md`` 11.2). Within such a *clean* stride the fore part (from halfway
between the last hind-stance sample and the first fore-stance sample to the stride's end, which
is mid-flight) can be mirrored alone: the lateral-odd channels (``ax, gy, gz`` in the canonical
frame) negated there and the fore labels swapped (``LF <-> RF``), the hind part left as it is.
That is the other family with the hind half of the stride unchanged: the physical assumption is
that the lateral-odd signal while the fore pair is down is the fore pair's (the sign of its lead),
not carried over from the hind pair's push. Across each switch the sign of the lateral-odd
channels ramps linearly over ``2 * ramp + 1`` samples (it passes through 0 instead of jumping; a
body's angular rate is continuous). Strides whose pairs overlap, and samples outside strides,
are left as they are.
"""

from __future__ import annotations

import numpy as np

from sledmj.model.legs import LIMBS

HIND = (LIMBS.index("LH"), LIMBS.index("RH"))
FORE = (LIMBS.index("LF"), LIMBS.index("RF"))
LATERAL_ODD = (0, 4, 5)
"""Feature columns negated by a mirror (``ax, gy, gz`` in the canonical frame, :func:`sledmj.imu.frame.mirror_features`)."""


def fore_sign(stance: np.ndarray, rate_hz: float) -> tuple[np.ndarray, int]:
    """``(sign, n_clean)``: per sample -1 on the fore part of every clean stride, +1 elsewhere (module docstring)."""
    from sledmj.data.strides import segment_stance

    y = np.asarray(stance).astype(bool)
    sign = np.ones(y.shape[0])
    hind = y[:, list(HIND)].any(axis=1)
    fore = y[:, list(FORE)].any(axis=1)
    n_clean = 0
    for s in segment_stance(np.asarray(stance), rate_hz=rate_hz, source="pair mirror").strides:
        sl = slice(s.start, s.end + 1)
        h, f = np.flatnonzero(hind[sl]), np.flatnonzero(fore[sl])
        if h.size == 0 or f.size == 0 or (hind[sl] & fore[sl]).any() or h[-1] >= f[0]:
            continue
        cut = s.start + (h[-1] + f[0] + 1) // 2  # first sample of the fore part
        sign[cut : s.end + 1] = -1.0
        n_clean += 1
    return sign, n_clean


def ramped(sign: np.ndarray, ramp: int) -> np.ndarray:
    """``sign`` (+-1 steps) with each step replaced by a linear ramp over ``2 * ramp + 1`` samples."""
    if ramp <= 0:
        return sign.astype(float)
    k = 2 * ramp + 1
    padded = np.pad(sign.astype(float), ramp, mode="edge")
    return np.convolve(padded, np.ones(k) / k, mode="valid")


def pair_mirrored(x: np.ndarray, y: np.ndarray, rate_hz: float, *, ramp: int = 2) -> tuple[np.ndarray, np.ndarray, int]:
    """``(x', y', n_clean)``: features and labels with the fore part of every clean stride mirrored (module docstring).

    ``x`` ``(n, 6)`` canonical features, ``y`` ``(n, 4)`` stance (``LH, LF, RF, RH``). Applied to a
    whole-mirrored copy it gives the original with its hind part mirrored instead.
    """
    x = np.asarray(x)
    y = np.asarray(y)
    if x.shape[0] != y.shape[0]:
        raise ValueError(f"pair mirror: {x.shape[0]} feature rows against {y.shape[0]} label rows")
    sign, n_clean = fore_sign(y, rate_hz)
    xs = np.array(x, dtype=np.float32, copy=True)
    xs[:, list(LATERAL_ODD)] *= ramped(sign, ramp)[:, None].astype(np.float32)
    ys = np.array(y, copy=True)
    flip = sign < 0
    lf, rf = FORE
    ys[flip, lf], ys[flip, rf] = y[flip, rf], y[flip, lf]
    return xs, ys, n_clean


__all__ = ["FORE", "HIND", "LATERAL_ODD", "fore_sign", "pair_mirrored", "ramped"]
