"""Small nonlinear solvers for expensive residuals: Levenberg-Marquardt and Newton with Broyden updates.

A periodic-orbit residual costs one stride simulation (~0.5 ms) and a finite-difference
Jacobian one simulation per unknown (~36), so the Jacobian dominates the cost of every
iteration of a textbook solver (``scipy.optimize.least_squares`` rebuilds it each iteration).
These solvers rebuild it only when a step fails, and between rebuilds keep it current with
Broyden's rank-one update from every step taken (accepted or not): the secant information of
the step is free. This is the strategy of MINPACK's ``hybrd``, here in a bounded
least-squares (Levenberg-Marquardt) and an underdetermined (minimum-norm Gauss-Newton) form.

The residual is split in two: ``fun(x)``, expensive, whose Jacobian is approximated, and an
optional ``extra(x)``, cheap (no simulation), whose Jacobian is re-differenced at each iterate.

Where the exact Jacobian of ``fun`` is available (``jac(x)``, e.g. from the analytic engine's
stride sensitivities, :mod:`sledmj.solvers.chain`), both solvers take it fresh at every accepted
iterate instead: no finite differences and no secant updates (``jac=None`` keeps the
finite-difference/Broyden path).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

Residual = Callable[[np.ndarray], np.ndarray]


@dataclass
class SolverResult:
    """Outcome of :func:`levenberg_marquardt` and :func:`newton_min_norm`.

    Attributes:
        x: final point (within the bounds).
        fun: ``fun(x)`` (the expensive residual only).
        jac: the Jacobian estimate of ``fun`` at ``x`` (finite differences, Broyden-updated).
        cost: ``0.5 |fun(x)|^2 + 0.5 |extra(x)|^2`` (LM) or ``|fun(x)|`` (Newton).
        nfev: evaluations of ``fun``, finite differences included.
        njev: finite-difference Jacobians built.
        success: the stopping tolerance was met (not the iteration limit or a stall).
        message: why it stopped.
    """

    x: np.ndarray
    fun: np.ndarray
    jac: np.ndarray
    cost: float
    nfev: int
    njev: int
    success: bool
    message: str


class _Counted:
    """``fun`` with an evaluation counter and forward-difference Jacobians that stay inside bounds."""

    def __init__(self, fun: Residual, lo: np.ndarray, hi: np.ndarray, rel_step: float, inside: bool = True,
                 jac: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.fun, self.lo, self.hi, self.rel_step, self.inside = fun, lo, hi, rel_step, inside
        self.exact = jac
        self.nfev = 0
        self.njev = 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        self.nfev += 1
        return np.asarray(self.fun(x), dtype=float)

    def jacobian(self, x: np.ndarray, f: np.ndarray) -> np.ndarray:
        self.njev += 1
        if self.exact is not None:
            return np.asarray(self.exact(x), dtype=float)
        return fd_jacobian(self, x, f, self.lo, self.hi, self.rel_step, self.inside)


def fd_jacobian(fun: Residual, x: np.ndarray, f: np.ndarray, lo: np.ndarray, hi: np.ndarray, rel_step: float,
                inside: bool = True) -> np.ndarray:
    """Forward differences of ``fun`` at ``x`` (``f = fun(x)``), stepping backwards at an upper
    bound (``inside=False``: always forwards)."""
    J = np.empty((f.size, x.size))
    for j in range(x.size):
        h = rel_step * max(1.0, abs(x[j]))
        if inside and x[j] + h > hi[j]:
            h = -h
        xp = x.copy()
        xp[j] += h
        J[:, j] = (np.asarray(fun(xp), dtype=float) - f) / h
    return J


def _broyden(J: np.ndarray, dx: np.ndarray, df: np.ndarray) -> None:
    """Broyden's ("good") rank-one secant update of ``J`` in place: afterwards ``J dx = df``."""
    nn = float(dx @ dx)
    if nn > 0.0:
        J += np.outer(df - J @ dx, dx) / nn


