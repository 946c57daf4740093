"""Round 18's checks (docs/imu-experiments.md 20.1 item 4): gait folds and one-member time folds.

python docs/imu-rounds/round18_checks.py DIR: DIR holds `gait-{base,o2p}-{23,24}.json` (gaitfolds --json) and
`time-{1,2}.err` (the stderr of `python -m sledmj.imu.folds ... --json`, one JSON line per fold).
"""
import json
import numpy as np
from foldrows import gait_rows, metrics, print_rows
import sys
R = sys.argv[1] if len(sys.argv) > 1 else "/tmp/r20"
SEEDS, F = (23, 24), ("T-R", "R-T")
rows = gait_rows(R, ("base", "o2p"), SEEDS)
m = lambda arm, seed, fold: metrics(rows[(arm, seed, fold)])  # noqa: E731
print_rows(rows)
ok_all = True
if all((a, s, f) in rows for a in ("base", "o2p") for s in SEEDS for f in F):
    M = {(a, s, f): m(a, s, f) for a in ("base", "o2p") for s in SEEDS for f in F}
    mean = lambda key, a, s=None, f=None: float(np.mean([M[(a, ss, ff)][key] for ss in SEEDS for ff in F if (s is None or ss == s) and (f is None or ff == f)]))
    gain = mean("hind", "o2p") - mean("hind", "base"); per = {s: mean("hind", "o2p", s) - mean("hind", "base", s) for s in SEEDS}
    a = gain >= 0.020 and all(v > 0 for v in per.values())
    print("(a) hind %.4f -> %.4f gain %+.4f per seed %s: %s" % (mean("hind", "base"), mean("hind", "o2p"), gain, {s: round(v, 4) for s, v in per.items()}, a))
    print("    four-limb %.4f -> %.4f" % (mean("four", "base"), mean("four", "o2p")))
    b, c, dist = True, True, {}
    for f in F:
        dh, d4 = mean("hind", "o2p", f=f) - mean("hind", "base", f=f), mean("four", "o2p", f=f) - mean("four", "base", f=f)
        b &= (dh >= -0.005 and d4 >= -0.005) if f == "T-R" else (dh >= 0 and d4 >= 0)
        for arm in ("base", "o2p"):
            dist[(arm, f)] = abs(mean("gp", arm, f=f) - mean("gv", arm, f=f))
        e1b, e1c, e2b, e2c = (abs(mean(k, arm, f=f)) for k, arm in (("e1", "base"), ("e1", "o2p"), ("e2", "base"), ("e2", "o2p")))
        ob, oc = mean("order", "base", f=f), mean("order", "o2p", f=f)
        okf = dist[("o2p", f)] < dist[("base", f)] and e2c < e2b and e1c <= e1b + 3 and (f == "R-T" or oc >= ob - 0.05)
        c &= okf
        print(f"    {f}: hind {dh:+.4f} four {d4:+.4f}; gap dist {dist[('base', f)]:.1f} -> {dist[('o2p', f)]:.1f}; |e1| {e1b:.1f} -> {e1c:.1f}; |e2| {e2b:.1f} -> {e2c:.1f}; order {ob:.3f} -> {oc:.3f}{' (reported)' if f == 'R-T' else ''}; ok {okf}")
    dm = np.mean([dist[("base", f)] for f in F]) - np.mean([dist[("o2p", f)] for f in F])
    rb, rc = mean("r", "base"), mean("r", "o2p")
    c &= dm >= 3 and rc >= rb - 0.10
    print("(b) %s; (c, gait folds) gap closer by %.1f ms, r %.3f -> %.3f: %s" % (b, dm, rb, rc, c))
    ok_all = a and b and c
else:
    print("gait folds incomplete"); ok_all = False
base = {("Individual 1", "A"): (0.8611, 0.968), ("Individual 1", "B"): (0.9054, 1.0), ("Individual 2", "A"): (0.9102, 1.0), ("Individual 2", "B"): (0.8936, 0.970)}
diffs, d_ok, n = [], True, 0
for d in (1, 2):
    try:
        lines = [json.loads(l) for l in open(f"{R}/time-{d}.err") if l.startswith("{")]
    except FileNotFoundError:
        lines = []
    for r in lines:
        p = r["hind_gap"]["plain"]; g = p["hind_gap"]; b4, bo = base[(r["recording"], r["fold"])]
        diffs.append(p["iou_mean"] - b4); n += 1
        okf = p["iou_mean"] - b4 >= -0.010 and abs(g["inferred_mean_ms"] - g["video_mean_ms"]) <= 5 and p["order_accuracy"] >= bo - 0.05
        d_ok &= okf
        print("time", r["recording"], r["fold"], r["steps_done"], "%.4f (base %.4f, %+.4f) hind %.4f gap %.1f -> %.1f order %.3f (base %.3f) tta %.4f ok %s" % (
            p["iou_mean"], b4, p["iou_mean"] - b4, p["iou_hind"], g["video_mean_ms"], g["inferred_mean_ms"], p["order_accuracy"], bo, r["mirror_tta"]["iou_mean"], okf))
if n == 4:
    d_ok &= np.mean(diffs) >= -0.005
    print("(d) mean %+.4f: %s" % (np.mean(diffs), d_ok))
else:
    print("time folds incomplete (%d of 4)" % n); d_ok = False
print("PASS" if ok_all and d_ok else "NOT PASSED")
