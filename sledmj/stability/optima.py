"""The fit problem of a committed single-stride gallop, and a sample of its near-equal optima.

:func:`case_problem` rebuilds the :class:`sledmj.fit.FitProblem` a committed result was fitted
with (its case's target, weights, free state and ties; the last penalty weight the result
records), through the fit package's public API only.

:func:`sample_optima` samples the optima near a fit the way the fitter's own restarts do, only
further out: each sample starts from the fit perturbed in the coordinates whitened by the
Gauss-Newton metric ``J^T J`` there (Gaussian, ``sigma`` per unit: the cost rises by about
``sigma^2`` per unit; generator seeded with ``(seed, sample)``), runs the fitter's Levenberg-
Marquardt stage at the result's penalty weight with no restarts, projects onto ``R = 0`` and
takes the exact Floquet verdict of the periodic orbit reached. The spread of the spectral radius
over the samples within ``0.005`` of the best ``R2_w`` is the "fits' choice" among near-equal
optima (``docs/stability.md`` section 5).

:func:`sample_cold_starts` samples further away: the whole fit of the case from its cold start
(:func:`sledmj.fit.fit_case`, nothing written), once per seed of the fitter's restarts.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from sledmj.fit import FitCase, FitProblem, Fitter, load_case
from sledmj.io.solution import Solution, load_solution
from sledmj.stability.margin import assess

#: Samples within this much of the best R2_w count as near-equal optima.
NEAR_EQUAL = 0.005


def case_problem(solution: Solution, case: FitCase) -> FitProblem:
    """The gait fit of ``case`` whose decision space starts at ``solution``."""
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.fit.cases import case_ties
    from sledmj.fit.pipeline import build_target

    if case.kind != "gait" or case.n_strides != 1:
        raise ValueError(f"{case.name}: a stability margin needs a single-stride gait case, not a {case.kind}")
    wr = float(solution.meta.get("weights", {}).get("residual", case.optimizer.penalties[-1]))
    return FitProblem.from_solution(solution, build_target(case), replace(case.weights, residual=wr), kind="gait",
                                    engine=AnalyticEngine(dense=True), free_state=case.free_state,
                                    ties=case_ties(case))


def load_case_and_problem(path: str | Path, case_name: str | None = None,
                          cases_dir: str | Path | None = None) -> tuple[FitCase, Solution, FitProblem]:
    """The case (``case_name``, else the solution's ``meta["case"]``), the solution and its problem."""
    sol = load_solution(path)
    name = case_name or sol.meta.get("case")
    if not name:
        raise ValueError(f"{path}: the solution names no fit case (meta 'case'); give --case")
    case = load_case(name, cases_dir) if cases_dir is not None else load_case(name)
    return case, sol, case_problem(sol, case)


def whitening(problem: FitProblem, x: np.ndarray, floor: float = 1e-3) -> np.ndarray:
    """``S`` with ``x = x0 + S z`` whitening the Gauss-Newton metric at ``x`` (as the fitter's restarts)."""
    _, J = problem.jacobian(x)
    _, sv, vt = np.linalg.svd(J, full_matrices=False)
    fl = max(floor * (sv[0] if sv.size else 1.0), 1e-8)
    return vt.T / np.sqrt(sv**2 + fl**2)


def sample_optima(problem: FitProblem, case: FitCase, x0: np.ndarray, *, samples: int = 12,
                  sigmas: Sequence[float] = (0.3, 1.0, 3.0, 10.0), seed: int = 0,
                  note: Callable[[str], None] | None = None) -> list[dict]:
    """``samples`` refits from perturbed starts (see the module docstring), each a record with the
    sample's ``sigma``, its scores, floors met, spectral radius and its forward check."""
    x0 = np.asarray(x0, dtype=float)
    S = whitening(problem, x0)
    wr = problem.weights.residual
    settings = replace(case.optimizer, penalties=(wr,), restarts=0, max_time=None, seed=seed,
                       max_evaluations=max(case.optimizer.max_run_evaluations, 4000))
    out = []
    for k in range(samples):
        sigma = float(sigmas[k % len(sigmas)])
        rng = np.random.default_rng([seed, k])
        start = np.clip(x0 + S @ (rng.normal(size=S.shape[1]) * sigma), problem.lower, problem.upper)
        t0, e0 = time.process_time(), problem.evaluations
        fit = Fitter(problem, settings, progress=False).run(start, resume=False)
        pt = assess(problem, fit.x, target=float("inf"), weight=0.0, floors=case.check)
        rec = {"sample": k, "sigma": sigma, "seed": seed, **pt.to_json_dict(),
               "evaluations": problem.evaluations - e0, "cpu_seconds": time.process_time() - t0}
        for key in ("target", "weight", "reached", "monodromies", "lm", "projection"):
            rec.pop(key, None)
        rec["projection"] = None if fit.projection is None else fit.projection.message
        out.append(rec)
        if note is not None:
            note(f"sample {k} (sigma {sigma:g}): rho {pt.spectral_radius:.4f}, R2_w {pt.scores['R2_w']:.4f}, "
                 f"|R| {pt.scores['residual_norm']:.1e} ({rec['cpu_seconds']:.1f} s CPU)")
    return out


def spread(records: Sequence[dict], *, near: float = NEAR_EQUAL) -> dict:
    """Spectral radii of the periodic records (|R| <= 1e-6) within ``near`` of the best R2_w."""
    ok = [r for r in records if r["scores"].get("residual_norm", 1.0) <= 1e-6 and np.isfinite(r["spectral_radius"])
          and np.isfinite(r["scores"].get("R2_w", np.nan))]
    if not ok:
        return {"periodic": 0, "near_equal": 0}
    best = max(r["scores"]["R2_w"] for r in ok)
    near_eq = [r for r in ok if r["scores"]["R2_w"] >= best - near]
    rhos = [r["spectral_radius"] for r in near_eq]
    return {"periodic": len(ok), "best_R2_w": best, "near": near, "near_equal": len(near_eq),
            "rho_min": min(rhos), "rho_max": max(rhos), "rho_all": sorted(rhos),
            "any_stable": any(r["stable"] for r in near_eq),
            "forward_checks_agree": all(bool(r["forward"].get("agrees")) for r in near_eq)}


def sample_cold_starts(case: FitCase, seeds: Sequence[int], *, note: Callable[[str], None] | None = None) -> list[dict]:
    """The case fitted from its cold start once per seed (:func:`sledmj.fit.fit_case`, nothing
    written, no cross-engine check), each a record as :func:`sample_optima`'s."""
    from sledmj.fit import fit_case

    out = []
    for seed in seeds:
        t0 = time.process_time()
        res = fit_case(case, write=False, progress=False, seed=int(seed), cross_check=False, note=lambda _t: None)
        problem = case_problem(res.solution, case)
        pt = assess(problem, problem.x0(), target=float("inf"), weight=0.0, floors=case.check)
        rec = {"sample": f"cold start, seed {seed}", "sigma": None, "seed": int(seed), **pt.to_json_dict(),
               "evaluations": int(res.row.get("evaluations", 0)), "cpu_seconds": time.process_time() - t0,
               "stop": res.stop}
        for key in ("target", "weight", "reached", "monodromies", "lm", "projection"):
            rec.pop(key, None)
        out.append(rec)
        if note is not None:
            note(f"cold start (seed {seed}): rho {pt.spectral_radius:.4f}, R2_w {pt.scores['R2_w']:.4f}, "
                 f"|R| {pt.scores['residual_norm']:.1e} ({rec['cpu_seconds']:.1f} s CPU)")
    return out


def record_solution(doc: dict, record: dict) -> tuple[FitCase, Solution, FitProblem]:
    """The case, the solution and the fit problem of one point of a margin record (``doc``: the
    JSON of ``python -m sledmj.stability margin``; ``record``: its ``start``, a target's run or a
    perturbed sample, which carry the scaled decision vector ``x``). Cold-start samples carry
    their own problem's vector and are refused."""
    if not isinstance(record.get("x"), list) or str(record.get("sample", "")).startswith("cold start"):
        raise ValueError("this record carries no decision vector of the committed fit's problem")
    path = Path(doc["solution"])
    if not path.is_absolute() and not path.is_file():
        path = Path(__file__).resolve().parents[2] / path
    case, _, problem = load_case_and_problem(path, doc["case"])
    if list(problem.names) != list(doc.get("decision_names", problem.names)):
        raise ValueError(f"{path}: the fit problem's decision vector is not the record's")
    return case, problem.to_solution(np.asarray(record["x"], dtype=float), name=doc["case"]), problem
