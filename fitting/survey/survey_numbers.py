"""The counts that docs/survey.md (sections 5.1-5.3 and 5.6) quotes, recomputed from a survey folder.

Run: ``python fitting/survey/survey_numbers.py fitting/survey/individual_1-w3 [--json]`` (any folder of
window results: ``<folder>/<key>.json``; the summary, its hypotheses and medians, come from the
same functions the survey uses, :func:`sledmj.survey.stats.summarise`, seed 0).

Printed: usable windows and the left-out ones with their reason; median ``R2_w`` of the usable
windows; the event-driven re-simulation (recorded gaits reproduced / strides not completed / another
gait); the three hypotheses; per-type medians; the hind contrast's range per RotL<->TranR type and of
the RotL->RotL controls; the limb values identifiable at the tested boundary (of the usable
windows, with their 95 % half-widths); for the RotL<->TranR windows the hind contrast's median
half-width and AR(1) inflation; and, per leg/tugline/load parameter, in how many windows it is
identifiable, its interval wider than its bounds, or it sits at a bound; and the profiles of
``<folder>/profiles/`` (section 5.4) per type and pair. ``--changes-and-controls N``:
only the windows ``--boundaries changes --controls N`` draws (seed 0; the recording from ``$SLEDMJ_DATA``).
``--against-three DIR [--against-two DIR]`` with a long-window folder: section 5.5's stages and
agreement table. Counted with the
identifiability rule's own reasons (``sledmj.survey.uncertainty``), so old and new folders are
counted alike.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import statistics
import sys
from pathlib import Path

LIMBS = ("LH", "LF", "RF", "RH")
PARAMS = ("k", "k_r", "k_t", "l_t", "M_L", "mu")


def _bd(r):
    return r["uncertainty"]["boundaries"][r["boundary"]]


def _c(r, pair):
    e = r["delta_k_swing_estimate"]
    return e["LH"] - e["RH"] if pair == "hind" else e["LF"] - e["RF"]


def subset(res: list[dict], recording: str, window: int, controls: int) -> list[dict]:
    """The windows that ``--boundaries changes --controls N`` would have chosen (seed 0)."""
    from sledmj.cli.common import load_recording_arg
    from sledmj.cli.survey import _keep

    from sledmj.survey.windows import windows

    a = argparse.Namespace(boundaries="changes", controls=controls, select=None, window=window, seed=0, data=None,
                           rate_hz=None, mass_kg=None, l0_m=None, limbs=None)
    rec = load_recording_arg(recording, a)
    keep = _keep(a, rec)
    keys = {w.key for w in windows(rec, window).windows if keep(w)}
    return [r for r in res if r["key"] in keys]


def numbers(folder: Path, controls: int | None = None) -> dict:
    from sledmj.survey.stats import summarise, usable

    res = [json.loads(p.read_text()) for p in sorted(folder.glob("*-s[0-9][0-9][0-9].json"))]
    if not res:
        raise SystemExit(f"{folder}: no survey window results (*-sNNN.json)")
    if controls is not None:
        res = subset(res, res[0]["file"], len(res[0]["strides"]), controls)
    us = [r for r in res if usable(r)[0]]
    s = summarise(res, seed=0)
    eq = sum(r["fitted_gaits"] == r["gaits"] for r in res)
    none = sum(not r["fitted_gaits"] for r in res)
    out: dict = {"windows": len(res), "usable": len(us), "answer": s["answer"],
                 "median_R2_w_usable": statistics.median(r["R2_w"] for r in us),
                 "resimulated": {"recorded_gaits": eq, "not_completed": none, "another_gait": len(res) - eq - none},
                 "left_out": [f"{x['key'].rsplit('-', 1)[1]} {x['transition']}: {x['reason']}" for x in s["left_out"]],
                 "hypotheses": [{k: h.get(k) for k in ("hypothesis", "transition", "pair", "n", "U", "effect", "p", "p_holm",
                                                       "median_difference", "significant", "reason")}
                                for h in s.get("hypotheses", [])],
                 "opposite_signs": [{k: o.get(k) for k in ("comparison", "n", "U", "p", "median_difference")}
                                    for o in s.get("opposite_signs", [])],
                 "types": {t["transition"]: {"count": t["count"], **{k[7:]: round(t[k]["median"], 2) for k in t
                                                                     if k.startswith("median_")},
                                             **{k: round(t[k]["p"], 5) for k in ("test_hind", "test_fore") if k in t}}
                           for t in s["types"]}}
    ranges = {}
    for t, pair in (("RotL->TranR", "hind"), ("TranR->RotL", "hind"), ("RotL->RotL", "hind"), ("RotL->TranL", "fore"),
                    ("RotL->RotL", "fore"), ("TranR->TranR", "hind")):
        v = sorted(_c(r, pair) for r in us if r["transition"] == t)
        if v:
            ranges[f"{t} {pair}"] = {"n": len(v), "min": round(v[0], 2), "median": round(statistics.median(v), 2),
                                     "max": round(v[-1], 2)}
    out["contrast_ranges"] = ranges
    idl = [_bd(r)["delta_k_swing"][l]["half_width"] for r in us for l in LIMBS if _bd(r)["delta_k_swing"][l]["identifiable"]]
    out["identifiable_limb_values"] = {"of": 4 * len(us), "n": len(idl),
                                       "half_width": [round(min(idl)), round(statistics.median(idl)), round(max(idl))]
                                       if idl else None}
    out["windows_with_an_identifiable_limb"] = sum(any(_bd(r)["delta_k_swing"][l]["identifiable"] for l in LIMBS)
                                                   for r in res)
    pw = [r for r in res if _bd(r)["pairs"]["hind"]["identifiable"] or _bd(r)["pairs"]["fore"]["identifiable"]]
    out["windows_with_an_identifiable_pair"] = {"n": len(pw), "types": dict(collections.Counter(r["transition"] for r in pw))}
    lr = [r for r in us if r["transition"] in ("RotL->TranR", "TranR->RotL")]
    if lr:
        hh = [_bd(r)["pairs"]["hind"]["half_width"] for r in lr]
        inf = [r["uncertainty"]["inflation"] for r in lr]
        out["RotL<->TranR_hind"] = {"windows": len(lr), "identifiable": sum(bool(_bd(r)["pairs"]["hind"]["identifiable"])
                                                                           for r in lr),
                                    "median_half_width": round(statistics.median(hh)),
                                    "median_inflation": round(statistics.median(inf), 1),
                                    "median_half_width_without_inflation":
                                        round(statistics.median(h / math.sqrt(i) for h, i in zip(hh, inf)))}
    par = {}
    for n in PARAMS:
        ps = [r["uncertainty"]["parameters"][n] for r in res]
        why = [p.get("reason") or "" for p in ps]
        vals = [r["uncertainty"]["parameters"][n]["value"] for r in us]
        par[n] = {"identifiable": sum(bool(p["identifiable"]) for p in ps), "wider_than_bounds":
                  sum("wider than its bound range" in w for w in why), "at_a_bound": sum("at a bound" in w for w in why),
                  "within_1e-3_of_the_largest_value": sum(p["value"] >= max(q["value"] for q in ps) - 1e-3 for p in ps),
                  "usable_range": [round(min(vals), 2), round(max(vals), 2)]}
    out["parameters"] = par
    lt = collections.defaultdict(list)
    for r in us:
        lt[r["start"]["how"].split()[1]].append(r["uncertainty"]["parameters"]["l_t"]["value"])
    out["l_t_by_start_gait"] = {g: [round(min(v), 2), round(max(v), 2)] for g, v in sorted(lt.items())}
    out["profiles"] = profile_counts(folder / "profiles")
    return out


#: The paper's sign of each hypothesis' swapped-pair contrast (docs/survey.md section 3).
PAPER_SIGN = {("RotL->TranR", "hind"): 1, ("TranR->RotL", "hind"): -1, ("RotL->TranL", "fore"): -1}


def profile_counts(folder: Path) -> dict | None:
    """Per type and pair (controls: per pair): profiles, bounded within the grid, excluding 0, and
    with the paper's sign (controls: positive / negative); median interval width."""
    files = sorted(folder.glob("*.json")) if folder.is_dir() else []
    if not files:
        return None
    rows: dict[str, dict] = {}
    for f in files:
        p = json.loads(f.read_text())
        a, b = p["transition"].split("->")
        key = f"{p['transition']} {p['pair']}" if a != b else f"controls {p['pair']}"
        t = rows.setdefault(key, {"profiles": 0, "bounded": 0, "excludes_zero": 0, "paper_sign": 0, "positive": 0,
                                  "negative": 0, "widths": [], "estimates": []})
        iv = p["interval"]
        t["profiles"] += 1
        t["estimates"].append(p["estimate"])
        if iv is None:
            continue
        t["bounded"] += 1
        t["widths"].append(iv[1] - iv[0])
        if iv[0] > 0 or iv[1] < 0:
            t["excludes_zero"] += 1
            sign = 1 if iv[0] > 0 else -1
            t["positive" if sign > 0 else "negative"] += 1
            t["paper_sign"] += PAPER_SIGN.get((p["transition"], p["pair"])) == sign
    allw = {"changes": [], "controls": []}
    for k, t in rows.items():
        allw["controls" if k.startswith("controls") else "changes"] += t["widths"]
    for t in rows.values():
        w = t.pop("widths")
        t["median_width"] = round(statistics.median(w), 2) if w else None
        e = t.pop("estimates")
        t["estimate_range"] = [round(min(e), 1), round(max(e), 1)]
    out = dict(sorted(rows.items()))
    for part, w in allw.items():
        rs = [t for k, t in rows.items() if k.startswith("controls") == (part == "controls")]
        out[f"all {part}"] = {"profiles": sum(t["profiles"] for t in rs), "bounded": sum(t["bounded"] for t in rs),
                              "excludes_zero": sum(t["excludes_zero"] for t in rs),
                              "median_width": round(statistics.median(w), 2) if w else None}
    return out


