"""Pseudo-arclength continuation of the zeros of ``F(u) = 0``, ``u = (x, lam)``, ``F: R^(n+1) -> R^n``.

A branch is a list of :class:`Point` (AUTO/BifurcationKit style): each with the solution, the
tangent, the arclength step that reached it, and whatever the caller's ``inspect`` reports
(stability, gait). The algorithm (Keller; ``docs/continuation.md``):

* tangent ``t``: the unit null vector of ``J = dF/du`` (n x (n+1)), oriented along the previous one;
* predictor ``u + ds t``; corrector: Newton on ``[F(u); t . (u - u_pred)] = 0`` (square, regular at
  folds, so the corrector passes them), with the last point's Jacobian kept through the
  iterations (chord method) and a fresh one each iteration only if that fails;
* adaptive step: grows after an easy correction, halves on a failed one (backtracking) down to
  ``ds_min``, where the branch ends with the reason ``"solver failure"``;
* hard bounds on ``lam`` (:class:`Bound`: values the problem is not defined beyond, e.g. a model
  parameter's bounds): a step whose predictor would cross one is shortened to land on it, the
  corrector holding ``lam`` at the bound (the arclength row replaced by ``lam = bound``), and the
  branch ends there with the bound's reason; a point already within ``ds_min`` of the bound, moving
  towards it, ends the branch before any step is tried;
* folds: a sign change of the tangent's ``lam`` component between consecutive points, refined by
  the secant method on that component along the arclength;
* special points of the caller's test functions (e.g. Floquet multipliers crossing +1, -1 or the
  unit circle): a sign change between consecutive points, refined by bisection in the arclength.

The caller supplies ``F`` and ``J`` (exact derivatives make the corrector quadratic), bounds on
``lam`` and an ``inspect(u) -> Inspection`` that may end the branch (footfall order changed, not
admissible). Nothing here knows about gallops.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

Vector = np.ndarray
Residual = Callable[[Vector], Vector]
Jacobian = Callable[[Vector], np.ndarray]


@dataclass(frozen=True)
class Settings:
    """Step control of :func:`continue_branch` (lengths in the scaled coordinates of ``u``)."""

    ds: float = 0.05
    ds_min: float = 1e-5
    ds_max: float = 0.5
    max_points: int = 100
    tol: float = 1e-10
    max_newton: int = 8
    easy: int = 3  # corrections of at most this many iterations grow the step
    grow: float = 1.5
    refine_tol: float = 1e-6  # arclength bracket of a refined special point
    max_refine: int = 30


@dataclass(frozen=True)
class Inspection:
    """What the caller says of a corrected point: test functions, labels, and whether to stop."""

    tests: Mapping[str, float] = field(default_factory=dict)
    info: Mapping[str, object] = field(default_factory=dict)
    stop: str = ""  # a non-empty reason ends the branch at the previous point


@dataclass(frozen=True)
class Bound:
    """A value of ``lam`` (scaled like ``u[-1]``) the problem is not defined beyond, and the reason a
    branch that reaches it ends with (e.g. ``"M_L reached its upper bound 2.0"``)."""

    lam: float
    side: int  # +1: an upper bound (lam <= bound), -1: a lower bound
    reason: str


@dataclass(frozen=True)
class Point:
    u: Vector
    tangent: Vector
    residual_norm: float
    ds: float
    newton_iterations: int
    inspection: Inspection

    @property
    def lam(self) -> float:
        return float(self.u[-1])


@dataclass(frozen=True)
class SpecialPoint:
    kind: str  # "fold" or the name of a test function
    u: Vector
    between: tuple[int, int]  # indices of the bracketing points on the branch
    inspection: Inspection | None = None

    @property
    def lam(self) -> float:
        return float(self.u[-1])


@dataclass
class Branch:
    points: list[Point] = field(default_factory=list)
    special: list[SpecialPoint] = field(default_factory=list)
    reason: str = ""


def tangent(J: np.ndarray, previous: Vector | None = None) -> Vector:
    """Unit null vector of ``J`` (n x (n+1)), with a positive projection on ``previous``."""
    q, _ = np.linalg.qr(J.T, mode="complete")
    t = q[:, -1]
    if previous is not None and float(t @ previous) < 0:
        t = -t
    elif previous is None and t[-1] < 0:
        t = -t
    return t / np.linalg.norm(t)


def correct(F: Residual, J: Jacobian, u_pred: Vector, t: Vector, s: Settings,
            J0: np.ndarray | None = None) -> tuple[Vector | None, int, float]:
    """Newton on ``[F(u); t . (u - u_pred)] = 0`` from ``u_pred``: (u or None, iterations, |F|).

    With ``J0`` (the Jacobian at a nearby point, e.g. the last point of the branch) the iterations
    keep it (the chord method: one Jacobian a point instead of one an iteration); if they do not
    converge, Newton's method with a fresh Jacobian every iteration takes over.
    """
    if J0 is not None:
        u, it, fn = _iterate(F, lambda u: J0, u_pred, t, s)
        if u is not None:
            return u, (it + 1) // 2, fn  # a chord iteration counts half: the step control's measure of ease
    return _iterate(F, J, u_pred, t, s)


def _iterate(F: Residual, J: Jacobian, u_pred: Vector, t: Vector, s: Settings) -> tuple[Vector | None, int, float]:
    u = u_pred.copy()
    for it in range(1, s.max_newton + 1):
        f = F(u)
        if not np.all(np.isfinite(f)):
            return None, it, float("inf")
        g = np.append(f, t @ (u - u_pred))
        A = np.vstack([J(u), t])
        try:
            du = np.linalg.solve(A, -g)
        except np.linalg.LinAlgError:
            return None, it, float(np.linalg.norm(f))
        u = u + du
        if np.linalg.norm(du) <= s.tol * (1.0 + np.linalg.norm(u)):
            fn = float(np.linalg.norm(F(u)))
            return (u, it, fn) if np.isfinite(fn) and fn <= max(1e3 * s.tol, 1e-8) else (None, it, fn)
    fn = float(np.linalg.norm(F(u)))
    return (u, s.max_newton, fn) if fn <= s.tol else (None, s.max_newton, fn)


def _sign_changes(a: Inspection, b: Inspection) -> list[str]:
    return [k for k in a.tests if k in b.tests and np.sign(a.tests[k]) * np.sign(b.tests[k]) < 0]


def _bound_ahead(p: Point, ds: float, bounds: tuple[Bound, ...]) -> tuple[Bound, float] | None:
    """(the first bound a step ``ds`` along ``p``'s tangent would reach, the arclength to it), or None."""
    tl = float(p.tangent[-1])
    hit = None
    for b in bounds:
        if b.side * tl <= 0.0:  # moving away from it, or along it
            continue
        s_b = max((b.lam - p.lam) / tl, 0.0)
        if s_b <= ds and (hit is None or s_b < hit[1]):
            hit = (b, s_b)
    return hit


def _refine(F, J, p: Point, q_t: float, value: Callable[[Vector, Vector], float], s: Settings,
            Jp: np.ndarray | None = None) -> Vector:
    """Root of ``value(u, t)`` along the arclength from ``p`` (value changes sign by ``q_t``)."""
    lo, hi = 0.0, q_t
    f_lo = value(p.u, p.tangent)
    u_best = p.u
    for _ in range(s.max_refine):
        if hi - lo <= s.refine_tol:
            break
        mid = 0.5 * (lo + hi)
        u, _, _ = correct(F, J, p.u + mid * p.tangent, p.tangent, s, J0=Jp)
        if u is None:
            break
        t = tangent(J(u), p.tangent)
        f_mid = value(u, t)
        u_best = u
        if np.sign(f_mid) == np.sign(f_lo):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return u_best


def continue_branch(
    F: Residual,
    J: Jacobian,
    u0: Vector,
    *,
    lam_range: tuple[float, float],
    direction: float = 1.0,
    settings: Settings = Settings(),
    inspect: Callable[[Vector], Inspection] | None = None,
    on_point: Callable[[Point, Branch], None] | None = None,
    start: Branch | None = None,
    bounds: tuple[Bound, ...] = (),
) -> Branch:
    """Follow the branch through ``u0`` (a zero of ``F``) until ``lam`` leaves ``lam_range``.

    ``direction`` (+1/-1) picks the initial sense along ``lam``. ``start`` resumes a branch (its
    last point and tangent). ``on_point`` is called after each accepted point (checkpoints).
    ``bounds``: values of ``lam`` the problem is not defined beyond (landed on, then the branch ends).
    Ends with ``reason``: ``"boundary"``, ``"max_points"``, ``"solver failure"``, ``"closed"``
    (the branch came back to its first point), a bound's reason, or the reason an inspection gave.
    """
    s = settings
    inspect = inspect or (lambda u: Inspection())
    lo_lam, hi_lam = sorted(lam_range)
    branch = start if start is not None else Branch()
    if branch.points:  # resume: the step the run would have taken next
        p = branch.points[-1]
        grown = len(branch.points) > 1 and p.newton_iterations <= s.easy
        ds = min(s.ds_max, p.ds * s.grow) if grown else p.ds
        Jp = J(p.u)
    else:
        u, it, fn = (u0, 0, float(np.linalg.norm(F(u0))))
        Jp = J(u)
        t = tangent(Jp, None) * np.sign(direction or 1.0)
        p = Point(np.asarray(u, dtype=float), t, fn, s.ds, it, inspect(u))
        branch.points.append(p)
        if on_point:
            on_point(p, branch)
        ds = s.ds
    e_lam = np.zeros_like(p.u)
    e_lam[-1] = 1.0
    while len(branch.points) < s.max_points:
        u_new, reached = None, None
        while ds >= s.ds_min:
            ahead = _bound_ahead(p, ds, bounds)
            if ahead is not None and ahead[1] < s.ds_min:  # at the bound already, moving towards it
                branch.reason = ahead[0].reason
                return branch
            if ahead is not None:  # land on the bound: lam held there, the step shortened
                b, step = ahead
                u_new, it, fn = correct(F, J, p.u + step * p.tangent, e_lam, s, J0=Jp)
                if u_new is not None and np.linalg.norm(u_new - p.u) <= 3.0 * step:
                    u_new[-1], reached, ds = b.lam, b, step
                    break
                u_new, ds = None, 0.5 * step  # a shorter ordinary step towards it
                continue
            u_new, it, fn = correct(F, J, p.u + ds * p.tangent, p.tangent, s, J0=Jp)
            if u_new is not None and np.linalg.norm(u_new - p.u) <= 3.0 * ds:
                break
            u_new = None
            ds *= 0.5
        if u_new is None:
            branch.reason = "solver failure"
            return branch
        J_new = J(u_new)
        t_new = tangent(J_new, p.tangent)
        ins = inspect(u_new)
        if ins.stop:
            branch.reason = ins.stop
            return branch
        q = Point(u_new, t_new, fn, ds, it, ins)
        k = len(branch.points)
        if np.sign(p.tangent[-1]) * np.sign(t_new[-1]) < 0:
            uf = _refine(F, J, p, ds, lambda u, t: t[-1], s, Jp)
            branch.special.append(SpecialPoint("fold", uf, (k - 1, k)))
        for name in _sign_changes(p.inspection, ins):
            us = _refine(F, J, p, ds, lambda u, t, name=name: inspect(u).tests.get(name, np.nan), s, Jp)
            branch.special.append(SpecialPoint(name, us, (k - 1, k), inspect(us)))
        branch.points.append(q)
        if on_point:
            on_point(q, branch)
        if not (lo_lam <= q.lam <= hi_lam):
            branch.reason = "boundary"
            return branch
        if reached is not None:
            branch.reason = reached.reason
            return branch
        if len(branch.points) > 3 and np.linalg.norm(q.u - branch.points[0].u) < 0.5 * ds:
            branch.reason = "closed"
            return branch
        p, Jp = q, J_new
        ds = min(s.ds_max, ds * s.grow) if it <= s.easy else ds
    branch.reason = "max_points"
    return branch
