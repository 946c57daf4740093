"""--start own against the committed individual_1-w3, window by window (docs/survey.md 5.10).

Run from the checkout: ``python fitting/survey/individual_1-w3-own/compare.py
fitting/survey/individual_1-w3-own fitting/survey/individual_1-w3 [OWN_REPLAY.json REF_REPLAY.json]``
(the optional files: ``python -m sledmj.survey.replay DIR --json`` of each folder) ."""
import collections, json, sys, statistics
from pathlib import Path
own_dir, ref_dir = Path(sys.argv[1]), Path(sys.argv[2])
ref = {p.stem: json.loads(p.read_text()) for p in sorted(ref_dir.glob("individual_1-w3-s*.json"))}
own = {p.stem: json.loads(p.read_text()) for p in sorted(own_dir.glob("individual_1-w3-s*.json"))}
print("windows", len(own), "of", len(ref))
reordered = [k for k, r in own.items() if "touchdown order of" in r["start"]["how"]]
kept = [k for k, r in own.items() if "gait start kept" in r["start"]["how"]]
gait = [k for k in own if k not in reordered]
change01 = [k for k, r in own.items() if r["gaits"][0] != r["gaits"][1]]
print("reordered", len(reordered), "kept (fallback)", len(kept), "gait start", len(gait), "change at 0->1", len(change01))
same = [k for k in gait if own[k]["R2_w"] == ref[k]["R2_w"] and own[k]["delta_k_swing_estimate"] == ref[k]["delta_k_swing_estimate"]]
print("gait-start windows reproducing the committed result exactly (R2_w and the 4 Delta k estimates):", len(same), "of", len(gait))
diff = [k for k in gait if k not in same]
for k in diff:
    print("   differs:", k[-4:], "/".join(own[k]["gaits"]), "R2_w", round(ref[k]["R2_w"], 4), "->", round(own[k]["R2_w"], 4),
          "cpu", round(own[k]["cpu_seconds"], 1), own[k]["stop"])
def s0(r):  # the fit's own prescribed stride 0 in the recorded gait
    return bool(r["prescribed_gaits"]) and r["prescribed_gaits"][0] == r["gaits"][0]
for name, ks in (("change at 0->1", change01), ("reordered", reordered), ("kept", kept)):
    print(f"prescribed stride 0 in its recorded gait, {name}: own {sum(s0(own[k]) for k in ks)} ref {sum(s0(ref[k]) for k in ks)} of {len(ks)}")
print("reordered windows: R2_w median own", round(statistics.median(own[k]["R2_w"] for k in reordered), 4),
      "ref", round(statistics.median(ref[k]["R2_w"] for k in reordered), 4),
      "; own higher in", sum(own[k]["R2_w"] > ref[k]["R2_w"] for k in reordered),
      "; own cost lower in", sum(own[k]["cost"] < ref[k]["cost"] for k in reordered))
for k in reordered:
    o, r = own[k], ref[k]
    h = lambda x: x["delta_k_swing_estimate"]["LH"] - x["delta_k_swing_estimate"]["RH"]
    f = lambda x: x["delta_k_swing_estimate"]["LF"] - x["delta_k_swing_estimate"]["RF"]
    print("  ", k[-4:], "/".join(o["gaits"]), "stride0", r["prescribed_gaits"][:1], "->", o["prescribed_gaits"][:1],
          "R2_w %.4f -> %.4f" % (r["R2_w"], o["R2_w"]), "cost %.3f -> %.3f" % (r["cost"], o["cost"]),
          "hind %.2f -> %.2f fore %.2f -> %.2f" % (h(r), h(o), f(r), f(o)))

usable = lambda r: r["R2_w"] >= 0.85 and r["residual_norm"] <= 1e-6
lost = [k for k in reordered if usable(ref[k])]
print("reordered: usable own", sum(usable(own[k]) for k in reordered), "ref", len(lost), "; R2_w max own %.4f" % max(own[k]["R2_w"] for k in reordered),
      "; ref-usable ones by tested type", dict(collections.Counter(ref[k]["transition"] for k in lost)))
print("reordered: dominant cost term", dict(collections.Counter(max(own[k]["cost_terms"].items(), key=lambda t: t[1])[0] for k in reordered)),
      "; median cost %.0f" % statistics.median(own[k]["cost"] for k in reordered),
      "; median evaluations own %d ref %d" % (statistics.median(own[k]["evaluations"] for k in reordered), statistics.median(ref[k]["evaluations"] for k in reordered)))
cpu = [r["cpu_seconds"] for r in own.values()]
print("cpu (workers) total %.0f s, median %.2f, longest %.2f" % (sum(cpu), statistics.median(cpu), max(cpu)))
if len(sys.argv) > 4:
    for name, path in (("own", sys.argv[3]), ("ref", sys.argv[4])):
        w = {x["key"]: x for x in json.loads(Path(path).read_text())["windows"]}
        for lab, ks in (("reordered", reordered), ("change at 0->1", change01)):
            print("replay", name, lab, len(ks), dict(collections.Counter(w[k]["verdict"] for k in ks)))
