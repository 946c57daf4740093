"""Gait-fold checks of rounds 16 and 17 (docs/imu-experiments.md 18.1 / 19.1 item 4 (a)-(c)), each arm against the baseline.

python docs/imu-rounds/gaitfold_checks.py DIR SEED SEED: DIR holds `gait-<arm>-<seed>.json`, the `--json`
output of `python -m sledmj.imu.gaitfolds ... --hind-decoder gap`, one file per arm and seed (`base` the baseline).
"""
import glob, json, os, sys
import numpy as np
from foldrows import gait_rows, metrics, print_rows
R = sys.argv[1] if len(sys.argv) > 1 else "/tmp/r19"
SEEDS = tuple(int(s) for s in (sys.argv[2:] or ["21", "22"]))
ARMS = ("base",) + tuple(sorted({os.path.basename(f).split("-")[1] for f in glob.glob(f"{R}/gait-*-*.json")} - {"base"}))
rows = gait_rows(R, ARMS, SEEDS)
m = lambda arm, seed, fold: metrics(rows[(arm, seed, fold)])  # noqa: E731
print_rows(rows)
F = ("T-R", "R-T")
for cand in ARMS[1:]:
    if not all((a, s, f) in rows for a in ("base", cand) for s in SEEDS for f in F):
        print(cand, "incomplete"); continue
    M = {(a, s, f): m(a, s, f) for a in ("base", cand) for s in SEEDS for f in F}
    mean = lambda key, a, s=None, f=None: float(np.mean([M[(a, ss, ff)][key] for ss in SEEDS for ff in F if (s is None or ss == s) and (f is None or ff == f)]))
    print(f"== {cand} against base")
    gain = mean("hind", cand) - mean("hind", "base")
    per_seed = {s: mean("hind", cand, s) - mean("hind", "base", s) for s in SEEDS}
    a_ok = gain >= 0.020 and all(v > 0 for v in per_seed.values())
    print("(a) hind base %.4f cand %.4f gain %+.4f; per seed %s -> %s" % (mean("hind", "base"), mean("hind", cand), gain, {s: round(v, 4) for s, v in per_seed.items()}, a_ok))
    print("    four-limb base %.4f cand %.4f" % (mean("four", "base"), mean("four", cand)))
    b_ok, c_ok, dist = True, True, {}
    for f in F:
        dh, d4 = mean("hind", cand, f=f) - mean("hind", "base", f=f), mean("four", cand, f=f) - mean("four", "base", f=f)
        b_ok &= dh >= -0.005 and d4 >= -0.005
        for a in ("base", cand):
            dist[(a, f)] = abs(mean("gp", a, f=f) - mean("gv", a, f=f))
        e1b, e1c, e2b, e2c = abs(mean("e1", "base", f=f)), abs(mean("e1", cand, f=f)), abs(mean("e2", "base", f=f)), abs(mean("e2", cand, f=f))
        ob, oc = mean("order", "base", f=f), mean("order", cand, f=f)
        ok = dist[(cand, f)] < dist[("base", f)] and e2c < e2b and e1c <= e1b + 3 and oc >= ob - 0.05
        c_ok &= ok
        print(f"    {f}: hind {dh:+.4f} four {d4:+.4f}; gap dist {dist[('base', f)]:.1f} -> {dist[(cand, f)]:.1f}; |e1| {e1b:.1f} -> {e1c:.1f}; |e2| {e2b:.1f} -> {e2c:.1f}; order {ob:.3f} -> {oc:.3f}; (c) fold ok {ok}")
    dm = np.mean([dist[("base", f)] for f in F]) - np.mean([dist[(cand, f)] for f in F])
    rb, rc = mean("r", "base"), mean("r", cand)
    c_ok &= dm >= 3 and rc >= rb - 0.10
    print("(b) %s; (c) gap closer by %.1f ms (>= 3), r %.3f -> %.3f; (c) %s" % (b_ok, dm, rb, rc, c_ok))
    print("PASS (a)-(c)" if a_ok and b_ok and c_ok else "FAIL (a)-(c)")
