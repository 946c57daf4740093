"""Is there a hind-lead cue common to two dogs in the harness IMU? (``docs/imu-experiments.md`` section 12.)

A diagnostic, not a model: numpy/scipy only, no training of a network. For every labelled stride
(mid-flight to mid-flight, :func:`sledmj.data.strides.segment_stance`) of a recording in the
canonical frame and on the canonical label clock (:func:`sledmj.imu.gaitfolds.canonical_copy`,
features standardised with the recording's own statistics as :func:`sledmj.imu.windows.features`
does before training), the four first touchdowns give the *hind-first* foot (``LH`` or ``RH``,
the hind pair's trailing foot) and the *fore-first* foot (``LF`` or ``RF``).

* **Lead-normalised frame.** A stride whose fore-first foot is ``RF`` is mirrored (lateral-odd
  channels ``ax, gy, gz`` negated, left and right swapped), so that every stride has ``LF`` first;
  its hind-first foot is then ``LH`` for a transverse gallop (``TranR``, or a mirrored ``TranL``)
  and ``RH`` for a rotary one (``RotL``, or a mirrored ``RotR``). The fore lead fixed, what is left
  to tell apart is the hind lead alone: the failure of the cross-dog models (section 11.4).
* **Waveforms** (:func:`locked`): the six standardised channels at each stride's first (``h1``)
  and second (``h2``) hind touchdown plus :data:`GRID_MS`, averaged per dog and hind-first foot.
* **Summary features** (:func:`summary_features`): the mean of each lateral-odd channel over
  :data:`WINDOW_MS` after ``h1`` and after ``h2``: six numbers per stride.
* **Discriminant** (:func:`fit_logistic`): L2-regularised logistic regression of the hind-first
  foot on the six features, trained on one dog and scored on the other (accuracy with a
  Clopper-Pearson 95 % interval, :func:`clopper_pearson`), in two framings: the *raw* one (the
  canonical frame, trained on the dog's strides and their mirror images, as the pipeline's mirror
  augmentation does) and the *lead-normalised* one (fore lead fixed).
* **Handedness** (:func:`analyse`): the same scores with the other dog's hind labels swapped
  (``LH <-> RH`` only), and the correlation of the other dog's mean ``h1``/``h2`` waveform with the
  first dog's transverse and rotary means: a dog whose published hind reading were mirrored would
  score below chance and look like the other family.

Command line::

    python -m sledmj.imu.hindlead Individual_1_GX010290_120_Hz.csv Individual_2_GX010293_125_Hz.csv \\
        [--figure docs/img/imu_hind_lead.png] [--json]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sledmj.cli import common
from sledmj.model.legs import LIMBS

if TYPE_CHECKING:  # pragma: no cover
    from sledmj.data.recording import Recording

GRID_MS = np.arange(-60.0, 160.0 + 1e-9, 4.0)
"""Offsets from a hind touchdown at which the waveforms are sampled, ms."""
WINDOW_MS = (0.0, 48.0)
"""Window after a hind touchdown averaged into a summary feature, ms (about 6 samples)."""
ODD = (0, 4, 5)
"""Lateral-odd feature columns in the canonical frame (``ax, gy, gz``; negated by a mirror)."""
EVEN = (1, 2, 3)
"""Lateral-even columns (``ay, az, gx``)."""
CHANNEL_NAMES = ("ax", "ay", "az", "gx", "gy", "gz")
LH, LF, RF, RH = (LIMBS.index(n) for n in ("LH", "LF", "RF", "RH"))


def stride_events(stance: np.ndarray, rate_hz: float, *, source: str = "stance") -> dict[str, np.ndarray]:
    """Per labelled stride with all four feet down once: gait, hind/fore first foot, their touchdown samples.

    Returns arrays ``gait`` (str), ``h1, h2, f1, f2`` (absolute samples of the first and second hind
    and fore touchdowns), ``hind_left`` / ``fore_left`` (bool: ``LH`` / ``LF`` lands first). Strides
    with a hind or fore tie are left out.
    """
    from sledmj.data.strides import segment_stance

    seg = segment_stance(np.asarray(stance), rate_hz=rate_hz, source=source)
    rows = []
    for s in seg.strides:
        td = [s.start + int(v) for v in s.touchdown]
        if td[LH] == td[RH] or td[LF] == td[RF]:
            continue
        rows.append((s.gait, min(td[LH], td[RH]), max(td[LH], td[RH]), min(td[LF], td[RF]), max(td[LF], td[RF]),
                     td[LH] < td[RH], td[LF] < td[RF]))
    names = ("gait", "h1", "h2", "f1", "f2", "hind_left", "fore_left")
    if not rows:
        return {n: np.array([], dtype=object if n == "gait" else int) for n in names}
    cols = list(zip(*rows))
    out = {n: np.asarray(c) for n, c in zip(names, cols)}
    out["gait"] = np.asarray(cols[0], dtype=object)
    return out


def locked(x: np.ndarray, t_ms: np.ndarray, samples: np.ndarray, grid_ms: np.ndarray = GRID_MS) -> np.ndarray:
    """``(len(samples), len(grid_ms), channels)``: ``x`` at each event's time plus each offset (linear interpolation)."""
    x = np.asarray(x, dtype=float)
    times = np.asarray(t_ms, dtype=float)[np.asarray(samples, dtype=int)][:, None] + grid_ms[None, :]
    out = np.empty((len(samples), len(grid_ms), x.shape[1]))
    for c in range(x.shape[1]):
        out[:, :, c] = np.interp(times, t_ms, x[:, c])
    return out


