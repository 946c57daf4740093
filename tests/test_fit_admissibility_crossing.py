"""The admissibility rule that arms a swing between two samples (``crossing_dips``, kind ``CROSS``).

A fore foot that crosses ahead of its hip just above the ground, stays ahead and above for less
than the samples' spacing and then dips below the ground was charged nothing by the sampled rule
(no sample saw it armed), while the forward mode touches it down at the dip. On the survey window
that showed it (``tests/data/survey-i1w3-s013-grazing.json``): the new rule charges it, the
validator's 4000-sample scan and the forward run agree it is inadmissible, and its exact row
(the crossing state's sensitivity and the implicit function ``psi(t*) = 0``) passes a step study
against central differences; the committed analytic results have no such swing.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.admissibility import (CROSS, DIP_MARGIN, FOOT, NONE, REEMERGENCE_MARGIN, _admissibility, crossing_dips,
                                      sampled_jacobian)
from sledmj.model import Model, Schedule, State
from sledmj.model.layout import N_EVENT_COLUMNS, N_EVENTS, N_STATE, T_STRIDE

DATA = Path(__file__).resolve().parent / "data"
#: Survey window individual_1-w3-s013's fitted solution: foot LF armed between two samples.
GRAZING = DATA / "survey-i1w3-s013-grazing.json"
RTOL = 1e-12


def _solution(path: Path = GRAZING):
    from sledmj.survey.start import solution_from_json

    return solution_from_json(json.loads(path.read_text())["solution"])


def _table(sol) -> np.ndarray:
    return np.column_stack([sol.schedule.events, sol.schedule.durations])


def _violations(model: Model, values: dict, y0: np.ndarray, table: np.ndarray, n: int):
    full = Model(model.params.with_values(values), model.options)
    tr = AnalyticEngine(dense=True, rtol=RTOL, atol=RTOL).simulate(full, State(y0), n, Schedule.from_array(table))
    return tr, _admissibility(tr, values, n, 100)


def test_the_grazing_window_is_charged_at_its_crossing():
    """s013: LF crosses ahead of its hip 2.05e-3 above the ground between samples 95 and 96 of
    stride 1 (0.0165 apart) and dips 7.2e-3 below it: the cheaper way out is to lower the
    crossing, ``h* + margin``; before this rule the term was 0 there."""
    from sledmj.model import LEGS

    sol = _solution()
    tr = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
    v, kinds, frac = _admissibility(tr, sol.model, sol.n_strides, 100)
    rows = np.flatnonzero(v)
    assert rows.size == 1 and kinds[rows[0]] == CROSS and LEGS[rows[0] % 5] == "FL"
    assert v[rows[0]] == pytest.approx(2.05e-3 + REEMERGENCE_MARGIN, abs=1e-5)
    # the entry's time is the crossing's, in stride 1: psi = 0 there and the foot above the ground
    k = rows[0] // 5 // 100
    t_star = tr.stride_start[k] + frac[rows[0]] * tr.events[k, T_STRIDE]
    y = tr.dense(np.array([t_star]))
    from sledmj.model.kinematics import Geometry, foot_height, leg_angle_to_vertical

    fl = LEGS.index("FL")
    assert abs(leg_angle_to_vertical(y, fl)[0]) < 1e-12
    assert foot_height(y, Geometry.of(sol.model), fl)[0] + REEMERGENCE_MARGIN == pytest.approx(v[rows[0]], abs=1e-12)
    # no sample of stride 1 sees LF ahead of its hip and above the ground before the dip
    u = (np.arange(100) + 0.5) / 100
    assert not np.any(np.abs(u - frac[rows[0]]) < 1e-9)


def test_the_validator_and_the_forward_run_agree_with_the_rule():
    """The validator's scan names the dip, and the forward mode touches LF down early (at the
    dip, 0.122 of stride 1, not its prescribed 0.508)."""
    from sledmj.validation.results import foot_below_ground

    sol = _solution()
    pres = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
    assert foot_below_ground(sol.model, pres).startswith("foot FL is below the ground before its touchdown")
    fwd = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides)
    from sledmj.model import LEGS
    from sledmj.model.layout import TD

    td = TD[LEGS.index("FL")]
    T = sol.schedule.durations[1]
    sched = np.mod(sol.schedule.events[1, td], T) / T
    got = np.mod(fwd.events[1, td], fwd.events[1, T_STRIDE]) / fwd.events[1, T_STRIDE]
    assert sched == pytest.approx(0.508, abs=1e-3) and got == pytest.approx(0.122, abs=1e-3)


def test_crossing_dips_cheaper_way_out_and_margins():
    """Synthetic samples: the run crosses ahead of the hip between samples 1 and 2, dips to
    ``h_q``; the charge is ``min(h* + margin, dip_margin - h_q)``, 0 once either is met; a run
    armed at a sample is left to the sampled dip rule; the sample before a touchdown is no dip."""
    m, md = REEMERGENCE_MARGIN, DIP_MARGIN
    t = np.arange(8.0)
    psi = np.array([-0.2, -0.1, 0.1, 0.2, 0.3, 0.3, 0.2, 0.0])
    swing = np.array([1, 1, 1, 1, 1, 1, 1, 0], dtype=bool)

    def run(hs, h):
        return crossing_dips(t, psi, np.asarray(h, dtype=float), swing, lambda a, b: (1.5, hs, True))

    h = [0.05, 0.01, -0.004, -0.006, -0.002, 0.01, 0.002, 0.0]
    got = run(2e-3, h)
    assert len(got) == 1 and got[0][0] == 1 and got[0][3] == 3
    assert got[0][4] == pytest.approx(2e-3 + m) and got[0][5] == CROSS
    got = run(0.02, h)  # a high crossing: lifting the dip is cheaper
    assert got[0][4] == pytest.approx(md + 0.006) and got[0][5] == FOOT
    assert run(-m - 1e-9, h) == []  # crossing below the ground by the margin: not armed
    h2 = list(h)
    h2[2:5] = [md + 1e-9, md + 2e-9, md + 3e-9]  # the foot stays above the dip margin
    assert run(2e-3, h2) == []
    h3 = list(h)
    h3[2] = 1e-4  # sample 2 is ahead and above: armed at a sample, the sampled rule's
    assert run(2e-3, h3) == []
    h4 = [0.05, 0.01, 0.02, 0.03, 0.02, 0.01, -0.01, 0.0]  # only the sample before the touchdown low
    assert run(2e-3, h4) == []
    # a foot that lifts off ahead of its hip (stance at sample 0, psi > 0) and crosses behind it
    # before the first swing sample, then sinks: armed at the crossing if it is after the liftoff
    psi_lo = np.array([0.02, -0.01, -0.05, -0.1, -0.1, -0.05, 0.1, 0.0])
    sw = np.array([0, 1, 1, 1, 1, 1, 1, 0], dtype=bool)
    h_lo = np.array([0.0, 0.002, -0.01, -0.05, -0.03, 0.01, 0.02, 0.0])
    got = crossing_dips(t, psi_lo, h_lo, sw, lambda a, b: (0.5, 3e-4, True))
    assert len(got) == 1 and got[0][0] == 0 and got[0][3] == 3 and got[0][4] == pytest.approx(3e-4 + m)
    assert crossing_dips(t, psi_lo, h_lo, sw, lambda a, b: (0.5, 3e-4, False)) == []  # crossed in stance


def test_committed_analytic_results_have_no_crossing_dip():
    from sledmj.fit.cases import RESULTS_DIR
    from sledmj.io.solution import load_solution

    from test_fit_sampled import ANALYTIC_RESULTS

    for name in ANALYTIC_RESULTS:
        sol = load_solution(RESULTS_DIR / f"{name}.json")
        tr = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
        v, kinds, _ = _admissibility(tr, sol.model, sol.n_strides, 100)
        assert not np.any(kinds == CROSS) and np.all(v == 0.0), name


def _exact_and_central(sol, steps, reference_sample=None):
    """The one active row of ``sol``'s admissibility: its exact derivative in ``[y0 | p | tau]``
    (:func:`sampled_jacobian` on :func:`sample_states` at the row's time) and central differences
    of the row's value (re-simulated, the crossing re-located) at each step."""
    from sledmj.fit.sample_sens import sample_states

    model, n = sol.model, sol.n_strides
    values = dict(model.params.valuesdict())
    y0 = np.asarray(sol.state0.vector, dtype=float)
    table = _table(sol)
    tr, (v, kinds, frac) = _violations(model, values, y0, table, n)
    rows = np.flatnonzero(v)
    assert rows.size == 1
    row = int(rows[0])
    kind, leg, k = int(kinds[row]), row % 5, row // 5 // 100
    t = tr.stride_start[k] + frac[row] * tr.events[k, T_STRIDE]
    ss = sample_states(model, values, y0, n, table, np.array([t]), rtol=RTOL, atol=RTOL)
    assert ss.status == 0
    names = ss.param_names
    G = N_STATE + len(names) + N_EVENT_COLUMNS * n
    dlocal = np.zeros((1, G))
    if kind != CROSS:  # a sample's row moves with u T_k
        dlocal[0, N_STATE + len(names) + N_EVENT_COLUMNS * k + T_STRIDE] = frac[row]
    exact = sampled_jacobian(ss, np.array([kind]), np.array([leg]), dlocal)[0]
    if reference_sample is not None:  # the depth -h of the same foot at a sample (the sampled rule's row)
        kr, ur = reference_sample // 100, (reference_sample % 100 + 0.5) / 100
        sr = sample_states(model, values, y0, n, table, np.array([tr.stride_start[kr] + ur * tr.events[kr, T_STRIDE]]),
                           rtol=RTOL, atol=RTOL)
        dl = np.zeros((1, G))
        dl[0, N_STATE + len(names) + N_EVENT_COLUMNS * kr + T_STRIDE] = ur
        exact = np.vstack([exact, sampled_jacobian(sr, np.array([FOOT]), np.array([leg]), dl)[0]])

    def value(z):
        vals = dict(values, **{nm: float(z[N_STATE + i]) for i, nm in enumerate(names)})
        tab = z[N_STATE + len(names):].reshape(n, N_EVENT_COLUMNS)
        trz, (vv, kk, _) = _violations(model, vals, z[:N_STATE], tab, n)
        out = vv[row] if kk[row] == kind else np.nan  # nan: the step switched the entry's rule
        if reference_sample is None:
            return out
        from sledmj.model.kinematics import Geometry, foot_height

        full = Model(model.params.with_values(vals), model.options)
        tz = trz.stride_start[kr] + ur * trz.events[kr, T_STRIDE]
        return np.array([out, -foot_height(trz.dense(np.array([tz])), Geometry.of(full), leg)[0]])

    z0 = np.concatenate([y0, [values[nm] for nm in names], table.ravel()])
    lo, hi = np.full(G, -np.inf), np.full(G, np.inf)
    for i, nm in enumerate(names):
        lo[N_STATE + i], hi[N_STATE + i] = model.params[nm].min, model.params[nm].max
    v0 = value(z0)
    central = {}
    for h in steps:
        col = np.zeros((G,) + np.shape(v0))
        for j in range(G):
            e = np.zeros(G)
            e[j] = h * max(1.0, abs(z0[j]))
            if z0[j] + 2 * e[j] > hi[j]:  # at an upper bound: second-order one-sided, inwards
                col[j] = (3 * v0 - 4 * value(z0 - e) + value(z0 - 2 * e)) / (2 * e[j])
            elif z0[j] - 2 * e[j] < lo[j]:
                col[j] = (-3 * v0 + 4 * value(z0 + e) - value(z0 + 2 * e)) / (2 * e[j])
            else:
                col[j] = (value(z0 + e) - value(z0 - e)) / (2 * e[j])
        central[h] = col.T
    return exact, central, kind


@pytest.mark.slow
def test_crossing_row_matches_central_differences_with_a_step_study():
    """s013's crossing row in every input (state, parameters, schedule), steps 1e-4 .. 1e-8
    (``pytest -s`` prints the study: docs/derivatives.md section 7 quotes it). The fit left LF's
    sample just after the crossing 3.2e-6 below the ground (so that no sample sees the foot armed):
    a step that lifts it above the ground arms the run at that sample and switches the entry to the
    sampled dip rule (a jump of the cost, not a derivative); such columns are counted and left out
    at that step, and the steps below 1e-5 must switch none."""
    steps = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
    exact, central, kind = _exact_and_central(_solution(), steps, reference_sample=116)
    assert kind == CROSS
    errs, switched, ref = {}, {}, {}
    for h, c in central.items():
        ok = np.isfinite(c[0])
        switched[h] = int(np.count_nonzero(~ok))
        # relative to the row's largest derivative (the columns a step switches are the largest)
        errs[h] = float(np.abs(exact[0] - c[0])[ok].max() / np.abs(exact[0]).max())
        ref[h] = float(np.abs(exact[1] - c[1]).max() / np.abs(exact[1]).max())
    print("s013 crossing row: relative error by step " + ", ".join(f"{h:.0e}: {e:.1e}" for h, e in errs.items())
          + "; columns switched to the sampled rule " + ", ".join(f"{h:.0e}: {k}" for h, k in switched.items())
          + f"; {exact.shape[1]} columns, largest derivative {np.abs(exact[0]).max():.2e}; the depth row of the same "
          "foot at sample 116 (the sampled rule's, for the differences' floor over three strides) "
          + ", ".join(f"{h:.0e}: {e:.1e}" for h, e in ref.items()))
    assert all(switched[h] == 0 for h in steps if h < 1e-6), switched
    # three strides: below 1e-5 the differences themselves are noisy (the tugline's slack/taut
    # switches, docs/derivatives.md section 7), the sampled rule's own row with them
    assert min(errs.values()) < 1e-6 and errs[1e-4] < 1e-6, errs
    assert min(errs.values()) <= 2 * min(ref.values()), (errs, ref)


def test_crossing_gradient_matches_central_differences_on_a_straight_path():
    """The projected gradient of ``h(y(t*))``, ``psi(y(t*)) = 0``, on the path ``y + d + f t`` (any
    smooth path with the rate ``f`` at the crossing has the same first derivative): central
    differences in every state component (the root re-solved) and in ``l``, ``l_b``."""
    from scipy.optimize import brentq

    from sledmj.engines.analytic.dynamics import C_L, C_LB, constants_from_values
    from sledmj.fit.admissibility import _geometry, crossing_gradient
    from sledmj.model.kinematics import foot_height, leg_angle_to_vertical
    from sledmj.model.layout import ALPHA, PITCH

    sol = _solution()
    c = constants_from_values(dict(sol.model.params.valuesdict()))
    tr = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
    leg = 1
    t0 = 1.9243  # near s013's crossing
    y = tr.dense(np.array([t0]))[0]
    f = (tr.dense(np.array([t0 + 1e-6]))[0] - tr.dense(np.array([t0 - 1e-6]))[0]) / 2e-6
    y = y - f * (float(leg_angle_to_vertical(y[None], leg)[0]) / (f[ALPHA[leg]] + f[PITCH]))  # psi(y) = 0

    def v(d, cv):
        g = _geometry(cv)
        ts = brentq(lambda s: float(leg_angle_to_vertical((y + d + f * s)[None], leg)[0]), -0.01, 0.01, xtol=1e-15)
        return float(foot_height((y + d + f * ts)[None], g, leg)[0])

    gy, gc = crossing_gradient(leg, y, f, c)
    step = 1e-6
    for k in range(y.size):
        e = np.zeros(y.size)
        e[k] = step
        assert gy[k] == pytest.approx((v(e, c) - v(-e, c)) / (2 * step), abs=1e-8), k
    for ci in (C_L, C_LB):
        e = np.zeros_like(c)
        e[ci] = step
        assert gc[ci] == pytest.approx((v(np.zeros_like(y), c + e) - v(np.zeros_like(y), c - e)) / (2 * step), abs=1e-8)
    assert abs(gy @ f) < 1e-12  # no component along the flow: the row does not depend on which time is held


def test_fit_problem_jacobian_of_the_crossing_row(data_dir):
    """Through the fit's own path (``FitProblem``: the entry's time from ``adm_fractions``, the chain
    to the decision vector): the crossing row of s013 against central differences of the
    residual vector, at the steps below the switch to the sampled rule (the study above)."""
    from sledmj.cli.common import load_recording_arg
    from sledmj.fit.problem import FitProblem
    from sledmj.fit.terms import CostWeights
    from sledmj.survey.task import SurveySettings
    from sledmj.survey.windows import windows
    import argparse

    fix = json.loads(GRAZING.read_text())
    rec = load_recording_arg(fix["file"], argparse.Namespace(data=str(data_dir), rate_hz=None, mass_kg=None, l0_m=None,
                                                            limbs=None))
    w = windows(rec, fix["strides"], select=(fix["first_stride"], fix["first_stride"] + 1)).windows[0]
    st = SurveySettings.from_dict(fix["settings"])
    weights = CostWeights(timing=st.timing, force=st.force, duration=st.duration, residual=st.penalties[-1],
                          admissibility=st.admissibility, order=st.order)
    p = FitProblem.from_solution(_solution(), w.target(), weights, kind="transition",
                                 engine=AnalyticEngine(dense=True, rtol=RTOL, atol=RTOL))
    x = p.x0()
    sim = p._simulate(x)
    row = np.flatnonzero(sim.adm_kinds == CROSS)
    assert row.size == 1 and np.count_nonzero(sim.adm_kinds) == 1
    e0 = p.evaluations
    _, J = p.jacobian(x)
    assert p.evaluations == e0  # exact rows, no difference columns
    sl = p.layout.admissibility
    jr = J[sl][row[0]]
    assert np.abs(jr).max() > 0
    errs, switched = {}, {}
    for h in (1e-6, 1e-7, 1e-8):
        col = np.full(x.size, np.nan)
        for j in range(x.size):
            xp, xm = x.copy(), x.copy()
            xp[j] = min(x[j] + h, p.upper[j])
            xm[j] = max(x[j] - h, p.lower[j])
            sp, sm = p._simulate(xp), p._simulate(xm)
            if sp.adm_kinds[row[0]] == CROSS and sm.adm_kinds[row[0]] == CROSS:  # else: switched rule
                col[j] = (p._residuals_of(sp, p.weights.residual)[sl][row[0]]
                          - p._residuals_of(sm, p.weights.residual)[sl][row[0]]) / (xp[j] - xm[j])
        ok = np.isfinite(col)
        switched[h] = int(np.count_nonzero(~ok))
        errs[h] = float(np.abs(jr - col)[ok].max() / np.abs(jr).max())
    print("s013 crossing row through FitProblem: relative error by step " + ", ".join(f"{h:.0e}: {e:.1e}" for h, e in errs.items())
          + "; columns switched to the sampled rule " + ", ".join(f"{h:.0e}: {k}" for h, k in switched.items())
          + f" of {x.size}")
    assert switched[1e-8] == 0 and min(errs.values()) < 1e-4, (errs, switched)


def _crossings(sol):
    """{leg: [crossing_dips entries]} of a solution's prescribed run."""
    from sledmj.fit.admissibility import _crossing_locator, _geometry, sample_times
    from sledmj.model.kinematics import foot_height, leg_angle_to_vertical

    tr = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
    t = sample_times(tr, sol.n_strides)
    y, st, g = tr.dense(t), tr.dense.stance(t), _geometry(sol.model)
    return {i: crossing_dips(t, leg_angle_to_vertical(y, i), foot_height(y, g, i), ~st[:, i], _crossing_locator(tr, g, i))
            for i in range(4)}


@pytest.mark.slow
@pytest.mark.parametrize("folder", ["individual_1-w3", "individual_1-w2"])
def test_every_survey_swing_armed_between_the_samples_is_charged(folder):
    """Over a committed survey folder: every swing that :func:`sledmj.survey.replay.grazing` (the
    validator's 4000-sample scan) finds armed and then below the ground, unseen by the fit's
    samples, is charged by the rule; a charged run it does not find is one within the margins
    (crossing less than ``margin`` below the ground, or no dip below it). ``pytest -s`` prints the
    counts (docs/derivatives.md section 7)."""
    from sledmj.fit.cases import RESULTS_DIR
    from sledmj.model import LEGS
    from sledmj.model.legs import LIMB_TO_LEG
    from sledmj.survey.replay import grazing
    from sledmj.survey.start import solution_from_json

    root = RESULTS_DIR.parent / "survey" / folder
    files = sorted(root.glob(f"{folder}-s*.json"))
    if not files:
        pytest.skip(f"no survey windows in {root}")
    unseen = charged = margin_only = 0
    for p in files:
        sol = solution_from_json(json.loads(p.read_text())["solution"])
        found = _crossings(sol)
        legs_graze = set()
        for gz in grazing(sol):
            if not gz["fit_armed"]:
                unseen += 1
                leg = LEGS.index(LIMB_TO_LEG[gz["limb"]])
                legs_graze.add(leg)
                assert found[leg], (p.name, gz)
        for leg, dips in found.items():
            charged += len(dips)
            if leg not in legs_graze:
                margin_only += len(dips)
                for j, ts, hs, q, v, side in dips:  # the validator passes it: within the margins
                    assert hs <= 0.0 or v <= DIP_MARGIN, (p.name, leg, hs, v)
    print(f"{folder}: {len(files)} windows, {unseen} swings armed between the samples and then below the ground "
          f"(grazing), all charged; {charged} charged runs, {margin_only} of them within the margins only")
