"""The n-stride periodic system and switching onto the period-doubled branch.

A closed form first (the logistic map's flip at r = 3 through the same n-stride machinery), then
Individual 2 TranR in the leg stiffness k, whose period doubling the one-stride branch reports
(tests/test_continuation_gallop.py brackets it by finite-difference monodromies).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sledmj.continuation.arclength import Inspection, Settings, continue_branch, tangent
from sledmj.continuation.branch import make_system, run_branch
from sledmj.continuation.doubled import EVENT_ROWS, SUMMED_ROWS, GallopStrides
from sledmj.continuation.nstride import NStrideSystem, StrideLinearisation, pitchfork_direction, seed
from sledmj.continuation.switch import run_doubled
from sledmj.io.solution import load_solution
from sledmj.model import layout as L
from sledmj.stability.floquet import to_section

RESULTS = Path(__file__).resolve().parents[1] / "fitting" / "results"


# --- closed form: the logistic map x -> r x (1 - x) ---------------------------------------------------
def _logistic(y, tau, p):
    x, r = float(y[0]), float(p[0])
    f = r * x * (1 - x)
    fx, fr = r * (1 - 2 * x), x * (1 - x)
    # one summed row, start minus end (as a gallop's periodic rows); no own unknowns
    return StrideLinearisation(np.array([f]), np.array([x - f]), np.array([[fx]]), np.zeros((1, 0)), np.array([[fr]]),
                               np.array([[1 - fx]]), np.zeros((1, 0)), np.array([[-fr]]))


def _logistic_system(n: int) -> NStrideSystem:
    return NStrideSystem(_logistic, n, 1, 0, 1, [], [0], np.zeros(2), np.eye(2))


def test_the_logistic_flip_is_found_and_followed_onto_its_closed_form_period_two_orbits():
    one, two = _logistic_system(1), _logistic_system(2)
    F1, J1 = (lambda u: one.evaluate(u)[0]), (lambda u: one.evaluate(u)[1])
    flip = lambda u: Inspection(tests={"pd": u[1] * (1 - 2 * u[0]) + 1.0})  # f'(x*) + 1
    st = Settings(ds=0.05, max_points=40, tol=1e-13)
    b1 = continue_branch(F1, J1, np.array([1 - 1 / 2.5, 2.5]), lam_range=(2.5, 3.5), settings=st, inspect=flip)
    pd = [s for s in b1.special if s.kind == "pd"]
    assert len(pd) == 1 and pd[0].lam == pytest.approx(3.0, abs=1e-5)
    u_bp = np.array([1 - 1 / pd[0].lam, pd[0].lam])
    F2, J2 = (lambda u: two.evaluate(u)[0]), (lambda u: two.evaluate(u)[1])
    phi = pitchfork_direction(J2(u_bp), tangent(J1(u_bp)))
    assert abs(phi[1]) < 1e-4  # the doubled branch leaves with r held
    u0 = seed(F2, J2, u_bp, phi, 0.02, st)
    b2 = continue_branch(F2, J2, u0, lam_range=(2.5, 3.5), settings=Settings(ds=0.02, max_points=25, tol=1e-13))
    assert len(b2.points) >= 10
    for p in b2.points:
        x, r = p.u
        assert r > 3.0
        roots = (r + 1 + np.array([1.0, -1.0]) * np.sqrt((r - 3) * (r + 1))) / (2 * r)  # the period-2 orbit
        assert min(abs(x - roots)) < 1e-9
        y = two.evaluate(p.u)[2]
        assert abs(y[1] - y[0]) == pytest.approx(np.sqrt((r - 3) * (r + 1)) / r, rel=1e-7)  # not period 1


def test_the_n_stride_system_of_one_stride_is_the_one_stride_system():
    sol = load_solution(RESULTS / "ind2-tranr.json")
    g = make_system(sol, "k")
    s1 = GallopStrides(g, 1)
    u = g.start()
    order = [list(L.SOLVER_RESIDUALS).index(k) for k in (*EVENT_ROWS, *SUMMED_ROWS)]
    np.testing.assert_allclose(s1.residual(s1.lift(u)), g.residual(u)[order], atol=1e-14)
    np.testing.assert_allclose(s1.jacobian(s1.lift(u)), g.jacobian(u)[order], atol=1e-10)


def test_the_two_stride_jacobian_is_exact_by_a_step_study():
    sol = load_solution(RESULTS / "ind2-tranr.json")
    s2 = GallopStrides(make_system(sol, "k"), 2)
    u = s2.lift(make_system(sol, "k").start())
    u[len(u) - 3] *= 1.002  # stride 0 a little longer than stride 1: the strides differ
    J = s2.jacobian(u)
    assert J.shape == (2 * 9 + 14, 2 * 9 + 14 + 1)
    errs = []
    for h in (1e-4, 1e-5, 1e-6):
        Jf = np.column_stack([(s2.residual(u + h * e) - s2.residual(u - h * e)) / (2 * h) for e in np.eye(u.size)])
        errs.append(np.abs(Jf - J).max() / np.abs(J).max())
    assert min(errs) < 1e-8, errs
    assert errs[0] > errs[1]  # the central differences' truncation error shrinks towards the exact Jacobian


@pytest.fixture(scope="module")
def doubled(tmp_path_factory):
    out = tmp_path_factory.mktemp("pd")
    sol = load_solution(RESULTS / "ind2-tranr.json")
    one = run_branch(sol, "k", (3.0, 60.0), out / "one", settings=Settings(ds=0.1, max_points=7))
    i = next(k for k, e in enumerate(one["events"]) if e["kind"] == "period_doubling")
    two = run_doubled(sol, "k", (3.0, 60.0), one, i, out / "two", settings=Settings(ds=0.02, max_points=12))
    return sol, one, i, two, out / "two"


def test_the_doubled_points_are_two_stride_orbits_that_are_not_period_one(doubled):
    from sledmj.engines.analytic import AnalyticEngine

    sol, one, i, two, out = doubled
    assert two["strides"] == 2 and len(two["points"]) == 12, two["reason"]
    eng = AnalyticEngine(dense=False, rtol=1e-12, atol=1e-12)
    misses = []
    for p in two["points"]:
        s = load_solution(out / p["solution"])
        assert s.n_strides == 2 and p["strides"] == 2
        assert s.schedule.durations.sum() == pytest.approx(2 * sol.schedule.durations[0], abs=1e-12)  # the period pinned
        tr = eng.simulate(s.model, s.state0, 2, s.schedule)
        assert np.linalg.norm(np.concatenate([tr.residuals[k, EVENT_ROWS] for k in range(2)])) <= 1e-8
        assert np.linalg.norm(tr.residuals[:, SUMMED_ROWS].sum(axis=0)) <= 1e-8
        # independently: the event-driven run of two strides returns to the start ...
        fwd = eng.simulate(s.model, s.state0, 2)
        assert np.linalg.norm(to_section(fwd.states[-1]) - to_section(s.state0.vector)) <= 1e-8
        np.testing.assert_allclose(fwd.events, s.schedule.as_array(), atol=1e-8)
        # ... and one stride does not
        misses.append(np.linalg.norm(to_section(eng.simulate(s.model, s.state0, 1).states[-1]) - to_section(s.state0.vector)))
    assert misses[0] > 1e-5 and np.all(np.diff(misses) > 0), misses


def test_the_doubled_branch_grows_like_the_square_root_and_meets_the_period_one_branch_at_the_flip(doubled):
    from sledmj.stability import floquet

    sol, one, i, two, out = doubled
    o = two["origin"]
    a, b = (one["points"][k]["value"] for k in one["events"][i]["between"])
    assert a < o["value"] < b
    assert o["multiplier"][0] == pytest.approx(-1.0, abs=1e-8) and o["eigenvector_alignment"] > 0.9999
    lam = np.array([p["value"] for p in two["points"]])
    amp = np.array([p["amplitude"] for p in two["points"]])
    assert np.all(np.diff(lam) > 0) and np.all(np.diff(amp) > 0)
    c = amp**2 / (lam - o["value"])  # lam - lam_PD = amplitude^2 / c near a flip
    assert np.ptp(c[:8]) < 0.02 * c[0], c  # measured: 1.2 % (the corrector leaves lam to ~1e-8)
    slope, intercept = np.polyfit(amp[:8] ** 2, lam[:8], 1)
    assert intercept == pytest.approx(o["value"], abs=1e-8)  # amplitude 0 at the period doubling
    # an independent look at the refined flip: the finite-difference monodromy there has -1
    s = make_system(sol, "k")
    u = np.array(o["u"])
    pd = s.solution_at(np.concatenate([u[:22], u[-2:]]))
    z = floquet(pd.model, pd.state0, method="fd").multipliers
    assert np.min(np.abs(z + 1.0)) < 1e-5


def test_the_doubled_branch_lands_on_a_bound_and_ends_naming_it(doubled, tmp_path, monkeypatch):
    """With a bound of k between the doubled branch's 7th and 8th points, the branch lands on it
    (nothing beyond it evaluated) and ends with the bound's reason, not a solver failure.

    The bound is handed in where ``run_doubled`` takes the model's (``parameter_bounds``, whose own
    bounds tests/test_continuation_bounds.py checks): this gallop's doubled branch spans 2e-4 in k,
    inside the band where the one-stride branch's detector does not yet call a flip, so a model
    bound there would end the one-stride branch before its period doubling is seen."""
    from sledmj.continuation import switch
    from sledmj.continuation.arclength import Bound

    sol, one, i, two, _ = doubled
    lam = [p["value"] for p in two["points"]]
    top = 0.5 * (lam[6] + lam[7])
    reason = f"k reached its upper bound {top:.9g}"
    monkeypatch.setattr(switch, "parameter_bounds", lambda system: (Bound(top / system.param.scale, 1, reason),))
    b = run_doubled(sol, "k", (3.0, 60.0), one, i, tmp_path, settings=Settings(ds=0.02, max_points=12))
    assert b["reason"] == reason
    got = [p["value"] for p in b["points"]]
    assert got[-1] == pytest.approx(top, rel=1e-12) and max(got) <= top * (1 + 1e-14)
    np.testing.assert_allclose(got[:7], lam[:7], rtol=1e-10)  # the same branch up to the bound
    assert b["bounds"]["upper"] == pytest.approx(top, rel=1e-12)
    last = load_solution(tmp_path / b["points"][-1]["solution"])
    assert last.model.params["k"].value == pytest.approx(top, rel=1e-12) and last.n_strides == 2
    # the bound is part of the branch's identity: the unbounded run's document is not reused
    assert b["fingerprint"] != two["fingerprint"]


def test_command_line_switch_writes_the_doubled_branch(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sledmj.continuation", "--solution", str(RESULTS / "ind2-tranr.json"),
                        "--param", "k", "--range", "3", "60", "--max-points", "6", "--switch", "--out", str(tmp_path),
                        "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert [e["kind"] for e in d["events"]].count("period_doubling") == len(d["doubled"]) == 1
    dd = d["doubled"][0]
    assert dd["strides"] == 2 and len(dd["points"]) == 6
    for p in dd["points"]:
        assert p["strides"] == 2 and p["amplitude"] > 0
        assert load_solution(tmp_path / "doubled_0" / p["solution"]).n_strides == 2
    bad = subprocess.run([sys.executable, "-m", "sledmj.continuation", "--solution", str(RESULTS / "ind2-tranr.json"),
                          "--param", "k", "--range", "3", "60", "--switch", "--pin", "speed", "--out", str(tmp_path / "b")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--pin t_stride" in bad.stderr and "Traceback" not in bad.stderr