def summary_features(x: np.ndarray, t_ms: np.ndarray, ev: dict[str, np.ndarray]) -> np.ndarray:
    """``(strides, 6)``: mean ``ax, gy, gz`` over :data:`WINDOW_MS` after ``h1``, then after ``h2``."""
    grid = np.arange(WINDOW_MS[0], WINDOW_MS[1] - 1e-9, 2.0)
    parts = [locked(x[:, list(ODD)], t_ms, ev[k], grid).mean(axis=1) for k in ("h1", "h2")]
    return np.hstack(parts)


def mirror_summary(f: np.ndarray) -> np.ndarray:
    """Summary features of the mirror image (all lateral-odd: negated)."""
    return -np.asarray(f)


def fit_logistic(X: np.ndarray, y: np.ndarray, *, l2: float = 1.0) -> tuple[np.ndarray, float]:
    """``(w, b)`` of L2-regularised logistic regression (``y`` 0/1; penalty ``l2 * |w|^2 / 2``, ``b`` free)."""
    from scipy.optimize import minimize

    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    if X.shape[0] != y.shape[0] or X.shape[0] < 2 or len(np.unique(y)) < 2:
        raise ValueError(f"logistic fit needs two classes and matching rows, got X {X.shape}, classes {np.unique(y)}")

    def f(theta: np.ndarray) -> tuple[float, np.ndarray]:
        w, b = theta[:-1], theta[-1]
        z = X @ w + b
        p = 1.0 / (1.0 + np.exp(-z))
        loss = np.sum(np.logaddexp(0.0, z) - y * z) + 0.5 * l2 * w @ w
        g = np.append(X.T @ (p - y) + l2 * w, np.sum(p - y))
        return float(loss), g

    res = minimize(f, np.zeros(X.shape[1] + 1), jac=True, method="L-BFGS-B")
    return res.x[:-1], float(res.x[-1])


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact binomial confidence interval of ``k`` successes in ``n`` trials."""
    from scipy.stats import beta

    if n <= 0:
        return float("nan"), float("nan")
    a = (1.0 - level) / 2
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def _score(pred: np.ndarray, truth: np.ndarray) -> dict[str, Any]:
    k, n = int(np.sum(pred == truth)), int(len(truth))
    lo, hi = clopper_pearson(k, n)
    return {"correct": k, "n": n, "accuracy": k / n if n else float("nan"), "ci95": [lo, hi]}


def dog_data(recording: Recording) -> dict[str, Any]:
    """A recording's canonical features, clock, stride events and summary features (module docstring)."""
    from sledmj.imu.frame import recording_alignment
    from sledmj.imu.gaitfolds import canonical_copy
    from sledmj.imu.windows import features

    al = recording_alignment(recording)
    canon = canonical_copy(recording, al)
    x = features(canon).astype(float)
    t = np.asarray(canon.epoch_ms, dtype=float)
    ev = stride_events(canon.stance, canon.rate_hz, source=str(recording.path))
    if len(ev["h1"]) < 4:
        raise ValueError(f"{recording.path}: only {len(ev['h1'])} labelled strides; the hind-lead diagnostic needs more")
    return from_arrays(recording.name, x, t, ev, mirrored=bool(al.mirrored))


