"""Equality-constrained Gauss-Newton (SQP) on a manifold: the point of ``fun(x) = 0`` nearest a target.

Solves ``min 0.5 |obj(x)|^2  s.t.  fun(x) = 0,  ineq(x) >= 0,  lo <= x <= hi`` for a residual
``obj`` (the distance to a target, e.g. a template's timing) and constraints ``fun`` (e.g.
periodicity), both with exact Jacobians. Each iteration solves the KKT system of the
Gauss-Newton model

    [[A^T A + lam D, J^T], [J, 0]] [s; nu] = [-A^T t; -r]

(``t = obj(x)``, ``A`` its Jacobian, ``r = fun(x)``, ``J`` its Jacobian, ``lam D`` a uniform
damping, ``D = max diag(A^T A) I``, adapted as in Levenberg-Marquardt), puts variables that
would cross a bound on it and re-solves (active set, as :func:`sledmj.solvers.steps._bounded_step`),
adds the linearised inequalities the step would violate as equalities and re-solves, then
brings the trial point back onto ``fun = 0`` by minimum-norm Newton steps (every iterate is
feasible) and accepts it when the Lagrangian ``0.5 |obj|^2 + nu^T fun`` fell by a fraction of
the model's prediction.
The derivation and the measurements are in docs/performance.md, section "Periodic solve".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from sledmj.solvers.steps import _active_set, newton_min_norm

Fn = Callable[[np.ndarray], np.ndarray]
#: ``ineq(x) -> (c, C)``: values that must stay >= 0 and their Jacobian
Ineq = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass
class SqpResult:
    """Outcome of :func:`nearest_on_manifold`.

    Attributes:
        x: final point (within the bounds, on ``fun = 0`` to ``tol`` unless the start could not
            be brought there).
        fun: the constraint residual ``fun(x)``; obj: ``obj(x)``.
        nu: the multipliers of ``fun`` from the last KKT solve.
        stationarity: ``|A^T t + J^T nu + C_W^T nu_W|_inf`` (``W``: the inequalities held active)
            over the variables not held on a bound, at ``x`` with its own Jacobians.
        nfev: evaluations of ``fun``; njev: Jacobians of ``fun``; iterations: KKT solves.
        success: ``|fun| <= tol`` and ``stationarity <= gtol`` or a step below ``xtol``.
        message: why it stopped.
    """

    x: np.ndarray
    fun: np.ndarray
    obj: np.ndarray
    nu: np.ndarray
    stationarity: float
    nfev: int
    njev: int
    iterations: int
    success: bool
    message: str


def kkt_step(H: np.ndarray, g: np.ndarray, J: np.ndarray, r: np.ndarray, x: np.ndarray, lo: np.ndarray,
             hi: np.ndarray, C: np.ndarray | None = None, c: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The step ``s`` of ``min 0.5 s^T H s + g^T s  s.t.  J s = -r,  C s >= -c`` within
    ``lo <= x + s <= hi``.

    Variables that would cross a bound are put on it and held; inequalities the step would
    violate are added as equalities (``C_k s = -c_k``) and the step re-solved (a primal active
    set: exact when the sets settle). A singular KKT matrix is solved in the least-squares
    sense. Returns ``s``, the multipliers ``nu`` of ``J``, the mask of the variables left free,
    ``C_W^T nu_W`` (the active inequalities' part of the Lagrangian's gradient) and the mask
    ``W`` of the inequalities held active.
    """
    m = J.shape[0]
    n_c = 0 if C is None else C.shape[0]
    active = np.zeros(n_c, dtype=bool)
    out: dict = {}
    for _ in range(n_c + 1):
        Jw = J if not active.any() else np.vstack([J, C[active]])  # type: ignore[index]
        rw = r if not active.any() else np.concatenate([r, c[active]])  # type: ignore[index]
        mw = Jw.shape[0]

        def solve(free: np.ndarray, step: np.ndarray, Jw=Jw, rw=rw, mw=mw) -> np.ndarray:
            nf = int(free.sum())
            K = np.zeros((nf + mw, nf + mw))
            K[:nf, :nf] = H[np.ix_(free, free)]
            K[:nf, nf:] = Jw[:, free].T
            K[nf:, :nf] = Jw[:, free]
            rhs = np.concatenate([-g[free] - H[np.ix_(free, ~free)] @ step[~free], -rw - Jw[:, ~free] @ step[~free]])
            try:
                sol = np.linalg.solve(K, rhs)
                if not np.all(np.isfinite(sol)):
                    raise np.linalg.LinAlgError
            except np.linalg.LinAlgError:
                sol = np.linalg.lstsq(K, rhs, rcond=1e-13)[0]
            out["nu"], out["free"] = sol[nf:], free.copy()
            return sol[:nf]

        start = ((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0))
        step = _active_set(solve, x, lo, hi, start)
        if "nu" not in out:  # every variable held from the start
            out["nu"], out["free"] = np.zeros(mw), np.zeros(x.size, dtype=bool)
        if not n_c:
            break
        violated = (C @ step + c < -1e-12) & ~active  # type: ignore[operator]
        if not violated.any():
            break
        active |= violated
    nu_all = out["nu"]
    extra = np.zeros(x.size) if not active.any() else C[active].T @ nu_all[m:]  # type: ignore[index]
    return step, nu_all[:m], out["free"], extra, active