def long_agreement(folder: Path, three: Path, two: Path | None) -> dict:
    """Section 5.5: each long window's grown stages and, per interior boundary whose three-stride
    window is a gait change, the swapped-pair contrast against the three- (and two-) stride
    window's at the same stride boundary; sign agreement counted as in ``agreement.png`` (a 0
    agrees with nothing)."""
    from sledmj.reports.survey_figures import EARLY, agreement_rows

    res = [json.loads(p.read_text()) for p in sorted(folder.glob("*-s[0-9][0-9][0-9].json"))]
    rows = agreement_rows(res, three)

    def short2(at, pair):
        f = two / f"{two.name}-s{at:03d}.json" if two else None
        if f is None or not f.is_file():
            return None
        r = json.loads(f.read_text())
        return r["uncertainty"]["boundaries"][r["boundary"]]["pairs"][pair]["value"]

    table = []
    for x in rows:
        table.append({"window": x["window"].rsplit("-", 1)[1], "boundary": x["boundary"], "stride": x["stride"],
                      "type": x["type"], "pair": x["pair"], "long": round(x["long"], 1), "three": round(x["short"], 1),
                      "two": None if short2(x["stride"], x["pair"]) is None else round(short2(x["stride"], x["pair"]), 1)})
    same = [t for t in table if t["long"] * t["three"] > 0]
    early = [t for t in table if t["boundary"] <= EARLY]
    ratio = [abs(x["long"] / x["short"]) for x in rows if x["boundary"] <= EARLY and x["long"] * x["short"] > 0]
    with2 = [t for t in table if t["two"] is not None]
    return {"stages": {r["key"].rsplit("-", 1)[1]: {"R2_w": [None if st["R2_w"] is None else round(st["R2_w"], 3)
                                                              for st in r["stages"]],
                                                     "final": [round(r[k], 3) for k in ("R2_T", "R2_F", "R2_D", "R2_w")],
                                                     "residual_norm": r["residual_norm"],
                                                     "cpu_seconds": round(r["cpu_seconds"]),
                                                     "tries": sum(len(st["tries"]) for st in r["stages"])}
                       for r in res},
            "boundaries": table, "same_sign_as_three": [len(same), len(table)],
            "same_sign_at_the_first_boundaries": [sum(t in same for t in early), len(early)],
            "ratio_there": [round(min(ratio), 1), round(statistics.median(ratio), 1), round(max(ratio), 1)] if ratio else None,
            "same_sign_later": [sum(t in same for t in table if t["boundary"] > EARLY),
                                sum(t["boundary"] > EARLY for t in table)],
            "same_sign_as_two": [sum(t["long"] * t["two"] > 0 for t in with2), len(with2)]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--changes-and-controls", type=int, default=None, metavar="N",
                    help="only the gait changes and the N controls that --boundaries changes --controls N draws")
    ap.add_argument("--against-three", type=Path, default=None, metavar="DIR",
                    help="a long-window folder: its stages and its contrasts against this three-stride folder's")
    ap.add_argument("--against-two", type=Path, default=None, metavar="DIR", help="with --against-three: and this two-stride folder's")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if not a.folder.is_dir():
        print(f"survey_numbers.py: {a.folder}: no such folder", file=sys.stderr)
        return 2
    if a.against_three is not None:
        d = long_agreement(a.folder, a.against_three, a.against_two)
        print(json.dumps(d, indent=1) if a.json else "\n".join(f"{k}: {v}" for k, v in d.items()))
        return 0
    d = numbers(a.folder, a.changes_and_controls)
    if a.json:
        print(json.dumps(d, indent=1))
        return 0
    for k, v in d.items():
        if k in ("hypotheses", "left_out"):
            print(f"{k}:")
            for x in v:
                print("   ", x)
        elif k == "profiles" and v:
            print("profiles:")
            for t, x in v.items():
                print(f"    {t:20s} {x}")
        elif k == "types":
            print("types:")
            for t, x in v.items():
                print(f"    {t:13s} {x}")
        else:
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