def from_arrays(name: str, x: np.ndarray, t_ms: np.ndarray, ev: dict[str, np.ndarray], *, mirrored: bool = False) -> dict[str, Any]:
    """The per-dog record :func:`analyse` needs, from canonical features ``x`` ``(n, 6)``, times and events."""
    keep = (ev["h1"] * 0 == 0)
    lo, hi = t_ms[0] - GRID_MS[0], t_ms[-1] - GRID_MS[-1]
    for k in ("h1", "h2"):
        keep &= (t_ms[ev[k]] >= lo) & (t_ms[ev[k]] <= hi)
    ev = {k: v[keep] for k, v in ev.items()}
    feats = summary_features(x, t_ms, ev)
    w1 = locked(x, t_ms, ev["h1"])
    w2 = locked(x, t_ms, ev["h2"])
    # lead-normalised frame: mirror the strides whose fore-first foot is RF
    flip = ~ev["fore_left"]
    sgn = np.where(flip, -1.0, 1.0)
    odd = list(ODD)
    wn1, wn2 = w1.copy(), w2.copy()
    wn1[:, :, odd] *= sgn[:, None, None]
    wn2[:, :, odd] *= sgn[:, None, None]
    hind_left_n = np.where(flip, ~ev["hind_left"], ev["hind_left"])  # after the mirror: LH first = transverse
    return {"name": name, "mirrored": mirrored, "ev": ev, "feats": feats, "feats_norm": feats * sgn[:, None],
            "hind_left_norm": hind_left_n.astype(bool), "w1": w1, "w2": w2, "wn1": wn1, "wn2": wn2}


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.ravel(a) - np.mean(a), np.ravel(b) - np.mean(b)
    den = np.linalg.norm(a) * np.linalg.norm(b)
    return float(a @ b / den) if den > 0 else float("nan")


def _means(d: dict[str, Any], key: str, cls: np.ndarray) -> dict[str, Any]:
    out = {}
    for name, m in (("LH_first", cls), ("RH_first", ~cls)):
        w = d[key][m]
        out[name] = {"n": int(m.sum()), "mean": w.mean(axis=0) if m.any() else np.full(d[key].shape[1:], np.nan),
                     "se": (w.std(axis=0, ddof=1) / np.sqrt(m.sum())) if m.sum() > 1 else np.full(d[key].shape[1:], np.nan)}
    return out


def sign_pattern(d: dict[str, Any], *, normalised: bool) -> dict[str, Any]:
    """Per hind-first foot: mean of each summary feature and the fraction of strides sharing its sign."""
    f = d["feats_norm"] if normalised else d["feats"]
    cls = d["hind_left_norm"] if normalised else d["ev"]["hind_left"].astype(bool)
    names = [f"{c}@h{k}" for k in (1, 2) for c in ("ax", "gy", "gz")]
    out = {}
    for label, m in (("LH_first", cls), ("RH_first", ~cls)):
        if not m.any():
            continue
        mean = f[m].mean(axis=0)
        agree = (np.sign(f[m]) == np.sign(mean)).mean(axis=0)
        out[label] = {"n": int(m.sum()), **{n: {"mean": float(v), "sign_agreement": float(a)}
                                            for n, v, a in zip(names, mean, agree)}}
    return out


def discriminant(train: dict[str, Any], test: dict[str, Any], *, normalised: bool, l2: float = 1.0) -> dict[str, Any]:
    """Hind-first foot from the six summary features, trained on ``train``, scored on ``test`` (module docstring).

    Raw framing: ``train``'s strides plus their mirror images (features negated, hind foot swapped);
    lead-normalised framing: every stride with ``LF`` first, no augmentation (a mirror would put ``RF`` first).
    """
    if normalised:
        X, y = train["feats_norm"], train["hind_left_norm"].astype(int)
        Xt, yt = test["feats_norm"], test["hind_left_norm"].astype(bool)
    else:
        hl = train["ev"]["hind_left"].astype(int)
        X = np.vstack([train["feats"], mirror_summary(train["feats"])])
        y = np.concatenate([hl, 1 - hl])
        Xt, yt = test["feats"], test["ev"]["hind_left"].astype(bool)
    if len(np.unique(y)) < 2:
        return {"train": train["name"], "test": test["name"], "framing": "lead-normalised" if normalised else "raw",
                "skipped": f"{train['name']} has one class only in this framing"}
    mu, sd = X.mean(axis=0), X.std(axis=0) + 1e-12
    w, b = fit_logistic((X - mu) / sd, y, l2=l2)
    pred = ((Xt - mu) / sd) @ w + b > 0
    gaits = test["ev"]["gait"]
    per_gait = {str(g): _score(pred[gaits == g], yt[gaits == g]) for g in sorted(set(gaits))}
    return {"train": train["name"], "test": test["name"], "framing": "lead-normalised" if normalised else "raw",
            "train_strides": int(len(y)), "train_class_counts": {"LH_first": int(y.sum()), "RH_first": int(len(y) - y.sum())},
            "weights": [float(v) for v in w], "bias": b, "score": _score(pred, yt),
            "score_hind_swapped": _score(pred, ~yt), "per_gait": per_gait}


