"""Design check of --start own (docs/survey.md 5.9), no fit: one prescribed simulation of each
candidate start of the 67 three-stride windows of Individual 1 with a gait change between strides
0 and 1 (gait: the default; own_fit: stride 0's row, k_pre and leg angles/rates from its own gait's
fit; row: its row alone; td: the chosen rule, the differing pairs' touchdowns exchanged; tdlo: and
their liftoffs; then the committed transition fits extended), and what --start own gives all 187.
Run from the checkout: python fitting/survey/individual_1-w3-own/design/starts.py"""
import numpy as np
from sledmj.data.recording import load_recording
from sledmj.survey.windows import windows
from sledmj.survey.start import catalog, start_for
from sledmj.io.solution import load_solution, Solution
from sledmj.fit.problem import FitProblem
from sledmj.fit.terms import CostWeights
from sledmj.survey.task import SurveySettings
from sledmj.engines.analytic import AnalyticEngine
from sledmj.model import Model, Schedule
from sledmj.model.layout import TD, LO
rec = load_recording("../shared/data/sled-dogs/Individual_1_GX010290_120_Hz.csv")
ws = [w for w in windows(rec, 3).windows if w.gaits[0] != w.gaits[1]]
cat = catalog(rec.path.name, "fitting/results")
st = SurveySettings()
wt = CostWeights(timing=st.timing, force=st.force, duration=st.duration, residual=st.penalties[0],
                 admissibility=st.admissibility, order=st.order)
eng = AnalyticEngine(dense=True)
PAIRS = ((0, 2), (1, 3))  # model legs BL, FL, BR, FR: hind (BL, BR), fore (FL, FR)
def swapped(a, b):
    wa, wb = a.schedule.wrapped()[0], b.schedule.wrapped()[0]
    return [p for p in PAIRS if (wa[TD[p[0]]] < wa[TD[p[1]]]) != (wb[TD[p[0]]] < wb[TD[p[1]]])]
def v_own_fit(g, A):  # first proposal: stride 0's row, k_pre and leg angles/rates from A's fit, the rest from B
    from sledmj.model import LEGS
    from sledmj.model.parameters import k_pre_name
    params = g.model.params
    for leg in LEGS:
        n = k_pre_name(leg); v = A.model.params[n].value
        params = params.set(n, value=v, min=min(params[n].min, v), max=max(params[n].max, v))
    legs = {f"{a}_{leg}": A.state0[f"{a}_{leg}"] for leg in LEGS for a in ("alpha", "dalpha")}
    t = g.schedule.as_array().copy(); t[0] = A.schedule.as_array()[0]
    return Solution(Model(params, g.model.options), g.state0.replace(**legs), g.n_strides, Schedule.from_array(t), name=g.name)
def v_row(g, A):  # A's schedule row 0 only
    t = g.schedule.as_array().copy(); t[0] = A.schedule.as_array()[0]
    return Solution(g.model, g.state0, g.n_strides, Schedule.from_array(t), name=g.name)
def v_td(g, A):  # B's row 0 with the swapped pairs' touchdown times exchanged
    t = g.schedule.as_array().copy()
    for i, j in swapped(A, g):
        t[0, TD[i]], t[0, TD[j]] = t[0, TD[j]], t[0, TD[i]]
    return Solution(g.model, g.state0, g.n_strides, Schedule.from_array(t), name=g.name)
def v_tdlo(g, A):  # and their liftoffs
    t = g.schedule.as_array().copy()
    for i, j in swapped(A, g):
        for c in (TD, LO):
            t[0, c[i]], t[0, c[j]] = t[0, c[j]], t[0, c[i]]
    return Solution(g.model, g.state0, g.n_strides, Schedule.from_array(t), name=g.name)
names = ["gait", "own_fit", "row", "td", "tdlo"]
res = {n: [] for n in names}
for w in ws:
    g, _, _ = start_for(w.gaits, cat, w.boundary, policy="gait")
    A = load_solution(cat.gaits[w.gaits[0]])
    for n, sol in zip(names, (g, v_own_fit(g, A), v_row(g, A), v_td(g, A), v_tdlo(g, A))):
        p = FitProblem.from_solution(sol, w.target(), wt, kind="transition", engine=eng)
        e = p.evaluate(p.x0())
        res[n].append((float(e.cost), e.scores.R2_w, e.scores.residual_norm, (e.gaits[0] if e.gaits else None) == w.gaits[0]))
for n in names:
    a = np.array([r[:3] for r in res[n]], float)
    print(n, "simulate", int(np.isfinite(a[:, 1]).sum()), "of", len(ws), "median cost", np.median(a[:, 0]),
          "stride0 recorded", sum(r[3] for r in res[n]), "median |R| (simulating)", np.nanmedian(a[:, 2]))

# the committed transition fit A->B for strides 0-1, stride 2 its stride 1 repeated, k_swing_1 = k_swing_2 = k_swing_0
from sledmj.survey.start import two_stride, extend
from sledmj.model import LEGS
from sledmj.model.parameters import k_swing_name
out = []
for w in ws:
    name = f"{w.gaits[0]}->{w.gaits[1]}"
    if name not in cat.transitions:
        continue
    t = extend(two_stride(load_solution(cat.transitions[name])), 3)
    params = t.model.params
    for leg in LEGS:
        v = params[k_swing_name(leg, 0)].value
        for m in (1, 2):
            n = k_swing_name(leg, m); params = params.set(n, value=v, min=min(params[n].min, v), max=max(params[n].max, v))
    t = Solution(Model(params, t.model.options), t.state0, 3, t.schedule, name=t.name)
    p = FitProblem.from_solution(t, w.target(), wt, kind="transition", engine=eng)
    e = p.evaluate(p.x0())
    out.append((name, float(e.cost), e.scores.R2_w, e.scores.residual_norm, e.gaits))
import collections
print("transition starts:", len(out), "simulate", sum(np.isfinite(o[2]) for o in out),
      "stride0 recorded", sum(bool(o[4]) and o[4][0] == o[0].split('->')[0] for o in out),
      "median cost", np.median([o[1] for o in out]), collections.Counter(o[0] for o in out))
for o in out[:8]: print(o)

# what --start own gives every window
import collections
from sledmj.data.recording import load_recording
from sledmj.survey.windows import windows
from sledmj.survey.start import catalog, start_for
c = collections.Counter(); fell = []
for w in windows(rec, 3).windows:
    g, hg, _ = start_for(w.gaits, cat, w.boundary, policy="gait")
    o, ho, _ = start_for(w.gaits, cat, w.boundary, policy="own")
    same = (o.schedule.as_array() == g.schedule.as_array()).all()
    k = ("change01" if w.gaits[0] != w.gaits[1] else "no change01", "reordered" if not same else ("kept: " + ho.split("(own: ")[-1] if "own:" in ho else "same"))
    c[k] += 1
    if "own:" in ho: fell.append((w.key[-4:], "/".join(w.gaits)))
for k, v in sorted(c.items()): print(k, v)
print(fell)
