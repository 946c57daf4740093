"""The survey's test of the study's mechanism, exactly as ``docs/survey.md`` section 3 states it.

Per window (its tested boundary, :attr:`sledmj.survey.windows.Window.boundary`) the two pair
contrasts of the point estimates of ``Delta k_swing``: hind ``h = LH - RH`` and fore ``f = LF -
RF``. Windows enter the test when they meet ``R2_w >= 0.85`` and ``|R| <= 1e-6`` (:func:`usable`).
Per recording, per transition type ``A->B`` (``A != B``), against the matched controls (the
same-gait boundaries ``A->A`` and ``B->B`` of the same recording):

* **H1** RotL->TranR: ``h`` greater than the controls' (the paper: LH +12.5, RH -17.7);
* **H2** TranR->RotL: ``h`` less than the controls' (the paper: LH -23.8, RH +23.1);
* **H3** RotL->TranL: ``f`` less than the controls' (the paper: LF -9.5, RF +15.2);

each a one-sided Mann-Whitney U test with its p-value from 20 000 random relabellings (seeded),
Holm-corrected over the three. Reported beside them, not tested for the answer: the same for
``|h|``, ``|f|`` (a pair change of either sign), the two-sided comparison of ``h`` between
RotL->TranR and TranR->RotL (opposite signs), and, for every type, the medians per limb with a
bootstrap interval.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any, Iterable, Sequence

import numpy as np

LIMBS = ("LH", "LF", "RF", "RH")
R2W_FLOOR = 0.85
RESIDUAL_CEILING = 1e-6
PERMUTATIONS = 20000
ALPHA = 0.05

#: The study's predictions: (type, contrast, direction of the change against the controls).
HYPOTHESES = (("H1", "RotL->TranR", "hind", "greater"), ("H2", "TranR->RotL", "hind", "less"),
              ("H3", "RotL->TranL", "fore", "less"))


def usable(w: dict[str, Any]) -> tuple[bool, str]:
    """Whether a window enters the test, and why not."""
    r2w, res = w.get("R2_w"), w.get("residual_norm")
    fitted, n = w.get("strides_fitted"), len(w.get("strides") or ())
    if fitted is not None and n and fitted < n:
        return False, f"grown to {fitted} of its {n} strides only (no start of stride {fitted} could be fitted)"
    if r2w is None or res is None:
        return False, "fit failed (no scores)"
    if r2w < R2W_FLOOR:
        return False, f"R2_w {r2w:.3f} < {R2W_FLOOR}"
    if res > RESIDUAL_CEILING:
        return False, f"|R| {res:.1e} > {RESIDUAL_CEILING:g}"
    return True, ""


def contrasts(w: dict[str, Any]) -> dict[str, float]:
    dk = w["delta_k_swing_estimate"]
    return {"hind": dk["LH"] - dk["RH"], "fore": dk["LF"] - dk["RF"]}


def mann_whitney(x: Sequence[float], y: Sequence[float], alternative: str, *, permutations: int = PERMUTATIONS,
                 seed: int = 0) -> dict[str, Any]:
    """U of ``x`` against ``y`` (``U = #(x_i > y_j) + 0.5 #(x_i = y_j)``) and its permutation
    p-value for ``alternative`` ``"greater"`` (x tends larger), ``"less"`` or ``"two-sided"``."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    nx, ny = x.size, y.size
    if nx == 0 or ny == 0:
        return {"U": None, "p": None, "n": [int(nx), int(ny)], "note": "a group is empty"}
    z = np.concatenate([x, y])
    from scipy.stats import rankdata

    ranks = rankdata(z)
    u_of = lambda rx: float(rx.sum() - nx * (nx + 1) / 2)  # noqa: E731
    u = u_of(ranks[:nx])
    rng = np.random.default_rng(seed)
    perm = np.array([u_of(ranks[rng.permutation(nx + ny)[:nx]]) for _ in range(permutations)])
    mid = nx * ny / 2
    if alternative == "greater":
        p = (1 + np.sum(perm >= u)) / (permutations + 1)
    elif alternative == "less":
        p = (1 + np.sum(perm <= u)) / (permutations + 1)
    else:
        p = (1 + np.sum(np.abs(perm - mid) >= abs(u - mid))) / (permutations + 1)
    return {"U": u, "p": float(p), "n": [int(nx), int(ny)], "alternative": alternative,
            "effect": u / (nx * ny), "median_difference": float(np.median(x) - np.median(y))}


def median_ci(v: Sequence[float], *, level: float = 0.95, boots: int = 2000, seed: int = 0) -> dict[str, Any]:
    v = np.asarray(v, dtype=float)
    if v.size == 0:
        return {"median": None, "ci": None}
    rng = np.random.default_rng(seed)
    b = np.median(rng.choice(v, size=(boots, v.size), replace=True), axis=1)
    lo, hi = np.quantile(b, [(1 - level) / 2, (1 + level) / 2])
    return {"median": float(np.median(v)), "ci": [float(lo), float(hi)]}


def holm(ps: Sequence[float | None]) -> list[float | None]:
    idx = [i for i, p in enumerate(ps) if p is not None]
    order = sorted(idx, key=lambda i: ps[i])
    out: list[float | None] = [None] * len(ps)
    running = 0.0
    m = len(idx)
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * ps[i]))
        out[i] = running
    return out


