"""The NLopt fitter: penalty stages of local runs with restarts, then a projection onto R = 0.

Plan of one fit (every step deterministic for a given seed):

1. **Stages.** For each consistency weight ``w_r`` of ``penalties`` (increasing), local NLopt
   runs (default ``LN_BOBYQA``) start from the stage's best point, each in coordinates whitened
   by the Gauss-Newton metric ``J^T J`` at its start (one finite-difference Jacobian per run:
   the problem is badly scaled, event times against stiffnesses, and this is what makes a
   derivative-free method converge in thousands rather than tens of thousands of evaluations).
   Restarts after the first are perturbed (Gaussian, from a generator seeded with ``(seed, run
   index)``); a run that improves the stage by less than ``min_improvement`` ends it. Any NLopt
   algorithm may be chosen; gradient-based ones (``LD_*``) get the gradient ``2 J^T r`` of the
   residual vector (exact where the Jacobian is, forward differences otherwise); ``AUGLAG``/``MLSL`` take ``local_algorithm``; global ones
   (``GN_*``) run on the bounded, unwhitened vector.
2. **Projection.** Gauss-Newton minimum-norm steps on the consistency residuals ``R`` alone
   (all decision variables free, bounds kept) bring the best point onto ``|R| <= tol``: a true
   periodic orbit for a single stride (docs/model.md section 6). With the last penalty weight large,
   the step is tiny and the scores barely move; both are recorded.

**Derivatives** (``derivatives``, ``method``). Where the problem's engine has derivatives (the
analytic engine, prescribed mode) every Jacobian above is exact (:meth:`FitProblem.jacobian`),
and each local run is a bounded Levenberg-Marquardt run on the residual vector with a fresh
exact Jacobian at every accepted iterate (``method="lm"``, what ``"auto"`` picks there; restarts
perturbed in the whitened coordinates as above); ``method="nlopt"`` runs the named NLopt
algorithm instead (``LD_*`` then get the exact gradient ``2 J^T r``). ``derivatives="fd"`` is the
derivative-free path of before: finite-difference Jacobians, and ``"auto"`` picks NLopt.

**Failed points.** A point whose strides do not simulate costs ``+inf`` here (the problem fills
its residuals with a finite :data:`~sledmj.fit.terms.FAILED_ENTRY`, which a large ``w_r`` times a
start's ``|R|^2`` can exceed): no local run accepts or records one (the Levenberg-Marquardt step
to it is rejected), a perturbed restart that starts on one is skipped, and a projection that
ends on one is rejected. The result is the best point that simulates, ranked by whether its
``|R|`` meets the target ``tol`` (where ``project`` is on) before its cost at the problem's own
weights (:func:`standing`), and never ranked below the start: a fit whose projection misses
``tol`` or costs more than a start that met it returns the start; if nothing simulates the stop
is ``"failed"``.

Stopping: total simulations (``max_evaluations``), wall time (``max_time``), NLopt's ``ftol_rel``
and ``xtol_rel`` per run, and Ctrl-C; whichever comes first stops cleanly, keeping the best
point (the projection still runs unless interrupted). The progress bar (tqdm, to stderr) shows
the best cost and its scores.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import nlopt
import numpy as np

from sledmj.fit.checkpoint import Checkpoint, CheckpointState, fingerprint
from sledmj.fit.problem import FitProblem
from sledmj.fit.terms import Evaluation
from sledmj.fit.projection import ProjectionResult, project, rejected, simulates
from sledmj.fit.settings import OptimizerSettings, algorithm_id, uses_gradient
from sledmj.solvers.steps import levenberg_marquardt

#: Weight of the squared excess over the box bounds in preconditioned (unbounded) runs.
BOUND_PENALTY = 1e3

STOP_MESSAGES = {
    "completed": "every planned run finished",
    "max_evaluations": "evaluation budget spent",
    "max_time": "time limit reached",
    "interrupted": "interrupted (Ctrl-C)",
    "failed": "no point tried could be simulated (the result is the start, which does not simulate)",
}


@dataclass(frozen=True)
class FitResult:
    """Outcome of :meth:`Fitter.run`."""

    x: np.ndarray
    evaluation: Evaluation
    before_projection: Evaluation
    projection: ProjectionResult | None
    evaluations: int
    seconds: float
    stop: str
    runs: list[dict[str, Any]] = field(default_factory=list)
    history: list[tuple[int, float]] = field(default_factory=list)
    #: What the local runs were: ``"lm (exact Jacobians)"`` or the NLopt algorithm and its derivatives.
    method: str = ""

    @property
    def stop_message(self) -> str:
        return STOP_MESSAGES.get(self.stop, self.stop)


class _Stop(Exception):
    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class Fitter:
    """Runs :class:`OptimizerSettings` on a :class:`FitProblem`.

    ``progress``: show a tqdm bar; ``checkpoint``: a :class:`Checkpoint` to write and resume
    from; ``max_time`` overrides the settings' limit; ``callback(evals, best_cost)`` is called
    whenever the best point improves (tests use it to interrupt a fit).
    """

    def __init__(self, problem: FitProblem, settings: OptimizerSettings, *, progress: bool = True,
                 checkpoint: Checkpoint | None = None, max_time: float | None = None, label: str = "",
                 callback: Callable[[int, float], None] | None = None):
        self.problem = problem
        self.settings = settings
        self.progress = progress
        self.checkpoint = checkpoint
        self.max_time = max_time if max_time is not None else settings.max_time
        self.label = label
        self.callback = callback

    # Plan -----------------------------------------------------------------------------------
    def plan(self) -> list[tuple[int, int]]:
        """``(stage, restart)`` of every local run, in order."""
        st = self.settings
        restarts = min(st.restarts, st.lm_restarts) if self.local_method() == "lm" else st.restarts
        return [(s, r) for s in range(len(st.penalties)) for r in range(restarts + 1)]

    def fingerprint(self, x0: np.ndarray) -> str:
        p = self.problem
        return fingerprint(self.label, list(p.names), p.lower, p.upper, x0, self.settings.as_dict(),
                           asdict(p.weights), p.kind, p.mode)

    # Run ------------------------------------------------------------------------------------
    def local_method(self) -> str:
        """``"lm"`` or ``"nlopt"``: what the local runs are (``method="auto"`` resolved)."""
        st = self.settings
        if st.method != "auto":
            return st.method
        # an LD_* algorithm asked for by name gets its exact gradient from NLopt's own iteration
        return "lm" if self._exact() and not uses_gradient(st.algorithm) else "nlopt"

    def _exact(self) -> bool:
        """Whether this fit's Jacobians are exact (the settings' derivatives on this problem)."""
        p = self.problem
        return self.settings.derivatives == "exact" and p.mode == "prescribed" and p.engine.capabilities.derivatives

    def describe(self) -> str:
        """One line: the local method and how its derivatives are computed."""
        d = "exact" if self._exact() else "finite-difference"
        if self.local_method() == "lm":
            return f"Levenberg-Marquardt ({d} Jacobians)"
        return f"{self.settings.algorithm} ({d} Jacobians)"

    def run(self, x0: np.ndarray, *, resume: bool = True) -> FitResult:
        p, st = self.problem, self.settings
        p.derivatives = st.derivatives
        x0 = np.clip(np.asarray(x0, dtype=float), p.lower, p.upper)
        fp = self.fingerprint(x0)
        t_start = time.perf_counter()
        spent_before = 0.0
        plan = self.plan()
        first_run = 0
        best_x = x0.copy()
        history: list[tuple[int, float]] = []
        runs_done: list[dict[str, Any]] = []
        evals0 = 0
        resumed = self.checkpoint.load(fp) if (self.checkpoint is not None and resume) else None
        if resumed is not None:  # replay from the start of the run that was under way
            first_run, best_x = resumed.run, resumed.best_x.copy()
            evals0, spent_before = resumed.evaluations, resumed.seconds
            history, runs_done = list(resumed.history), list(resumed.runs_done)
        p.evaluations = evals0
        deadline = None if self.max_time is None else t_start + max(self.max_time - spent_before, 0.0)
        nlopt.srand(int(st.seed))
        bar = _Bar(self.progress, st.max_evaluations, self.label, initial=evals0)
        stop = "completed"
        start_ev: Evaluation | None = None  # the bar every result must clear
        if resumed is not None:
            best_cost = resumed.best_cost
        else:
            best_cost = _cost(p, best_x, st.penalties[plan[0][0]])
            start_ev = p.evaluate(x0)  # the same simulation, not run (nor counted) again
        stage_of_best = plan[first_run][0] if first_run < len(plan) else len(st.penalties) - 1
        state = {"best_x": best_x, "best_cost": best_cost, "last_bar": 0.0}

        def save(run: int) -> None:
            """Checkpoint at the start of ``run``: what a resumed fit needs to replay it exactly."""
            if self.checkpoint is None:
                return
            self.checkpoint.save(CheckpointState(fp, run, state["best_x"], state["best_x"], state["best_cost"],
                                                 p.evaluations, spent_before + time.perf_counter() - t_start,
                                                 history, runs_done))

        try:
            for k in range(first_run, len(plan)):
                stage, restart = plan[k]
                wr = st.penalties[stage]
                if stage != stage_of_best:  # the cost changed with w_r: re-evaluate the best point
                    state["best_cost"] = _cost(p, state["best_x"], wr)
                    stage_of_best = stage
                if restart > 0 and _stage_finished(runs_done, stage, st.min_improvement):
                    continue
                start = state["best_x"].copy()
                before = state["best_cost"]
                save(k)
                rng = np.random.default_rng([st.seed, k]) if restart > 0 else None
                if rng is not None and not (st.precondition and st.algorithm.upper().startswith(("LN_", "LD_"))):
                    span = np.minimum(p.upper - p.lower, 10.0)
                    start = np.clip(start + rng.normal(size=start.size) * st.restart_sigma * span, p.lower, p.upper)
                    rng = None
                local = self._local_lm if self.local_method() == "lm" else self._local
                _, c_run, res = local(start, wr, deadline, bar, state, history, rng)
                runs_done.append({"run": k, "stage": stage, "restart": restart, "residual_weight": wr,
                                  "cost_before": before, "cost": c_run, "nlopt_result": res,
                                  "evaluations": p.evaluations})
            save(len(plan))
        except _Stop as s:
            stop = s.reason
        except KeyboardInterrupt:
            stop = "interrupted"
        bar.close()
        x = state["best_x"]
        before = p.evaluate(x)
        proj = None
        if st.project and stop != "interrupted":
            try:
                precise = p.precise()
                precise.evaluations = p.evaluations
                proj = project(precise, x, tol=0.3 * st.tol)
                p.evaluations = precise.evaluations
                x = proj.x
            except KeyboardInterrupt:
                stop = "interrupted"
        final = p.evaluate(x)
        if start_ev is None:  # (not counted: a resumed fit's count stays the uninterrupted one's)
            start_ev = _uncounted(p, x0, None)

        tol = st.tol if st.project else None

        def fine(ev: Evaluation) -> bool:
            return ev.success and (not start_ev.success or standing(ev, tol) >= standing(start_ev, tol))

        if proj is not None and x is not state["best_x"] and (not final.success or (fine(before) and not fine(final))):
            why = ("the projected point does not simulate" if not final.success else
                   "it ranks below the start (|R| target, then cost)")
            proj, x, final = rejected(proj, state["best_x"], why), state["best_x"], before
        if start_ev.success and not fine(final):  # nothing that simulates did better than the start
            if proj is not None:  # the record says where the result is: back at the start
                proj = rejected(proj, x0, "neither it nor the point projected ranks above the start")
            x, final = x0.copy(), start_ev
        if not final.success and stop != "interrupted":
            stop = "failed"
        seconds = spent_before + time.perf_counter() - t_start
        if self.checkpoint is not None and stop in ("completed", "max_evaluations"):
            self.checkpoint.clear()  # nothing left to resume
        return FitResult(x, final, before, proj, p.evaluations, seconds, stop, runs_done, history, self.describe())

    def _note(self, x: np.ndarray, c: float, wr: float, bar: "_Bar", state: dict, history: list) -> None:
        """Keep ``x`` as the best point if its cost ``c`` beats it (history, callback), and update
        the progress bar at most twice a second (both local methods call it at every evaluation)."""
        p = self.problem
        if c < state["best_cost"]:
            state["best_cost"], state["best_x"] = c, x.copy()
            history.append((p.evaluations, c))
            if self.callback is not None:
                self.callback(p.evaluations, c)
        now = time.perf_counter()
        if now - state["last_bar"] > 0.5:
            bar.update(p.evaluations, state["best_cost"], lambda: _uncounted(p, state["best_x"], wr))
            state["last_bar"] = now

    def _local_lm(self, start: np.ndarray, wr: float, deadline: float | None, bar: "_Bar", state: dict,
                  history: list, perturb: np.random.Generator | None = None) -> tuple[np.ndarray, float, int]:
        """One bounded Levenberg-Marquardt run on the residual vector (exact Jacobians where the
        problem has them), from ``start`` or, for a restart, from ``start`` perturbed in the
        coordinates whitened by ``J^T J`` there (as :meth:`_local`'s). Returns the best point and
        cost and a code: 1 converged, 5 iteration limit, -5 run budget (NLopt's numbering)."""
        p, st = self.problem, self.settings
        run_limit = p.evaluations + st.max_run_evaluations

        class _RunBudget(Exception):
            pass

        def check() -> None:
            if p.evaluations >= st.max_evaluations:
                raise _Stop("max_evaluations")
            if deadline is not None and time.perf_counter() > deadline:
                raise _Stop("max_time")
            if p.evaluations >= run_limit:
                raise _RunBudget()

        def record(x: np.ndarray, r: np.ndarray) -> None:
            c = float(r @ r)
            if math.isfinite(c):
                self._note(x, c, wr, bar, state, history)

        def fun(x: np.ndarray) -> np.ndarray:
            check()
            r = p.residuals(x, residual_weight=wr)
            if not simulates(p, x):  # an infinite cost: levenberg_marquardt rejects the step
                return np.full(r.size, np.inf)
            record(x, r)
            return r

        def jac(x: np.ndarray) -> np.ndarray:
            check()
            r, J = p.jacobian(x, residual_weight=wr, step=st.gradient_step)
            return J

        check()
        x0 = np.clip(np.asarray(start, dtype=float), p.lower, p.upper)
        damping = st.lm_damping if st.lm_damping is not None else (1.0 if p.kind == "transition" else 1e-3)
        res = 5
        try:
            if perturb is not None and st.restart_sigma > 0:
                _, J0 = p.jacobian(x0, residual_weight=wr, step=st.gradient_step)
                S = _whitening(J0, st.precondition_floor)
                x0 = np.clip(x0 + S @ (perturb.normal(size=S.shape[1]) * st.restart_sigma), p.lower, p.upper)
            if not np.all(np.isfinite(fun(x0))):  # a start that does not simulate: nothing to run
                return state["best_x"], state["best_cost"], int(nlopt.FAILURE)
            ok = levenberg_marquardt(fun, x0, p.lower, p.upper, jac=jac, max_iter=st.lm_iterations,
                                     ftol=st.lm_ftol, xtol=st.lm_ftol, lam0=damping).success
            res = 1 if ok else 5
        except _RunBudget:
            res = int(nlopt.FORCED_STOP)
        return state["best_x"], state["best_cost"], res

    def _local(self, start: np.ndarray, wr: float, deadline: float | None, bar: "_Bar", state: dict,
               history: list, perturb: np.random.Generator | None = None) -> tuple[np.ndarray, float, int]:
        p, st = self.problem, self.settings
        n = p.n
        grad_based = uses_gradient(st.algorithm)
        budget_total = st.max_evaluations
        run_limit = p.evaluations + st.max_run_evaluations
        algo = st.algorithm.upper()
        precondition = st.precondition and algo.startswith(("LN_", "LD_"))

        def check() -> None:
            if p.evaluations >= budget_total:
                raise _Stop("max_evaluations")
            if deadline is not None and time.perf_counter() > deadline:
                raise _Stop("max_time")
            if p.evaluations >= run_limit:
                raise nlopt.ForcedStop("run budget")

        check()
        if precondition:
            # whiten with the Gauss-Newton metric at the start: x = start + S z, so that the cost's
            # Hessian is ~identity in z (box bounds become a penalty on the clipped excess)
            _, J0 = p.jacobian(start, residual_weight=wr, step=st.gradient_step)
            S = _whitening(J0, st.precondition_floor)
        else:
            S = None

        def to_x(z: np.ndarray) -> np.ndarray:
            return start + S @ z if S is not None else np.asarray(z, dtype=float)

        def objective(z: np.ndarray, grad: np.ndarray) -> float:
            check()
            x = to_x(z)
            xc = np.clip(x, p.lower, p.upper)
            excess = x - xc
            r0 = p.residuals(xc, residual_weight=wr)
            failed = not simulates(p, xc)  # the kept simulation of xc: no extra run
            if grad.size:
                _, J = p.jacobian(xc, r0, residual_weight=wr, step=st.gradient_step)
                g = 2.0 * (J.T @ r0) + 2.0 * BOUND_PENALTY * excess
                grad[:] = S.T @ g if S is not None else g
            c_true = float(r0 @ r0)
            if failed or not math.isfinite(c_true):
                c_true = 1e30
            self._note(xc, c_true, wr, bar, state, history)
            return c_true + BOUND_PENALTY * float(excess @ excess)

        opt = nlopt.opt(algorithm_id(st.algorithm), n)
        if st.local_algorithm:
            local = nlopt.opt(algorithm_id(st.local_algorithm), n)
            local.set_ftol_rel(st.ftol_rel)
            local.set_xtol_rel(st.xtol_rel)
            opt.set_local_optimizer(local)
        if S is None:
            opt.set_lower_bounds(p.lower)
            opt.set_upper_bounds(p.upper)
            z0 = start.copy()
        else:
            z0 = np.zeros(n)
            if perturb is not None and st.restart_sigma > 0:
                z0 = perturb.normal(size=n) * st.restart_sigma
        opt.set_min_objective(objective)
        opt.set_ftol_rel(st.ftol_rel)
        opt.set_xtol_rel(st.xtol_rel)
        per_call = (n + 1) if grad_based else 1
        opt.set_maxeval(max(1, (run_limit - p.evaluations) // per_call + 1))
        if not grad_based:
            if S is None:
                span = np.minimum(p.upper - p.lower, 10.0)
                opt.set_initial_step(st.initial_step * span)
            else:
                opt.set_initial_step(np.full(n, st.initial_step))
        res = 0
        try:
            opt.optimize(z0)
            res = int(opt.last_optimize_result())
        except nlopt.ForcedStop:
            res = int(nlopt.FORCED_STOP)
        except _Stop:
            raise
        except (nlopt.RoundoffLimited, RuntimeError, ValueError):
            res = int(nlopt.ROUNDOFF_LIMITED)
        return state["best_x"], state["best_cost"], res


def standing(ev: Evaluation, tol: float | None) -> tuple[bool, float]:
    """How a fit's points rank (higher is better): ``|R| <= tol`` first (``tol`` None: no
    target, every point meets it), then the lower cost (returned negated)."""
    return (tol is None or bool(ev.scores.residual_norm <= tol)), -float(ev.cost)


def _stage_finished(runs_done: list[dict[str, Any]], stage: int, min_improvement: float) -> bool:
    """Whether the last run of ``stage`` improved its cost by less than ``min_improvement``."""
    last = [r for r in runs_done if r["stage"] == stage]
    if not last:
        return False
    r = last[-1]
    return r["cost"] > (1.0 - min_improvement) * r["cost_before"]


def _whitening(J: np.ndarray, floor_ratio: float) -> np.ndarray:
    """``V / sqrt(s^2 + floor^2)``: the coordinates whitened by the Gauss-Newton metric ``J^T J``
    (``s``, ``V`` its singular values and right vectors; ``floor`` = ``floor_ratio`` times the largest).

    From the eigen-decomposition of the n x n ``J^T J`` rather than the SVD of the tall ``J``
    (thousands of rows with the sampled terms: the SVD cost ~0.15 s a call, the Gram matrix ~0.03 s);
    the Gram matrix loses the singular values below ``sqrt(eps)`` (1.5e-8) of the largest, below
    the floor (the default ``precondition_floor`` 1e-3), where they are replaced by it anyway. Each
    vector's largest entry is made positive, so that the result does not hang on LAPACK's signs.
    """
    w, v = np.linalg.eigh(J.T @ J)
    order = np.argsort(w)[::-1]
    s2, v = np.maximum(w[order], 0.0), v[:, order]
    v = v * np.where(v[np.abs(v).argmax(axis=0), np.arange(v.shape[1])] < 0, -1.0, 1.0)
    floor = max(floor_ratio * math.sqrt(s2[0]) if s2.size else 1.0, 1e-8)
    return v / np.sqrt(s2 + floor**2)


def _cost(problem: FitProblem, x: np.ndarray, wr: float) -> float:
    """The cost of ``x`` at ``w_r``, ``+inf`` where its strides do not simulate."""
    c = problem.cost(x, residual_weight=wr)
    return c if simulates(problem, x) else math.inf


def _uncounted(problem: FitProblem, x: np.ndarray, wr: float | None) -> Evaluation:
    """Evaluate for display without touching the evaluation count (which budgets the fit)."""
    n = problem.evaluations
    try:
        return problem.evaluate(x, residual_weight=wr)
    finally:
        problem.evaluations = n


class _Bar:
    """A tqdm bar over simulations with the best cost and its scores (silent when disabled)."""

    def __init__(self, enabled: bool, total: int, label: str, initial: int = 0):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, desc=label or "fit", unit="sim", dynamic_ncols=True,
                            leave=True, mininterval=0.5)
        self.n = initial
        self._scores_at = -math.inf

    def update(self, n: int, cost: float, evaluate: Callable[[], Evaluation]) -> None:
        if self.bar is None:
            return
        self.bar.update(max(0, min(n, self.bar.total) - self.n))
        self.n = min(n, self.bar.total)
        post = {"cost": f"{cost:.4g}"}
        now = time.perf_counter()
        if now - self._scores_at > 2.0:
            ev = evaluate()
            self._scores_at = now
            self._last = {"T": f"{ev.scores.R2_T:.3f}", "F": f"{ev.scores.R2_F:.3f}", "D": f"{ev.scores.R2_D:.3f}",
                          "|R|": f"{ev.consistency_norm:.1e}"}
        post.update(getattr(self, "_last", {}))
        self.bar.set_postfix(post, refresh=False)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
