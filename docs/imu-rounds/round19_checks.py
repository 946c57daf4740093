"""Round 19's checks (docs/imu-experiments.md 21.1 item 1): three-member time folds, baseline and (O2P).

python docs/imu-rounds/round19_checks.py DIR: DIR holds `time-{base,o2p}-{1,2}.err` (the stderr of
`python -m sledmj.imu.folds ... --json`, one JSON line per fold).
"""
import json, sys
import numpy as np
R = sys.argv[1] if len(sys.argv) > 1 else "/tmp/r21"
rows = {}
for arm in ("base", "o2p"):
    for d in (1, 2):
        try:
            for l in open(f"{R}/time-{arm}-{d}.err"):
                if l.startswith("{"):
                    r = json.loads(l); rows[(arm, r["recording"], r["fold"])] = r
        except FileNotFoundError:
            pass
ok, diffs = True, []
for rec in ("Individual 1", "Individual 2"):
    for fold in ("A", "B"):
        if not all((a, rec, fold) in rows for a in ("base", "o2p")):
            print(rec, fold, "incomplete"); ok = None; continue
        b, c = rows[("base", rec, fold)], rows[("o2p", rec, fold)]
        pb, pc = b["hind_gap"]["plain"], c["hind_gap"]["plain"]
        d = pc["iou_mean"] - pb["iou_mean"]; diffs.append(d)
        g = pc["hind_gap"]
        okf = d >= -0.010 and pc["order_accuracy"] >= pb["order_accuracy"] - 0.05 and abs(g["inferred_mean_ms"] - g["video_mean_ms"]) <= 5
        ok = ok and okf
        print(rec, fold, "steps", b["steps_done"], c["steps_done"], "four %.4f -> %.4f (%+.4f) hind %.4f -> %.4f order %.3f -> %.3f gap video %.1f: %.1f -> %.1f tta %.4f -> %.4f ok %s" % (
            pb["iou_mean"], pc["iou_mean"], d, pb["iou_hind"], pc["iou_hind"], pb["order_accuracy"], pc["order_accuracy"],
            g["video_mean_ms"], pb["hind_gap"]["inferred_mean_ms"], g["inferred_mean_ms"], b["mirror_tta"]["iou_mean"], c["mirror_tta"]["iou_mean"], okf))
if len(diffs) == 4:
    ok = ok and np.mean(diffs) >= -0.005
    print("mean %+.4f" % np.mean(diffs))
print("PASS" if ok else ("INCOMPLETE" if ok is None else "NOT PASSED"))