def summarise(windows: Iterable[dict[str, Any]], *, seed: int = 0) -> dict[str, Any]:
    """The ``summary`` of the survey's ``--json``: per recording and boundary type, the counts,
    medians per limb with intervals, and the three hypotheses' tests (module docstring)."""
    ws = list(windows)
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    left_out = []
    for w in ws:
        ok, why = usable(w)
        if not ok:
            left_out.append({"key": w.get("key"), "transition": w.get("transition"), "reason": why})
            continue
        groups[(w["recording"], w["transition"])].append(w)
    types = []
    for (rec, tr), members in sorted(groups.items()):
        a, b = tr.split("->")
        entry = {"recording": rec, "transition": tr, "control": a == b, "count": len(members)}
        for limb in LIMBS:
            entry[f"median_{limb}"] = median_ci([m["delta_k_swing_estimate"][limb] for m in members], seed=seed)
        for pair in ("hind", "fore"):
            entry[f"median_{pair}"] = median_ci([contrasts(m)[pair] for m in members], seed=seed)
        if a != b:
            ctrl = groups.get((rec, f"{a}->{a}"), []) + (groups.get((rec, f"{b}->{b}"), []))
            entry["controls"] = f"{a}->{a} and {b}->{b} ({len(ctrl)})"
            for pair in ("hind", "fore"):
                x = [contrasts(m)[pair] for m in members]
                y = [contrasts(m)[pair] for m in ctrl]
                entry[f"test_{pair}"] = mann_whitney(x, y, "two-sided", seed=seed)
                entry[f"test_abs_{pair}"] = mann_whitney(np.abs(x), np.abs(y), "greater", seed=seed)
        types.append(entry)
    hyps = []
    recs = sorted({w["recording"] for w in ws})
    for rec in recs:
        for name, tr, pair, alt in HYPOTHESES:
            a, b = tr.split("->")
            x = [contrasts(m)[pair] for m in groups.get((rec, tr), [])]
            ctrl = groups.get((rec, f"{a}->{a}"), []) + groups.get((rec, f"{b}->{b}"), [])
            y = [contrasts(m)[pair] for m in ctrl]
            if not any(w["recording"] == rec and w["transition"] == tr for w in ws):
                continue  # the recording has no boundary of this type at all
            t = mann_whitney(x, y, alt, seed=seed) if len(x) >= 2 and len(y) >= 2 else \
                {"U": None, "p": None, "n": [len(x), len(y)], "note": "fewer than 2 windows in a group: not tested"}
            hyps.append({"hypothesis": name, "recording": rec, "transition": tr, "pair": pair, "alternative": alt, **t})
    adj = holm([h["p"] for h in hyps])
    for h, p in zip(hyps, adj):
        h["p_holm"] = p
        h["significant"] = p is not None and p < ALPHA
    opposite = []
    for rec in recs:
        x = [contrasts(m)["hind"] for m in groups.get((rec, "RotL->TranR"), [])]
        y = [contrasts(m)["hind"] for m in groups.get((rec, "TranR->RotL"), [])]
        opposite.append({"recording": rec, "comparison": "hind contrast, RotL->TranR against TranR->RotL",
                         **mann_whitney(x, y, "two-sided", seed=seed)})
    tested = [h for h in hyps if h["p"] is not None]
    if not tested:
        answer = "not tested: too few usable windows of a predicted type or of its controls"
    elif len(tested) < len(hyps):
        answer = ("partial: " + ", ".join(f"{h['hypothesis']} ({h['recording']}) "
                                           f"{'supported' if h['significant'] else 'not supported'}" for h in tested)
                  + "; the others have too few usable windows")
    else:
        answer = "supported" if all(h["significant"] for h in hyps) else \
            "not supported: " + ", ".join(f"{h['hypothesis']} ({h['recording']}) p_holm = {h['p_holm']:.3g}"
                                          for h in hyps if not h["significant"])
    return {"types": types, "hypotheses": hyps, "opposite_signs": opposite, "answer": answer,
            "usable": sum(len(v) for v in groups.values()), "left_out": left_out,
            "rule": f"R2_w >= {R2W_FLOOR} and |R| <= {RESIDUAL_CEILING:g}; one-sided Mann-Whitney U, "
                    f"{PERMUTATIONS} permutations, Holm over the hypotheses, alpha {ALPHA}"}
