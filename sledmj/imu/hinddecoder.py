"""Structured hind decoder: each stride's hind pair from the fore lead and a gait-family classifier (``docs/imu-experiments.md`` section 13).

A post-processor of a stance network's probabilities; the network is not retrained. Section 12
found that the fore limbs transfer across dogs and the hind lead does not, and that once a stride
is mirrored so that its fore-first foot is ``LF`` (the *lead-normalised* frame) a cue of the gait
*family* common to both dogs is left at the hind impacts (yaw rate ``gz`` and lateral ``ax``
after the first hind touchdown). A gallop is two bits: the fore lead and the family (transverse:
the hind-first foot on the fore-first foot's side; rotary: on the other side). The decoder keeps
the network's fore lead and replaces its family by the classifier's:

* **Classifier** (:func:`fit_family`): class-balanced L2-regularised logistic regression (penalty
  1 on standardised features) of the family on :data:`N_FEATURES` lead-normalised features of a
  stride (:func:`stride_features`): the mean of ``ax, gy, gz`` over each of the four 25 ms bins
  of :data:`WINDOW_MS` after the stride's first hind touchdown, the lateral-odd channels negated
  for a stride whose fore-first foot is ``RF``. Trained on the labelled strides of a model's
  training split only (video labels, canonical frame and clock). If that split has fewer than
  ``min_family`` strides of either family, the strides of its pair-mirrored copy
  (:func:`sledmj.imu.pairs.pair_mirrored`: fore part of every clean stride mirrored, hence the
  other family) are added, so that the classifier sees two classes.
* **Decoding** (:func:`decode`): the probabilities are binarised as the model would
  (:func:`sledmj.imu.labels.binarise`) and segmented into strides
  (:func:`sledmj.data.strides.segment_stance`); for every predicted stride without a hind or
  fore touchdown tie whose first hind touchdown has :data:`WINDOW_MS` of signal after it, the
  network's family is read off its touchdowns; if the classifier's family (posterior > 0.5:
  rotary) differs, the ``LH`` and ``RH`` probability channels are swapped over the stride
  (mid-flight to mid-flight, so no hind contact is cut). Everything else is left alone.

:func:`predict_decoded` is :func:`sledmj.imu.predict.predict` with the decoder applied on the
canonical clock, before the probabilities go back to the recording's clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from sledmj.model.legs import LIMBS

if TYPE_CHECKING:  # pragma: no cover
    from sledmj.data.recording import Recording
    from sledmj.imu.model import StanceModel
    from sledmj.imu.windows import Block

LH, LF, RF, RH = (LIMBS.index(n) for n in ("LH", "LF", "RF", "RH"))
ODD = (0, 4, 5)
"""Lateral-odd feature columns in the canonical frame (``ax, gy, gz``; negated by a mirror)."""
WINDOW_MS = (0.0, 100.0)
"""Window after the first hind touchdown the features are read from, ms."""
BINS = 4
"""Equal bins of :data:`WINDOW_MS` (25 ms each), one mean per bin and lateral-odd channel."""
N_FEATURES = BINS * len(ODD)
ROTARY = {"RotL", "RotR"}
TRANSVERSE = {"TranL", "TranR"}


def stride_table(stance: np.ndarray, rate_hz: float, *, source: str = "stance") -> list[dict[str, Any]]:
    """Per stride of ``stance`` (mid-flight to mid-flight) with no hind or fore tie: its span, touchdowns and leads.

    Rows: ``start, end`` (inclusive), ``h1`` (first hind touchdown, absolute sample), ``fore_left``
    (``LF`` before ``RF``), ``hind_left``, ``rotary`` (hind-first foot on the other side from the
    fore-first foot), ``gait``. An unsegmentable matrix (fewer than two flights) gives no rows.
    """
    from sledmj.data.strides import segment_stance
    from sledmj.errors import RecordingError

    try:
        seg = segment_stance(np.asarray(stance).astype(np.int8), rate_hz=rate_hz, source=source)
    except RecordingError:
        return []
    rows = []
    for s in seg.strides:
        td = [s.start + int(v) for v in s.touchdown]
        if td[LH] == td[RH] or td[LF] == td[RF]:
            continue
        fore_left, hind_left = td[LF] < td[RF], td[LH] < td[RH]
        rows.append({"start": int(s.start), "end": int(s.end), "h1": int(min(td[LH], td[RH])),
                     "fore_left": bool(fore_left), "hind_left": bool(hind_left),
                     "rotary": bool(fore_left != hind_left), "gait": s.gait})
    return rows


def stride_features(x: np.ndarray, rate_hz: float, h1: int, fore_left: bool) -> np.ndarray | None:
    """The :data:`N_FEATURES` lead-normalised features of one stride (module docstring), or None near the end."""
    lo = h1 + int(round(WINDOW_MS[0] * rate_hz / 1000.0))
    hi = h1 + int(round(WINDOW_MS[1] * rate_hz / 1000.0))
    if lo < 0 or hi > x.shape[0] or hi - lo < BINS:
        return None
    seg = np.asarray(x[lo:hi][:, list(ODD)], dtype=float)
    edges = np.linspace(0, hi - lo, BINS + 1).round().astype(int)
    f = np.concatenate([seg[a:b].mean(axis=0) for a, b in zip(edges[:-1], edges[1:])])
    return f if fore_left else -f


def _table_features(x: np.ndarray, rate_hz: float, rows: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    feats, fam = [], []
    for r in rows:
        f = stride_features(x, rate_hz, r["h1"], r["fore_left"])
        if f is not None:
            feats.append(f)
            fam.append(r["rotary"])
    return np.reshape(np.array(feats, dtype=float), (-1, N_FEATURES)), np.array(fam, dtype=bool)


def _weighted_logistic(X: np.ndarray, y: np.ndarray, weight: np.ndarray, l2: float) -> tuple[np.ndarray, float]:
    from scipy.optimize import minimize

    def f(theta: np.ndarray) -> tuple[float, np.ndarray]:
        w, b = theta[:-1], theta[-1]
        z = X @ w + b
        p = 1.0 / (1.0 + np.exp(-z))
        loss = np.sum(weight * (np.logaddexp(0.0, z) - y * z)) + 0.5 * l2 * w @ w
        g = np.append(X.T @ (weight * (p - y)) + l2 * w, np.sum(weight * (p - y)))
        return float(loss), g

    res = minimize(f, np.zeros(X.shape[1] + 1), jac=True, method="L-BFGS-B")
    return res.x[:-1], float(res.x[-1])


@dataclass(frozen=True)
class FamilyClassifier:
    """Gait family of a stride from its lead-normalised hind-impact features (module docstring).

    Attributes:
        mean, scale: feature standardisation (``(N_FEATURES,)``, units of the standardised IMU features).
        weights, bias: logistic coefficients on the standardised features (positive: rotary).
        counts: strides it was trained on, per family and source (``original``, ``pair_mirrored``).
        pair_mirrored: whether the pair-mirrored copy's strides were added.
    """

    mean: np.ndarray
    scale: np.ndarray
    weights: np.ndarray
    bias: float
    counts: dict[str, int]
    pair_mirrored: bool

    def p_rotary(self, features: np.ndarray) -> np.ndarray:
        """Posterior probability (class-balanced prior) that each row of ``features`` is a rotary stride."""
        z = ((np.atleast_2d(features) - self.mean) / self.scale) @ self.weights + self.bias
        return 1.0 / (1.0 + np.exp(-z))

    def to_json(self) -> dict[str, Any]:
        return {"window_ms": list(WINDOW_MS), "bins": BINS, "mean": self.mean.tolist(), "scale": self.scale.tolist(),
                "weights": self.weights.tolist(), "bias": self.bias, "counts": dict(self.counts),
                "pair_mirrored": self.pair_mirrored}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> FamilyClassifier:
        if d.get("bins") != BINS or list(d.get("window_ms", [])) != list(WINDOW_MS):
            raise ValueError(f"family classifier of another layout (bins {d.get('bins')}, window {d.get('window_ms')})")
        return cls(mean=np.asarray(d["mean"], float), scale=np.asarray(d["scale"], float),
                   weights=np.asarray(d["weights"], float), bias=float(d["bias"]), counts=dict(d["counts"]),
                   pair_mirrored=bool(d["pair_mirrored"]))


def fit_family(x: np.ndarray, stance: np.ndarray, rate_hz: float, *, min_family: int = 10, l2: float = 1.0,
               source: str = "training split") -> FamilyClassifier:
    """Train the family classifier on canonical features ``x`` ``(n, 6)`` and labels ``stance`` ``(n, 4)`` of a training split."""
    return fit_family_parts([(x, stance, rate_hz)], min_family=min_family, l2=l2, source=source)


def fit_family_parts(parts: list[tuple[np.ndarray, np.ndarray, float]], *, min_family: int = 10, l2: float = 1.0,
                     source: str = "training split") -> FamilyClassifier:
    """:func:`fit_family` on several training splits ``(x, stance, rate_hz)`` at once (e.g. two dogs), each read at its own rate."""
    Xs, ys = [], []
    for x, stance, rate in parts:
        x, stance = np.asarray(x), np.asarray(stance)
        if x.shape[0] != stance.shape[0]:
            raise ValueError(f"{source}: {x.shape[0]} feature rows against {stance.shape[0]} label rows")
        X, y = _table_features(x, rate, stride_table(stance, rate, source=source))
        Xs.append(X)
        ys.append(y)
    y = np.concatenate(ys)
    counts = {"original_rotary": int(y.sum()), "original_transverse": int((~y).sum())}
    pm = min(counts.values()) < min_family
    if pm:
        from sledmj.imu.pairs import pair_mirrored

        yps = []
        for x, stance, rate in parts:
            xp, yp, _ = pair_mirrored(np.asarray(x), np.asarray(stance), rate)
            Xp, ypf = _table_features(xp, rate, stride_table(yp, rate, source=f"{source} (pair mirrored)"))
            Xs.append(Xp)
            yps.append(ypf)
        yp = np.concatenate(yps)
        counts |= {"pair_mirrored_rotary": int(yp.sum()), "pair_mirrored_transverse": int((~yp).sum())}
        y = np.concatenate([y, yp])
    X = np.vstack(Xs)
    n_rot, n_tra = int(y.sum()), int((~y).sum())
    if n_rot == 0 or n_tra == 0:
        raise ValueError(f"{source}: the family classifier needs strides of both families, got {n_rot} rotary, "
                         f"{n_tra} transverse (pair mirror {'added' if pm else 'not needed'})")
    mu, sd = X.mean(axis=0), X.std(axis=0) + 1e-9
    weight = np.where(y, len(y) / (2.0 * n_rot), len(y) / (2.0 * n_tra))
    w, b = _weighted_logistic((X - mu) / sd, y.astype(float), weight, l2)
    return FamilyClassifier(mean=mu, scale=sd, weights=w, bias=b, counts=counts, pair_mirrored=pm)


def decode(prob: np.ndarray, x: np.ndarray, rate_hz: float, clf: FamilyClassifier, *, threshold=0.5,
           min_stance: int = 3, min_swing: int = 3) -> tuple[np.ndarray, dict[str, int]]:
    """``(prob', counts)``: ``prob`` ``(n, 4)`` with the hind pair swapped in every stride the classifier disagrees with.

    ``x`` ``(n, 6)``: the canonical features on the same samples and clock as ``prob``.
    """
    from sledmj.imu.labels import binarise

    prob = np.asarray(prob)
    if prob.shape[0] != np.asarray(x).shape[0]:
        raise ValueError(f"hind decoder: {prob.shape[0]} probability rows against {np.asarray(x).shape[0]} feature rows")
    stance = binarise(prob, threshold=threshold, min_stance=min_stance, min_swing=min_swing)
    out = np.array(prob, copy=True)
    counts = {"strides": 0, "decided": 0, "swapped": 0, "to_rotary": 0, "to_transverse": 0}
    for r in stride_table(stance, rate_hz, source="predicted stance"):
        counts["strides"] += 1
        f = stride_features(x, rate_hz, r["h1"], r["fore_left"])
        if f is None:
            continue
        counts["decided"] += 1
        rotary = bool(clf.p_rotary(f)[0] > 0.5)
        if rotary != r["rotary"]:
            sl = slice(r["start"], r["end"] + 1)
            out[sl, LH], out[sl, RH] = prob[sl, RH], prob[sl, LH]
            counts["swapped"] += 1
            counts["to_rotary" if rotary else "to_transverse"] += 1
    return out, counts


def predict_decoded(model: StanceModel, recording: Recording, clf: FamilyClassifier, *, block: Block | None = None,
                    alignment=None) -> tuple[Any, dict[str, int]]:
    """:func:`sledmj.imu.predict.predict` (plain, no mirror TTA) with :func:`decode` on the canonical clock."""
    from sledmj.imu.predict import predict_post_processed

    return predict_post_processed(model, recording, lambda prob, x, rate_hz, **kw: decode(prob, x, rate_hz, clf, **kw),
                                  block=block, alignment=alignment)


def training_arrays(recording: Recording, train_block: tuple[int, int], *, canonical: bool = True,
                    alignment=None) -> tuple[np.ndarray, np.ndarray]:
    """``(x, stance)`` of a model's training split: canonical features (standardised over the recording, as the
    network sees them) and labels on the canonical clock, cut to ``train_block``."""
    from sledmj.imu.frame import recording_alignment, to_canonical_clock
    from sledmj.imu.train import canonical_features

    al = (alignment or recording_alignment(recording)) if canonical else None
    x = canonical_features(recording, al)
    y = np.asarray(recording.stance)
    if al is not None:
        y = to_canonical_clock(y, al, recording.measured_rate_hz)
    a, b = train_block
    return x[a:b], np.asarray(y[a:b]).astype(np.int8)


def model_classifier(model: StanceModel, recordings: list[Recording], **kw) -> FamilyClassifier:
    """The family classifier of a trained model: fitted on the training blocks of its training recordings in ``recordings``
    (a recording it was not trained on is not read)."""
    from pathlib import Path

    canonical = model.settings.get("frame") == "canonical"
    parts = []
    for rec in recordings:
        record = model.training_record(Path(rec.path).name, rec.n_samples)
        if record is not None:
            parts.append((*training_arrays(rec, record.train_block, canonical=canonical), rec.measured_rate_hz))
    if not parts:
        raise ValueError("hind decoder: none of the recordings given is one the model was trained on; "
                         "the family classifier is fitted on the model's own training block(s)")
    return fit_family_parts(parts, source="model training blocks", **kw)


def evaluate_decoded(model: StanceModel, recordings: list[Recording]) -> list[dict[str, Any]]:
    """Score ``model`` through the decoder on each recording as ``python -m sledmj.imu evaluate`` does (held-out
    block of a training recording, all of an unseen one), the classifier fitted on the model's training blocks."""
    from sledmj.imu.metrics import evaluate_stance
    from sledmj.imu.predict import evaluation_block

    clf = model_classifier(model, recordings)
    out = []
    for rec in recordings:
        block, why = evaluation_block(model, rec)
        pred, counts = predict_decoded(model, rec, clf, block=block)
        ev = evaluate_stance(rec.stance, pred.full_stance(rec.n_samples), rate_hz=rec.rate_hz, start=block.start,
                             stop=block.stop, epoch_ms=rec.epoch_ms).to_json()
        ev.update({"recording": rec.name, "file": rec.path.name, "block_kind": why, "hind_decoder": counts,
                   "classifier": clf.counts, "classifier_pair_mirrored": clf.pair_mirrored})
        out.append(ev)
    return out


def _line(r: dict[str, Any]) -> str:
    return (f"{r['recording']} ({r['block_kind']}): IoU {r['iou_mean']:.4f} on {r['footfalls_tested']} footfalls, "
            f"order {r['order_accuracy']}, strides swapped {r['hind_decoder']['swapped']} of {r['hind_decoder']['decided']}")


def main(argv: list[str] | None = None) -> int:
    from sledmj.imu import scoring_command

    return scoring_command(argv, "sledmj.imu.hinddecoder",
                           "Score a stance model through the structured hind decoder (docs/imu-experiments.md section 13).",
                           "recording CSV files; the model's training recordings among them give its classifier",
                           evaluate_decoded, _line)


__all__ = ["BINS", "FamilyClassifier", "N_FEATURES", "WINDOW_MS", "decode", "evaluate_decoded", "fit_family", "fit_family_parts", "main", "model_classifier",
           "predict_decoded", "stride_features", "stride_table", "training_arrays"]


if __name__ == "__main__":
    raise SystemExit(main())