def within_dog(d: dict[str, Any], *, normalised: bool) -> dict[str, Any]:
    """The same discriminant inside one dog: trained on its first half of strides, scored on the second, and back."""
    n = len(d["feats"])
    half = n // 2
    parts = []
    for a, b in ((slice(0, half), slice(half, n)), (slice(half, n), slice(0, half))):
        sub = lambda s: {**d, "ev": {k: v[s] for k, v in d["ev"].items()}, "feats": d["feats"][s],  # noqa: E731
                         "feats_norm": d["feats_norm"][s], "hind_left_norm": d["hind_left_norm"][s]}
        parts.append(discriminant(sub(a), sub(b), normalised=normalised))
    if any("skipped" in p for p in parts):
        return {"skipped": "one half has one class only"}
    k = sum(p["score"]["correct"] for p in parts)
    m = sum(p["score"]["n"] for p in parts)
    lo, hi = clopper_pearson(k, m)
    return {"framing": parts[0]["framing"], "correct": k, "n": m, "accuracy": k / m, "ci95": [lo, hi],
            "halves": [p["score"] for p in parts]}


def waveform_match(ref: dict[str, Any], other: dict[str, Any]) -> dict[str, Any]:
    """Correlation of ``other``'s lead-normalised mean lateral-odd waveform (at ``h1`` and ``h2``, 0-160 ms, of
    its majority hind-first class) with ``ref``'s transverse (LH first) and rotary (RH first) means."""
    post = GRID_MS >= 0
    odd = list(ODD)
    r = {}
    cls_o = other["hind_left_norm"]
    major = "LH_first" if cls_o.sum() >= (~cls_o).sum() else "RH_first"
    mo = cls_o if major == "LH_first" else ~cls_o
    wave_o = np.concatenate([other["wn1"][mo].mean(0)[post][:, odd], other["wn2"][mo].mean(0)[post][:, odd]])
    for label, m in (("LH_first", ref["hind_left_norm"]), ("RH_first", ~ref["hind_left_norm"])):
        if not m.any():
            continue
        wave_r = np.concatenate([ref["wn1"][m].mean(0)[post][:, odd], ref["wn2"][m].mean(0)[post][:, odd]])
        r[label] = _corr(wave_o, wave_r)
    diff = None
    if {"LH_first", "RH_first"} <= set(r):
        d_ref = np.concatenate([(ref["wn1"][ref["hind_left_norm"]].mean(0) - ref["wn1"][~ref["hind_left_norm"]].mean(0))[post][:, odd],
                                (ref["wn2"][ref["hind_left_norm"]].mean(0) - ref["wn2"][~ref["hind_left_norm"]].mean(0))[post][:, odd]])
        mid = np.concatenate([(0.5 * (ref["wn1"][ref["hind_left_norm"]].mean(0) + ref["wn1"][~ref["hind_left_norm"]].mean(0)))[post][:, odd],
                              (0.5 * (ref["wn2"][ref["hind_left_norm"]].mean(0) + ref["wn2"][~ref["hind_left_norm"]].mean(0)))[post][:, odd]])
        diff = _corr(wave_o - mid, d_ref)
    return {"reference": ref["name"], "other": other["name"], "other_class": major, "other_n": int(mo.sum()),
            "corr_with_reference": r, "corr_of_deviation_with_reference_difference": diff}


