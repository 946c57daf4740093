"""Small fitting problems shared by the fit tests (no periodic solve, no shared files)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from sledmj.fit.cases import load_case
from sledmj.fit.cost import CostWeights, FitProblem
from sledmj.fit.pipeline import build_target
from sledmj.model import Model
from sledmj.model.decision import DEFAULT_FREE_STATE
from sledmj.solvers.periodic import initial_guess
from sledmj.io.solution import Solution

#: A handful of variables: enough to fit something, few enough for sub-second local runs.
QUICK_FREE = ("k_t", "l_t", "M_L", "H_L", "mu", "k")


@lru_cache(maxsize=None)
def _start():
    case = load_case("ind1-rotl")
    target = build_target(case)
    model = Model.default(1)
    state, schedule = initial_guess(model, target.timing[0], float(target.durations[0]),
                                    force_mean=float(np.mean(target.force[0])))
    return case, target, Solution(model, state, 1, schedule, name="quick")


def quick_problem(free=QUICK_FREE, free_state=DEFAULT_FREE_STATE, free_events=False) -> FitProblem:
    case, target, sol = _start()
    p = sol.model.params.with_vary(list(sol.model.params), False).with_vary(free, True)
    start = Solution(Model(p), sol.state0, 1, sol.schedule, name="quick")
    problem = FitProblem.from_solution(start, target, CostWeights(residual=1e2), kind="gait", free_state=free_state)
    if not free_events:
        space = problem.space.with_vary([n for n in problem.space if n.startswith("event.")], False)
        problem = FitProblem(space, problem.model, target, problem.weights, kind="gait")
    return problem