def _active_set(solve, x: np.ndarray, lo: np.ndarray, hi: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """A step that respects ``lo <= x + s <= hi``: variables that would cross a bound are put on it.

    ``solve(free, step)`` returns the step of the ``free`` variables given the fixed ones' steps
    (the entries of ``step`` off ``free``). A few passes of a primal
    active-set method, exact when the set settles, so the step keeps its quality instead of
    being clipped.
    """
    step = np.zeros_like(x)
    for _ in range(4):
        free = ~fixed
        if not np.any(free):
            break
        step[free] = solve(free, step)
        below, above = x + step < lo, x + step > hi
        crossing = (below | above) & free
        if not np.any(crossing):
            break
        step[below & free] = (lo - x)[below & free]
        step[above & free] = (hi - x)[above & free]
        fixed = fixed | crossing
    return step


def _bounded_step(M: np.ndarray, g: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Minimiser of ``0.5 s^T M s + g^T s`` over ``lo <= x + s <= hi``; variables at a bound that
    the gradient pushes outwards are held from the start."""
    def solve(free: np.ndarray, step: np.ndarray) -> np.ndarray:
        if free.all():  # nothing held (the usual case): the same numbers without the submatrix copies
            return np.linalg.solve(M, -g)
        return np.linalg.solve(M[np.ix_(free, free)], -g[free] - M[np.ix_(free, ~free)] @ step[~free])

    return _active_set(solve, x, lo, hi, ((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0)))


def _bounded_min_norm_step(J: np.ndarray, f: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Minimum-norm ``s`` with ``J s = -f`` (least squares if none) and ``lo <= x + s <= hi``."""
    def solve(free: np.ndarray, step: np.ndarray) -> np.ndarray:
        return np.linalg.lstsq(J[:, free], -f - J[:, ~free] @ step[~free], rcond=1e-12)[0]

    return _active_set(solve, x, lo, hi, np.zeros(x.size, dtype=bool))


def held_min_norm_step(J: np.ndarray, rhs: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                       rcond: float) -> np.ndarray:
    """Minimum-norm solution of ``J dx = rhs`` with the variables that would cross a bound held.

    Unlike :func:`_bounded_min_norm_step` (which puts a crossing variable on its bound), a
    variable whose step would leave ``[lo, hi]`` is frozen at ``x`` (step 0) and the rest
    re-solved, until no free variable crosses; ``rcond`` truncates small singular values (the
    fitter's projection onto ``R = 0`` raises it when a step fails).
    """
    free = np.ones(x.size, dtype=bool)
    dx = np.zeros(x.size)
    for _ in range(x.size):
        dx[:] = 0.0
        dx[free] = np.linalg.lstsq(J[:, free], rhs, rcond=rcond)[0]
        out = free & (((x + dx) < lo) | ((x + dx) > hi))
        if not out.any():
            break
        free &= ~out
    return dx


def levenberg_marquardt(
    fun: Residual,
    x0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    extra: Residual | None = None,
    jac0: np.ndarray | None = None,
    f0: np.ndarray | None = None,
    max_iter: int = 60,
    max_jac: int = 8,
    ftol: float = 1e-10,
    xtol: float = 1e-10,
    rel_step: float = 1e-7,
    lam0: float = 1e-3,
    f_target: float | None = None,
    marquardt: bool = True,
    jac: Callable[[np.ndarray], np.ndarray] | None = None,
    refresh: bool = True,
    extra_jac: Callable[[np.ndarray], np.ndarray] | None = None,
) -> SolverResult:
    """Minimise ``0.5 |fun(x)|^2 + 0.5 |extra(x)|^2`` for ``lo <= x <= hi``.

    Levenberg-Marquardt with Marquardt's diagonal scaling and projected (clipped) steps; the
    Jacobian of ``fun`` is differenced at the start (unless ``jac0`` is given, with ``f0 =
    fun(x0)``) and rebuilt only when a step is rejected with a Jacobian that has been
    Broyden-updated since its last rebuild, at most ``max_jac`` times. Variables at a bound
    that the gradient pushes outwards are held for the step (active set). Stops when a step
    changes the cost by less than ``ftol`` relatively, or ``x`` by less than ``xtol``, or (if
    given) when ``|fun(x)| <= f_target``. ``lam0`` is the initial damping, relative to the
    diagonal of ``J^T J`` (Marquardt's scaling, ``marquardt=True``) or to its largest entry
    (``marquardt=False``: every variable damped alike, so that on an underdetermined system small
    damping moves to the nearest zero in the plain norm of ``x``, as a minimum-norm Newton step).
    ``jac``: the exact Jacobian of ``fun``, taken at every accepted iterate (``max_jac`` then
    does not limit it; nothing is differenced or secant-updated); with ``refresh=False`` it only
    replaces the finite-difference rebuilds (Broyden updates in between, ``max_jac`` rebuilds).
    ``extra_jac``: the Jacobian of ``extra`` (else re-differenced at each iterate).
    """
    x0 = np.asarray(x0, dtype=float)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    x = np.clip(x0, lo, hi)
    F = _Counted(fun, lo, hi, rel_step, jac=jac)
    exact = jac is not None and refresh
    cheap = extra if extra is not None else (lambda _x: np.zeros(0))
    f = F(x) if f0 is None or jac0 is None else np.asarray(f0, dtype=float)
    e = np.asarray(cheap(x), dtype=float)
    J = F.jacobian(x, f) if jac0 is None else np.array(jac0, dtype=float)
    fresh = jac0 is None
    cost = 0.5 * float(f @ f + e @ e)
    lam = None
    message, success = "iteration limit", False
    for _ in range(max_iter):
        if J is None:
            J, fresh = F.jacobian(x, f), True
        if not e.size:
            Je = np.zeros((0, x.size))
        else:
            Je = np.asarray(extra_jac(x), dtype=float) if extra_jac is not None else fd_jacobian(cheap, x, e, lo, hi, rel_step)
        A = np.vstack([J, Je])
        r = np.concatenate([f, e])
        H = A.T @ A
        g = A.T @ r
        if marquardt:
            d = np.maximum(np.diag(H), 1e-12 * max(1.0, float(np.max(np.diag(H)))))
        else:
            d = np.full(x.size, max(float(np.max(np.diag(H))), 1e-300))
        if lam is None:
            lam = lam0
        step = _bounded_step(H + lam * np.diag(d), g, x, lo, hi)
        xn = np.clip(x + step, lo, hi)
        dx = xn - x
        predicted = cost - 0.5 * float(np.sum((r + A @ dx) ** 2))
        if not np.any(dx) or predicted <= 1e-15 * cost:
            message, success = "no further decrease predicted (stationary within the bounds)", True
            break
        fn = F(xn)
        en = np.asarray(cheap(xn), dtype=float)
        cost_n = 0.5 * float(fn @ fn + en @ en)
        actual = cost - cost_n
        rho = actual / predicted if predicted > 0 else -1.0
        if not exact:
            _broyden(J, dx, fn - f)  # the step's secant information, taken or not
        if rho > 1e-4 and np.isfinite(cost_n):
            x, f, e = xn, fn, en
            fresh = False
            if exact:
                J = None  # taken at the top of the next iteration (not at all if this one ends the run)
            small_x = np.linalg.norm(dx) <= xtol * (xtol + np.linalg.norm(x))
            small_f = actual <= ftol * cost
            cost = cost_n
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            if f_target is not None and np.linalg.norm(f) <= f_target:
                message, success = "residual below target", True
                break
            if small_x or small_f:
                message, success = ("step below xtol" if small_x else "cost change below ftol"), True
                break
            continue
        if not fresh and (exact or F.njev < max_jac):
            J = F.jacobian(x, f)
            fresh = True
            continue
        lam *= 4.0
        if lam > 1e10:
            message = "stalled (damping above 1e10)"
            break
    return SolverResult(x=x, fun=f, jac=J, cost=cost, nfev=F.nfev, njev=F.njev, success=success,  # type: ignore[arg-type]
                        message=message)


def newton_min_norm(
    fun: Residual,
    x0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    tol: float,
    jac0: np.ndarray | None = None,
    f0: np.ndarray | None = None,
    max_iter: int = 30,
    max_jac: int = 6,
    rel_step: float = 1e-7,
    secant: bool = True,
    bounded: bool = True,
    jac: Callable[[np.ndarray], np.ndarray] | None = None,
    refresh: bool = True,
) -> SolverResult:
    """Drive ``fun(x)`` to ``|fun| <= tol``; underdetermined systems move to the nearest solution.

    Gauss-Newton minimum-norm steps (``lstsq``), Broyden-updated between finite-difference
    rebuilds; a step that does not halve ``|fun|`` triggers a rebuild, and with a fresh
    Jacobian a backtracking line search. Starts from ``jac0`` (the Jacobian at ``x0``, with
    ``f0 = fun(x0)``) when given, e.g. the last Jacobian of :func:`levenberg_marquardt`.
    ``secant=False`` keeps a Jacobian as it was built; ``bounded=False`` clips steps (and
    differences forwards) instead of solving them with the variables at bounds held: the
    plain textbook iteration, which ``sledmj.solvers.periodic``'s ``method="trf"`` uses.
    ``jac``: the exact Jacobian of ``fun``, taken fresh at every iterate (Newton's method proper;
    ``max_jac`` does not limit it, ``secant`` is ignored); with ``refresh=False`` it only replaces
    the finite-difference rebuilds.
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    x = np.clip(np.asarray(x0, dtype=float), lo, hi)
    F = _Counted(fun, lo, hi, rel_step, inside=bounded, jac=jac)
    exact = jac is not None and refresh
    f = F(x) if f0 is None else np.asarray(f0, dtype=float)
    J = None if jac0 is None else np.array(jac0, dtype=float)
    fresh = False
    norm = float(np.linalg.norm(f))
    message, success = "iteration limit", False
    for _ in range(max_iter):
        if norm <= tol:
            message, success = "converged", True
            break
        if J is None:
            if F.njev >= max_jac and not exact:
                message = "Jacobian limit"
                break
            J, fresh = F.jacobian(x, f), True
        step = _bounded_min_norm_step(J, f, x, lo, hi) if bounded else np.linalg.lstsq(J, -f, rcond=1e-12)[0]
        xn = np.clip(x + step, lo, hi)
        fn = F(xn)
        nn = float(np.linalg.norm(fn))
        if nn < 0.5 * norm:
            if secant and not exact:
                _broyden(J, xn - x, fn - f)
            x, f, norm, fresh = xn, fn, nn, False
            if exact:
                J = None  # Newton proper: the exact Jacobian at the new iterate
            continue
        if not fresh:  # the updated Jacobian misled: rebuild at x
            J = None
            continue
        lam = 0.5
        while lam > 1e-3:  # fresh Jacobian: damp the step
            xn = np.clip(x + lam * step, lo, hi)
            fn = F(xn)
            nn = float(np.linalg.norm(fn))
            if nn < norm:
                break
            lam *= 0.5
        else:
            message = "line search failed"
            break
        x, f, norm = xn, fn, nn
        J = None
    else:
        if norm <= tol:
            message, success = "converged", True
    return SolverResult(x=x, fun=f, jac=J if J is not None else np.zeros((f.size, x.size)), cost=norm,
                        nfev=F.nfev, njev=F.njev, success=success, message=message)