def analyse(dogs: list[dict[str, Any]]) -> dict[str, Any]:
    """Every number of section 12 for two dogs (``dog_data`` / ``from_arrays`` records)."""
    if len(dogs) != 2:
        raise ValueError(f"the hind-lead diagnostic compares two dogs, got {len(dogs)}")
    out: dict[str, Any] = {"grid_ms": [float(g) for g in GRID_MS], "window_ms": list(WINDOW_MS), "dogs": []}
    for d in dogs:
        ev = d["ev"]
        gaits, counts = np.unique(ev["gait"].astype(str), return_counts=True)
        out["dogs"].append({
            "name": d["name"], "mirrored": d["mirrored"], "strides": int(len(ev["h1"])),
            "gaits": {str(g): int(c) for g, c in zip(gaits, counts)},
            "hind_first_LH": int(ev["hind_left"].sum()), "lead_normalised_LH_first": int(d["hind_left_norm"].sum()),
            "h2_minus_h1_samples_median": float(np.median(ev["h2"] - ev["h1"])),
            "sign_pattern_raw": sign_pattern(d, normalised=False),
            "sign_pattern_lead_normalised": sign_pattern(d, normalised=True),
            "within_dog_raw": within_dog(d, normalised=False),
            "within_dog_lead_normalised": within_dog(d, normalised=True)})
    out["cross_dog"] = [discriminant(a, b, normalised=nm) for nm in (False, True) for a, b in ((dogs[0], dogs[1]), (dogs[1], dogs[0]))]
    out["waveform_match"] = [waveform_match(dogs[0], dogs[1]), waveform_match(dogs[1], dogs[0])]
    return out


def figure(dogs: list[dict[str, Any]], path: str | Path) -> Path:
    """Mean lateral-odd waveforms (lead-normalised) around ``h1`` and ``h2``, per dog and hind-first foot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True)
    styles = {0: "-", 1: "--"}
    colours = {"LH_first": "tab:blue", "RH_first": "tab:red"}
    for row, key in enumerate(("wn1", "wn2")):
        for col, ch in enumerate(ODD):
            ax = axes[row, col]
            for i, d in enumerate(dogs):
                for label, m in _means(d, key, d["hind_left_norm"]).items():
                    if m["n"] == 0:
                        continue
                    mean, se = m["mean"][:, ch], m["se"][:, ch]
                    tag = "transverse" if label == "LH_first" else "rotary"
                    ax.plot(GRID_MS, mean, styles[i % 2], color=colours[label], lw=1.6 if m["n"] > 5 else 0.8,
                            label=f"{d['name']}: {label.replace('_', ' ')} ({tag}, n={m['n']})")
                    if m["n"] > 5:
                        ax.fill_between(GRID_MS, mean - se, mean + se, color=colours[label], alpha=0.15 if i == 0 else 0.08)
            ax.axvline(0, color="k", lw=0.6)
            ax.axvspan(*WINDOW_MS, color="0.9", zorder=0)
            ax.axhline(0, color="0.6", lw=0.5)
            ax.set_title(f"{CHANNEL_NAMES[ch]} at {'first' if row == 0 else 'second'} hind touchdown")
            if row == 1:
                ax.set_xlabel("ms from labelled hind touchdown (canonical clock)")
            if col == 0:
                ax.set_ylabel("standardised, LF-first frame")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle("Lateral-odd IMU channels around hind touchdowns, fore lead normalised to LF first "
                 "(mean +- SE; grey: summary-feature window)", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path


def _jsonable(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    return o


def main(argv: list[str] | None = None) -> int:
    p = common.parser("python -m sledmj.imu.hindlead", "Diagnostic: is there a hind-lead cue common to two dogs' harness IMU?")
    p.add_argument("recordings", nargs=2)
    p.add_argument("--figure", help="write the waveform figure (PNG) here")
    common.add_json(p, "every number of the diagnostic")
    common.add_recording_arguments(p)

    def run(args: argparse.Namespace) -> int:
        dogs = []
        for path in args.recordings:
            rec = common.load_recording_arg(path, args)
            d = dog_data(rec)
            d["rate_hz"] = rec.measured_rate_hz
            dogs.append(d)
        res = analyse(dogs)
        if args.figure:
            figure(dogs, args.figure)
        if args.json:
            common.print_json(_jsonable(res))
        else:
            for c in res["cross_dog"]:
                if "skipped" in c:
                    print(f"{c['skipped']}")
                    continue
                s, w = c["score"], c["score_hind_swapped"]
                print(f"{c['framing']:>15}: train {c['train']} -> {c['test']}: {s['accuracy']:.3f} "
                      f"[{s['ci95'][0]:.3f}, {s['ci95'][1]:.3f}] of {s['n']} (hind labels swapped: {w['accuracy']:.3f})")
        return 0

    return common.run(lambda: p, argv, runner=run)


if __name__ == "__main__":
    raise SystemExit(main())
