"""The fitter's exact Jacobian (FitProblem.jacobian) against differences of its own residual vector.

Every term (timing, tension on the template's grids, duration, consistency; admissibility and
order where weighted), over one stride and over two (where the tension's derivative must hold
each stride's own clock), with a tied parameter, columns scaled and clipped as the fitter's.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.cases import RESULTS_DIR, case_ties, load_case
from sledmj.fit.pipeline import build_target
from sledmj.fit.problem import FitProblem
from sledmj.io.solution import load_solution


def _problem(name: str, *, tie: bool = False, derivatives: str = "exact") -> FitProblem:
    case = load_case(name)
    sol = load_solution(RESULTS_DIR / f"{name}.json")
    ties = dict(case_ties(case))
    if tie:  # a Delta k hop's tie: k_swing_BL_0 = k_pre_BL + 2 (held, moved by k_pre_BL)
        params = sol.model.params.set("k_swing_BL_0", vary=False, value=sol.model.params.value("k_pre_BL") + 2.0)
        sol = type(sol)(sol.model.with_params(params), sol.state0, sol.n_strides, sol.schedule, name=sol.name)
        ties["k_swing_BL_0"] = ("k_pre_BL", 2.0)
    return FitProblem.from_solution(sol, build_target(case), replace(case.weights, residual=1e4), kind=case.kind,
                                    engine=AnalyticEngine(dense=True, rtol=1e-12, atol=1e-12),
                                    free_state=case.free_state, ties=ties, derivatives=derivatives)


def _differences(problem: FitProblem, x: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """Central differences (one-sided, inwards, at a bound)."""
    cols = []
    for j in range(x.size):
        lo, hi = x[j] - h >= problem.lower[j], x[j] + h <= problem.upper[j]
        xp, xm = x.copy(), x.copy()
        xp[j] += h if hi else 0.0
        xm[j] -= h if lo else 0.0
        cols.append((problem.residuals(xp) - problem.residuals(xm)) / (xp[j] - xm[j]))
    return np.array(cols).T


@pytest.mark.parametrize("name,tie", [("ind1-rotl", False), ("ind1-tranr-rotl", True)])
def test_exact_jacobian_matches_differences_term_by_term(name, tie):
    p = _problem(name, tie=tie)
    assert p.has_exact_jacobian
    x = p.x0()
    r, J = p.jacobian(x)
    np.testing.assert_allclose(r, p.residuals(x), rtol=0, atol=1e-12)
    Jf = _differences(p, x)
    L = p.layout
    for term in ("timing", "force", "duration", "order", "consistency", "admissibility"):
        sl = getattr(L, term)
        if sl.stop == sl.start:
            continue
        scale = max(np.abs(Jf[sl]).max(), 1e-12)
        err = np.abs(J[sl] - Jf[sl]).max() / scale
        assert err < 2e-4, f"{term}: relative error {err:.1e}"
    if tie:
        assert "k_swing_BL_0" not in p.names and "k_pre_BL" in p.names


def test_finite_difference_path_and_non_prescribed_problems_difference():
    p = _problem("ind1-tranr", derivatives="fd")
    assert not p.has_exact_jacobian
    x = p.x0()
    e0 = p.evaluations
    _, J = p.jacobian(x)
    assert p.evaluations - e0 == x.size + 1  # one simulation per column and the base point
    q = _problem("ind1-tranr")
    _, Jq = q.jacobian(x)
    assert q.jacobian_evaluations == 1
    big = np.abs(Jq).max()
    assert np.abs(J - Jq).max() < 1e-3 * big  # forward differences at 1e-6 agree to their accuracy


def test_the_second_strides_first_tension_sample_moves_with_the_first_strides_time():
    """The tension sample at the second stride's start (u = 0) is the engine's left limit, in the
    first stride at a fixed time: its time moves with T_0, which the Jacobian missed (0 exact
    against -0.0065 by differences where the tugline is taut at the stride boundary: the refit of
    ind1-tranr-rotl, kept in tests/data; the committed transitions were slack there)."""
    case = load_case("ind1-tranr-rotl")
    sol = load_solution(Path(__file__).resolve().parent / "data" / "ind1-tranr-rotl-boundary.json")
    p = FitProblem.from_solution(sol, build_target(case), replace(case.weights, residual=1e4), kind=case.kind,
                                 engine=AnalyticEngine(dense=True, rtol=1e-12, atol=1e-12),
                                 free_state=case.free_state, ties=dict(case_ties(case)))
    x = p.x0()
    _, J = p.jacobian(x)
    j = p.names.index("event.0.t_stride")
    row = p.layout.force.start + len(p.terms.grids[0])  # stride 1, u = 0
    assert p.terms.grids[1][0] == 0.0
    xp, xm = x.copy(), x.copy()
    xp[j] += 1e-6
    xm[j] -= 1e-6
    fd = (p.residuals(xp)[row] - p.residuals(xm)[row]) / 2e-6
    assert abs(fd) > 1e-3  # the tugline is taut there: the term is not zero
    assert J[row, j] == pytest.approx(fd, rel=1e-5)
