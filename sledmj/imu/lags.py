"""Inter-limb touchdown lags of a stance prediction against the video, stride by stride.

:func:`stride_lags` says whether a prediction follows the dog's stride-to-stride timing or puts a
lag at a constant (``docs/imu-experiments.md`` sections 14-15); numpy only. Used by the oracle
ceilings (:mod:`sledmj.imu.ceiling`) and the hind-gap re-spacing (:mod:`sledmj.imu.hindgap`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sledmj.model.legs import LIMBS

LH, LF, RF, RH = (LIMBS.index(n) for n in ("LH", "LF", "RF", "RH"))


def first_onset(column: np.ndarray, a: int, b: int) -> int | None:
    """First touchdown (0 -> 1, or stance at ``a`` itself) of ``column`` in samples ``[a, b]``, absolute; None if none."""
    seg = np.asarray(column[a : b + 1]).astype(np.int8)
    d = np.diff(np.concatenate([[0], seg]))
    on = np.flatnonzero(d == 1)
    return int(a + on[0]) if on.size else None


def stride_lags(video: np.ndarray, inferred: np.ndarray, *, rate_hz: float, start: int, stop: int) -> dict[str, Any]:
    """Inter-limb touchdown lags per video stride, video against inferred: does the prediction follow the dog's timing?

    For every video stride in the block (:func:`sledmj.data.strides.segment_stance`) whose four limbs all
    have an inferred touchdown inside its span (the first stance onset), three lags in ms: ``fore_after_hind``
    (mean fore touchdown minus mean hind touchdown), ``hind_gap`` and ``fore_gap`` (the later minus the
    earlier touchdown of the pair, limb identity ignored, so a swapped pair does not count). Per lag: the
    video and inferred mean and SD, their correlation and the least-squares slope of inferred on video
    (1: the prediction follows the dog's stride-to-stride timing; 0: it puts the lag at a constant).
    Also ``hind_first_td_error_ms`` ... ``fore_second_td_error_ms``: mean and SD of the inferred minus video
    time of the pair's earlier / later touchdown, whichever limb makes it (which event is mistimed; a swapped
    pair does not count).
    """
    from sledmj.data.strides import segment_stance
    from sledmj.errors import RecordingError

    video, inferred = np.asarray(video).astype(np.int8), np.asarray(inferred).astype(np.int8)
    try:
        seg = segment_stance(video[start:stop], rate_hz=rate_hz, source="video stance")
    except RecordingError:
        return {"strides": 0}
    ms = 1000.0 / rate_hz
    rows = []
    for st in seg.strides:
        a, b = start + st.start, start + st.end
        vt = [a + int(t) for t in st.touchdown]
        it = [first_onset(inferred[:, k], a, b) for k in range(4)]
        if any(t is None for t in it):
            continue
        rows.append([(vt[LF] + vt[RF] - vt[LH] - vt[RH]) / 2.0, abs(vt[LH] - vt[RH]), abs(vt[LF] - vt[RF]),
                     (it[LF] + it[RF] - it[LH] - it[RH]) / 2.0, abs(it[LH] - it[RH]), abs(it[LF] - it[RF])]
                    + [a - b for i, j in ((LH, RH), (LF, RF)) for a, b in zip(sorted((it[i], it[j])), sorted((vt[i], vt[j])))])
    out: dict[str, Any] = {"strides": len(rows)}
    if len(rows) < 3:
        return out
    r = ms * np.array(rows, dtype=float)
    for k, name in enumerate(("fore_after_hind", "hind_gap", "fore_gap")):
        v, p = r[:, k], r[:, k + 3]
        var = float(np.var(v))
        out[name] = {"video_mean_ms": float(v.mean()), "video_sd_ms": float(v.std(ddof=1)),
                     "inferred_mean_ms": float(p.mean()), "inferred_sd_ms": float(p.std(ddof=1)),
                     "correlation": float(np.corrcoef(v, p)[0, 1]) if var > 0 and np.var(p) > 0 else float("nan"),
                     "slope": float(np.cov(v, p, bias=True)[0, 1] / var) if var > 0 else float("nan")}
    for k, name in enumerate(("hind_first", "hind_second", "fore_first", "fore_second")):
        e = r[:, 6 + k]
        out[f"{name}_td_error_ms"] = {"mean": float(e.mean()), "sd": float(e.std(ddof=1))}
    return out


__all__ = ["first_onset", "stride_lags"]
