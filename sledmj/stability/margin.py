"""A fit with a stability margin: the template cost plus a penalty on the Floquet multipliers.

For a single-stride gallop fit (a :class:`sledmj.fit.FitProblem` of kind ``"gait"``) the cost
becomes

    |r(x)|^2 + w_s sum_i max(0, |lambda_i(x)| - rho_target)^2

with ``r`` the fit's own residual vector (template terms and ``sqrt(w_r) R``) and ``lambda_i``
the multipliers of the apex return map of the forward stride from the apex state and model of
``x`` (:mod:`sledmj.stability.floquet`: exact monodromy from the forward-mode sensitivities),
the one nearest +1 (the speed family's neutral direction) left out. With only the largest
modulus above the target the sum is the single term ``max(0, rho - rho_target)^2``; summing over
every modulus above the target keeps the penalty continuous where a complex pair and a real
multiplier exchange the lead. The penalty enters Levenberg-Marquardt as extra residual rows
``sqrt(w_s) max(0, |lambda_i| - rho_target)`` (moduli sorted, largest first).

**Gradient.** Forward differences of the moduli over the decision entries that change the
forward stride (the model parameters and the apex state; the schedule's event times do not enter
it, so their columns are zero): one monodromy per column, each one stride with its Jacobian
(~2.5 ms on the analytic engine, ~4.5 ms at the tolerance 1e-12 used here), 28 columns for a
steady single stride, so ~0.13 s per gradient; the modulus of a simple eigenvalue is smooth, and
the difference step 1e-6 (scaled units) sits far above the monodromy's rounding (~1e-10). Where
two moduli cross the sorted rows have a kink; the one-sided difference there is still a descent
direction for the sum.

**The run** (:func:`margin_fit`): for one ``rho_target``, Levenberg-Marquardt on the augmented
residuals at penalty weights ``w_s`` rising through ``weights``, each run started from the
previous run's periodic point; after each run the point is projected onto ``R = 0``
(:func:`sledmj.fit.project`, a true periodic orbit) and the verdict taken there with the exact
Floquet multipliers (neutral tolerance 1e-4, as ``python -m sledmj.stability``), checked against
perturbed forward runs (:func:`sledmj.stability.verify.forward_check`). The sequence stops at the
first weight whose periodic point has ``rho <= rho_target + margin_tol``. :func:`tradeoff` runs
a sequence of targets, each from the previous target's result: the trade-off curve between the
Table II scores and the spectral radius. Measured curves: ``docs/stability.md`` section 5.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from sledmj.fit import FitProblem, project
from sledmj.stability.floquet import (
    ReturnMapError,
    floquet,
    forward_state_jacobian,
    monodromy_from_state_jacobian,
)
from sledmj.stability.verify import forward_check
from sledmj.solvers.steps import levenberg_marquardt

#: Penalty weights ``w_s`` tried in turn for one target (each from the last one's periodic point).
DEFAULT_WEIGHTS: tuple[float, ...] = (1e1, 1e2, 1e3, 1e4)
#: A target counts as reached when the periodic point's radius is at most target + this.
MARGIN_TOL = 0.01
#: Modulus given to every penalty row where the forward stride fails (the step is then rejected).
FAILED_MODULUS = 1e3


class RadiusPenalty:
    """The moduli of the non-neutral multipliers as a function of a fit's decision vector.

    ``problem``: the fit (its :meth:`~sledmj.fit.FitProblem.to_solution` gives the model and
    apex state of ``x``); ``step``: the relative forward-difference step of :meth:`moduli_jacobian`
    in scaled units; ``rtol``/``atol``: the sensitivities' tolerances. Counts ``monodromies``
    computed and their CPU ``seconds``.
    """

    def __init__(self, problem: FitProblem, *, step: float = 1e-6, rtol: float = 1e-12, atol: float = 1e-12):
        self.problem = problem
        self.step = step
        self.rtol, self.atol = rtol, atol
        #: Decision entries that change the forward stride (everything but the schedule's events).
        self.columns = np.array([j for j, n in enumerate(problem.names) if not n.startswith("event.")], dtype=int)
        self.monodromies = 0
        self.seconds = 0.0
        self._cache: dict[bytes, np.ndarray | None] = {}
        self._jac_cache: tuple[bytes, np.ndarray] | None = None

    def moduli(self, x: np.ndarray) -> np.ndarray | None:
        """Moduli of the 13 non-neutral multipliers at ``x``, largest first (None: the stride failed)."""
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        if key in self._cache:
            return self._cache[key]
        t0 = time.process_time()
        sol = self.problem.to_solution(x)
        try:
            M = monodromy_from_state_jacobian(forward_state_jacobian(sol.model, sol.state0, rtol=self.rtol, atol=self.atol))
            mult = np.linalg.eigvals(M)
            out = None if not np.all(np.isfinite(mult)) else np.sort(np.abs(np.delete(mult, np.argmin(np.abs(mult - 1.0)))))[::-1]
        except (ReturnMapError, ValueError, ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError):
            out = None
        self.monodromies += 1
        self.seconds += time.process_time() - t0
        if len(self._cache) > 256:
            self._cache.clear()
        self._cache[key] = out
        return out

    def radius(self, x: np.ndarray) -> float:
        """The largest non-neutral modulus at ``x`` (NaN where the stride fails)."""
        m = self.moduli(x)
        return float("nan") if m is None else float(m[0])

    def rows(self, x: np.ndarray, target: float, weight: float) -> np.ndarray:
        """``sqrt(weight) max(0, |lambda_i| - target)``, largest modulus first."""
        m = self.moduli(x)
        if m is None:
            m = np.full(13, FAILED_MODULUS)
        return math.sqrt(weight) * np.maximum(0.0, m - target)

    def moduli_jacobian(self, x: np.ndarray) -> np.ndarray:
        """Forward differences ``d|lambda_i| / dx`` (13 x n; zero for the event columns and where a
        perturbed stride fails), stepping backwards at an upper bound."""
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        if self._jac_cache is not None and self._jac_cache[0] == key:
            return self._jac_cache[1]
        m0 = self.moduli(x)
        lo, hi = self.problem.lower, self.problem.upper
        D = np.zeros((13, x.size))
        if m0 is not None:
            for j in self.columns:
                h = self.step * max(1.0, abs(x[j]))
                if x[j] + h > hi[j]:
                    h = -h
                if not lo[j] <= x[j] + h <= hi[j]:
                    continue
                xp = x.copy()
                xp[j] += h
                mp = self.moduli(xp)
                if mp is not None:
                    D[:, j] = (mp - m0) / h
        self._jac_cache = (key, D)
        return D

    def rows_jacobian(self, x: np.ndarray, target: float, weight: float) -> np.ndarray:
        """Jacobian of :meth:`rows`: the one-sided derivative (zero where a row's hinge is off)."""
        m = self.moduli(x)
        if m is None:
            return np.zeros((13, np.asarray(x).size))
        active = (m > target).astype(float)
        return math.sqrt(weight) * active[:, None] * self.moduli_jacobian(x)


@dataclass(frozen=True)
class MarginPoint:
    """One periodic point of a margin fit (after the projection onto ``R = 0``).

    Attributes:
        target: ``rho_target``; weight: ``w_s`` of the run that produced the point (0: the start).
        spectral_radius: largest non-neutral modulus at the projected orbit (exact monodromy,
            neutral tolerance 1e-4); stable: ``spectral_radius < 1``.
        largest: the four largest non-neutral moduli.
        moduli: all 13 non-neutral moduli, largest first.
        volume: the product of the moduli above ``1e-8`` (the neutral +1 included): ``|det|`` of
            the return map on the subspace its non-zero multipliers span, the factor by which one
            stride changes phase volume there (``docs/stability.md`` section 5);
            volume_bound: ``volume ** (1 / (k - 1))`` over the ``k`` non-zero multipliers, a lower
            bound on ``spectral_radius`` (the largest modulus is at least the geometric mean).
        scores: ``R2_T, R2_F, R2_D, R2_w, residual_norm`` of the fit's target at the point.
        floors_met: the case's Table II floors (and ``|R|``) met, by key; all_floors: all met.
        forward: :meth:`sledmj.stability.verify.ForwardCheck.to_json_dict` of the verdict.
        reached: ``spectral_radius <= target + MARGIN_TOL``.
        evaluations: simulations of the fit problem; monodromies: of the penalty; cpu_seconds:
            process CPU time of the run and its projection [s].
        lm: the Levenberg-Marquardt run's stop message; projection: the projection's.
    """

    target: float
    weight: float
    spectral_radius: float
    stable: bool
    largest: list[float]
    moduli: list[float]
    volume: float
    volume_bound: float
    scores: dict[str, float]
    floors_met: dict[str, bool]
    all_floors: bool
    forward: dict
    reached: bool
    evaluations: int
    monodromies: int
    cpu_seconds: float
    lm: str = ""
    projection: str = ""
    x: np.ndarray = field(repr=False, default=None)  # type: ignore[assignment]

    def to_json_dict(self) -> dict:
        """Everything, with ``x`` (the scaled decision vector of the fit problem) as a list."""
        d = asdict(self)
        d["x"] = None if self.x is None else [float(v) for v in self.x]
        return d


def volume(multipliers: np.ndarray, *, zero: float = 1e-8) -> tuple[float, float]:
    """(product of the moduli above ``zero``, that product to the power 1 / (their number - 1)).

    The second is a lower bound on the spectral radius without the neutral +1: the largest of
    the other ``k - 1`` non-zero moduli is at least their geometric mean, and the neutral one is 1.
    """
    m = np.abs(np.asarray(multipliers))
    nz = m[m > zero]
    prod = float(np.prod(nz)) if nz.size else 0.0
    return prod, (prod ** (1.0 / (nz.size - 1)) if nz.size > 1 else float("nan"))


def assess(problem: FitProblem, x: np.ndarray, *, target: float, weight: float,
           floors: Callable[[dict], dict] | None = None, strides: int | None = None) -> MarginPoint:
    """The :class:`MarginPoint` of a periodic ``x``: exact Floquet verdict, its forward check, scores."""
    sol = problem.to_solution(x)
    ev = problem.evaluate(x)
    scores = {k: float(v) for k, v in ev.scores.as_dict().items()
              if k in ("R2_T", "R2_F", "R2_D", "R2_w", "residual_norm")}
    met = floors(scores) if floors is not None else {}
    try:
        f = floquet(sol.model, sol.state0)
        mods = [float(abs(z)) for k, z in enumerate(f.multipliers) if k != f.neutral]
        vol, bound = volume(f.multipliers)
        fc = forward_check(sol.model, f, strides=strides).to_json_dict()
        rho, stable = float(f.spectral_radius), bool(f.stable)
    except (ReturnMapError, ValueError) as exc:
        rho, stable, mods, fc = float("nan"), False, [], {"agrees": False, "message": str(exc)}
        vol = bound = float("nan")
    return MarginPoint(target, weight, rho, stable, mods[:4], mods, vol, bound, scores, met,
                       bool(met) and all(met.values()), fc,
                       bool(rho <= target + MARGIN_TOL), problem.evaluations, 0, 0.0, x=np.array(x, dtype=float))


def margin_fit(problem: FitProblem, x0: np.ndarray, target: float, *, weights: Sequence[float] = DEFAULT_WEIGHTS,
               residual_weight: float | None = None, max_iter: int = 25, penalty: RadiusPenalty | None = None,
               floors: Callable[[dict], dict] | None = None, projection_tol: float = 3e-7,
               note: Callable[[str], None] | None = None) -> list[MarginPoint]:
    """The periodic points of one target's runs, one per weight tried (see the module docstring)."""
    pen = penalty or RadiusPenalty(problem)
    wr = problem.weights.residual if residual_weight is None else residual_weight
    precise = problem.precise()
    x = np.array(x0, dtype=float)
    out: list[MarginPoint] = []
    for w in weights:
        t0, e0, m0 = time.process_time(), problem.evaluations, pen.monodromies
        res = levenberg_marquardt(
            lambda z: problem.residuals(z, residual_weight=wr), x, problem.lower, problem.upper,
            jac=lambda z: problem.jacobian(z, residual_weight=wr)[1],
            extra=lambda z: pen.rows(z, target, w), extra_jac=lambda z: pen.rows_jacobian(z, target, w),
            max_iter=max_iter, ftol=1e-6, xtol=1e-8, lam0=1e-3)
        precise.evaluations = problem.evaluations
        proj = project(precise, res.x, tol=projection_tol)
        problem.evaluations = precise.evaluations
        pt = assess(problem, proj.x, target=target, weight=w, floors=floors)
        pt = _with_costs(pt, problem.evaluations - e0, pen.monodromies - m0, time.process_time() - t0,
                         res.message, proj.message)
        out.append(pt)
        if note is not None:
            note(f"target {target:g}, w_s {w:g}: rho {pt.spectral_radius:.4f}, R2_T {pt.scores['R2_T']:.4f} "
                 f"R2_F {pt.scores['R2_F']:.4f} R2_D {pt.scores['R2_D']:.4f} |R| {pt.scores['residual_norm']:.1e} "
                 f"({pt.cpu_seconds:.1f} s CPU)")
        if proj.success and np.isfinite(pt.spectral_radius):
            x = proj.x
        if pt.reached:
            break
    return out


def tradeoff(problem: FitProblem, x0: np.ndarray, targets: Sequence[float], *,
             weights: Sequence[float] = DEFAULT_WEIGHTS, floors: Callable[[dict], dict] | None = None,
             max_iter: int = 25, note: Callable[[str], None] | None = None) -> dict:
    """The start's point and, per target (in the order given), the runs of :func:`margin_fit`,
    each target started from the previous target's last periodic point."""
    start = assess(problem, np.asarray(x0, dtype=float), target=float("inf"), weight=0.0, floors=floors)
    pen = RadiusPenalty(problem)
    x = start.x
    rows = []
    for t in targets:
        t = float(t)
        pts = margin_fit(problem, x, t, weights=weights, floors=floors, max_iter=max_iter, penalty=pen, note=note)
        best = pts[-1]
        rows.append({"target": t, "result": best.to_json_dict(), "runs": [p.to_json_dict() for p in pts]})
        if best.scores.get("residual_norm", 1.0) <= 1e-6 and np.isfinite(best.spectral_radius):
            x = best.x
    return {"start": start.to_json_dict(), "targets": rows,
            "penalty": {"monodromies": pen.monodromies, "cpu_seconds": pen.seconds,
                        "gradient": "forward differences of the moduli, one monodromy per column",
                        "columns": int(pen.columns.size)}}


def _with_costs(pt: MarginPoint, evaluations: int, monodromies: int, cpu: float, lm: str, projection: str) -> MarginPoint:
    d = {**pt.__dict__, "evaluations": evaluations, "monodromies": monodromies, "cpu_seconds": cpu, "lm": lm,
         "projection": projection}
    return MarginPoint(**d)