def nearest_on_manifold(
    fun: Fn,
    jac: Fn,
    obj: Fn,
    obj_jac: Fn,
    x0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    ineq: Ineq | None = None,
    tol: float = 3e-10,
    gtol: float = 1e-8,
    xtol: float = 1e-7,
    max_iter: int = 30,
    lam0: float = 1e-3,
    restore_iter: int = 6,
    f0: np.ndarray | None = None,
    trace: list | None = None,
) -> SqpResult:
    """``min 0.5 |obj(x)|^2  s.t.  fun(x) = 0,  ineq(x) >= 0`` within ``[lo, hi]`` (module doc).

    ``fun``, ``obj``: residuals; ``jac``, ``obj_jac``: their exact Jacobians; ``ineq``: optional
    inequalities with their Jacobian. ``x0`` is brought onto ``fun = 0`` first when it is not
    there (``f0 = fun(x0)`` when already known). Each trial point is brought back to ``|fun| <=
    tol`` (the inequalities the step held active kept at 0) by minimum-norm Newton steps (at
    most ``restore_iter``) and accepted when it keeps ``ineq >= 0`` (no lower than at ``x``
    where ``x`` violates one) and the Lagrangian ``0.5 |obj|^2 + nu^T fun`` fell by at least
    ``1e-4`` of the Gauss-Newton model's prediction; ``lam`` (from ``lam0``, relative to the largest diagonal entry of ``A^T A``)
    follows the ratio of actual to predicted decrease, times 4 after a rejection. Stops when
    the stationarity (:class:`SqpResult`) is below ``gtol``, or the KKT step below ``xtol (1 +
    |x|)`` (Gauss-Newton converges linearly where the constraints' curvature, weighted by
    ``nu``, is not small against ``A^T A``: near the end the decreases are below what points
    within ``tol`` of ``fun = 0`` tell apart). ``trace`` receives one ``(|fun|,
    |obj|, stationarity, lam, accepted)`` per iteration.
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    count = {"f": 0, "j": 0}

    def F(z: np.ndarray) -> np.ndarray:
        count["f"] += 1
        return np.asarray(fun(z), dtype=float)

    def Jf(z: np.ndarray) -> np.ndarray:
        count["j"] += 1
        return np.asarray(jac(z), dtype=float)

    def restore(z: np.ndarray, rz: np.ndarray, held=None) -> tuple[np.ndarray, np.ndarray, bool]:
        if held is None or not held.any():
            nw = newton_min_norm(F, z, lo, hi, tol=tol, f0=rz, max_iter=restore_iter, jac=Jf)
            return nw.x, nw.fun, nw.success
        # the inequalities the step held active stay active: back onto fun = 0 and c_W = 0 together
        m = rz.size
        nw = newton_min_norm(lambda w: np.concatenate([F(w), ineq(w)[0][held]]), z, lo, hi, tol=tol,  # type: ignore[misc]
                             max_iter=restore_iter, jac=lambda w: np.vstack([Jf(w), ineq(w)[1][held]]))  # type: ignore[misc]
        return nw.x, nw.fun[:m], nw.success

    def feasible_ineq(z: np.ndarray, c_now: np.ndarray | None) -> bool:
        # no inequality below 0, or below where it already was (a start that violates one)
        return ineq is None or bool(np.all(ineq(z)[0] >= np.minimum(0.0, c_now)))  # type: ignore[arg-type]

    x = np.clip(np.asarray(x0, dtype=float), lo, hi)
    r = F(x) if f0 is None else np.asarray(f0, dtype=float)
    if np.linalg.norm(r) > tol:
        x, r, _ = restore(x, r)
    t = np.asarray(obj(x), dtype=float)
    J, A = Jf(x), np.asarray(obj_jac(x), dtype=float)
    lam = lam0
    nu = np.zeros(r.size)
    stat = np.inf
    message, success = "iteration limit", False
    it = 0
    for it in range(1, max_iter + 1):
        AtA = A.T @ A
        g = A.T @ t
        scale = max(float(np.max(np.diag(AtA))), 1e-300)
        C = c = None
        if ineq is not None:
            c, C = ineq(x)
        step, nu, free, extra, held = kkt_step(AtA + lam * scale * np.eye(x.size), g, J, r, x, lo, hi, C, c)
        grad_l = g + J.T @ nu + extra  # the Lagrangian's gradient at x (its own multipliers as s -> 0)
        judged = free | ~((x <= lo) | (x >= hi))  # held because on a bound, not because the step crossed one
        stat = float(np.max(np.abs(grad_l[judged]))) if judged.any() else 0.0
        if stat <= gtol and np.linalg.norm(r) <= tol:
            message, success = "converged (feasible, stationary)", True
            break
        xs = np.clip(x + step, lo, hi)
        s = xs - x
        if np.linalg.norm(s) <= xtol * (1.0 + np.linalg.norm(x)) and np.linalg.norm(r) <= tol:
            # decreases below what points within tol of fun = 0 can tell apart (O(|nu| tol))
            message, success = "converged (feasible, step below xtol)", True
            break
        lin = t + A @ s
        pred = 0.5 * float(t @ t - lin @ lin)
        rt = F(xs)
        ok = bool(np.all(np.isfinite(rt)))
        if ok:
            xn, rn_, ok = restore(xs, rt, held)
        if ok:
            tn = np.asarray(obj(xn), dtype=float)
            # the Lagrangian's decrease: the restorations' residuals (<= tol) then do not count
            actual = 0.5 * float(t @ t - tn @ tn) + float(nu @ (r - rn_))
            ok = pred > 0 and actual >= 1e-4 * pred and feasible_ineq(xn, c)
        if trace is not None:
            trace.append((float(np.linalg.norm(r)), float(np.linalg.norm(t)), stat, lam, ok))
        if not ok:
            lam *= 4.0
            if lam > 1e6:
                message = "stalled (damping above 1e6)"
                break
            continue
        ratio = actual / pred
        lam = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * ratio - 1.0) ** 3), 1e-12)
        x, r, t = xn, rn_, tn
        J, A = Jf(x), np.asarray(obj_jac(x), dtype=float)
    return SqpResult(x=x, fun=r, obj=t, nu=nu, stationarity=stat, nfev=count["f"], njev=count["j"], iterations=it,
                     success=success, message=message)
