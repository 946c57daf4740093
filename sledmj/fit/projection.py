"""The projection of a fit's best point onto ``R = 0`` (Gauss-Newton minimum-norm steps)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sledmj.fit.problem import FitProblem
from sledmj.solvers.steps import held_min_norm_step


@dataclass(frozen=True)
class ProjectionResult:
    x: np.ndarray
    norm_before: float
    norm_after: float
    iterations: int
    evaluations: int
    success: bool
    message: str


def simulates(problem: FitProblem, x: np.ndarray) -> bool:
    """:meth:`FitProblem.simulates` (kept as a function for the fitter's and the projection's use)."""
    return problem.simulates(x)


def rejected(result: ProjectionResult, x: np.ndarray, why: str) -> ProjectionResult:
    """``result`` undone: back at ``x`` (the point projected), ``|R|`` as before, with the reason."""
    return replace(result, x=np.array(x, dtype=float), norm_after=result.norm_before, success=False,
                   message=f"{result.message}; rejected: {why}")


def project(problem: FitProblem, x: np.ndarray, *, tol: float = 1e-6, max_iter: int = 40) -> ProjectionResult:
    """Gauss-Newton minimum-norm steps on the consistency residuals until ``|R| <= tol``.

    All decision variables move (scaled units, bounds kept), each step to the nearest point of
    the linearised solution set. The steps use the problem's independent residual rows
    (:attr:`FitProblem.newton_rows`; success is judged on all of them) and a truncated
    pseudo-inverse: when a step fails, the cutoff on small singular values rises (1e-10 -> 1e-6)
    before the step is damped, since near-dependent rows (energy balance) carry only noise.

    A stall where the linearised step itself cannot reduce ``|R|`` (``|R + J dx|`` above half of
    ``|R|``) is named as the engine's floor: on MuJoCo in the forward mode the feet are on the
    ground at their events by construction, and the event rows that remain are the contact's
    penetration at each liftoff (~1-2e-4 a leg); the steps that lower it move far from the fit
    (R2_w of the MuJoCo transition fits from 0.985-0.994 to below 0 on the way to |R| ~ 2e-4,
    docs/mujoco-model.md), so their cases do not project on MuJoCo.

    A trial point whose strides do not simulate is never taken (its FAILED_ENTRY-filled ``R``
    can have the smaller norm when ``|R|`` is large); from a start that does not simulate
    nothing moves ("the start does not simulate").
    """
    e0 = problem.evaluations
    x = np.array(x, dtype=float)
    rows = problem.newton_rows
    r = problem.consistency(x)
    n0 = float(np.linalg.norm(r))
    norm = n0
    it = 0
    msg = "converged"
    if not simulates(problem, x):
        return ProjectionResult(x, n0, n0, 0, problem.evaluations - e0, False, "the start does not simulate")
    while norm > tol:
        if it >= max_iter:
            msg = f"not converged after {max_iter} steps"
            break
        it += 1
        _, J = problem.jacobian(x, r, consistency_only=True, step=1e-7)
        accepted = False
        predicted = None
        for rcond in (1e-10, 1e-8, 1e-6):
            dx = held_min_norm_step(J[rows], -r[rows], x, problem.lower, problem.upper, rcond)
            if predicted is None:
                predicted = float(np.linalg.norm(r[rows] + J[rows] @ dx))
            lam = 1.0
            while lam > 1e-3:
                xn = np.clip(x + lam * dx, problem.lower, problem.upper)
                rn = problem.consistency(xn)
                nn = float(np.linalg.norm(rn)) if simulates(problem, xn) else np.inf
                if nn < norm:
                    accepted = True
                    break
                lam *= 0.5
            if accepted:
                break
        if not accepted:
            msg = f"stalled at |R| = {norm:.2e}"
            if predicted is not None and predicted > 0.5 * float(np.linalg.norm(r[rows])):
                msg += f" (the linearised step reaches only {predicted:.2e}: the engine's floor)"
            break
        x, r, norm = xn, rn, nn
    return ProjectionResult(x, n0, norm, it, problem.evaluations - e0, norm <= tol, msg)
