"""Periodic gallops: the residual function and a periodic-orbit solver that builds its own guess.

A single periodic stride is a zero of the 27 residuals of docs/model.md section 6 (two of which,
the load height and its rate, are identically 0 here and are left out). The solver builds an
initial apex state and event times from the template's timing vector and duration and the
model's parameters alone (:func:`initial_guess`; physics, not hand-tuning), then, by default
(exact Jacobians, :func:`default_method`), ``method="consistent"`` (:mod:`sledmj.solvers.consistent`):

1. the guess's swing legs made consistent (a few Gauss-Newton steps on the leg-periodicity rows);
2. exact Newton steps on ``R`` with every touchdown held transversal (the foot moving down);
3. a short feasible polish towards the orbit nearest the template, closed by Newton steps.

If that fails, or with finite-difference Jacobians (``method="broyden"``, the path of before):

1. minimise ``|R|^2 + w^2 |timing - template|^2`` with bounds for a decreasing sequence of
   weights ``w`` (a homotopy; bounded Levenberg-Marquardt with Broyden-updated Jacobians,
   :func:`sledmj.solvers.levenberg_marquardt`), so the orbit it lands on keeps the template's
   footfall order and timing;
2. drive ``R`` to zero by minimum-norm Gauss-Newton steps (the system is underdetermined once
   parameters are freed, so each step moves to the nearest point of the solution set;
   :func:`sledmj.solvers.newton_min_norm`), with damped steps as the fallback.

When the swing stiffnesses are free (the default), the homotopy first finds a steady orbit with
them held, then frees them from it: two smaller problems converge where the large one, from the
built guess, often does not (RotL of Individual 1).

Periodic orbits need ``mu cos(theta_s) = sin(theta_s)`` when every foot residual is zero
(energy), so ``mu`` is freed, and quadruped parameters as well (:data:`DEFAULT_FREE`; docs/model.md
section 6 reports that with states and times alone the solver stalls on a fold). Newton's method
from a homotopy end point does not always converge, so :func:`solve_periodic` retries with other
homotopy schedules (:data:`RETRY_SCHEDULES`); each attempt is deterministic.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from types import SimpleNamespace
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from sledmj.data.gaits import gait_of_timing
from sledmj.engines import Engine, require
from sledmj.engines.analytic import AnalyticEngine
from sledmj.io.solution import Solution
from sledmj.model import LEGS, LIMBS, Model, Schedule, State
from sledmj.model.decision import DEFAULT_FREE_STATE, DecisionMap, pack, unpack
from sledmj.model.layout import ACTIVE_RESIDUALS, N_EVENTS, SOLVER_RESIDUALS, T_STRIDE, TIMING_LO, TIMING_TD
from sledmj.model.legs import ANAT_FROM_MODEL
from sledmj.engines.base import jacobians
from sledmj.solvers.chain import FAILED_STATUS as _FAILED_STATUS, DecisionChain, residual_jacobian
from sledmj.solvers.consistent import consistent_periodic
from sledmj.solvers.nearest import sqp_periodic
from sledmj.solvers.guess import initial_guess
from sledmj.solvers.steps import fd_jacobian, levenberg_marquardt, newton_min_norm


# gait_of_timing is sledmj.data.gaits's (the one gait table), importable from here.
# ACTIVE_RESIDUALS (every residual a periodic stride must zero: all but the load height and its
# rate, always 0 here) and SOLVER_RESIDUALS (the independent subset the solver drives to zero:
# without the tension, implied by the tugline distance and z and kinked where the line goes
# slack, and the periodic dz, the negative of the apex row since a stride starts at dz = 0) are
# those of sledmj.model.layout, importable from here; success is judged on all of ACTIVE_RESIDUALS.
__all__ = ["ACTIVE_RESIDUALS", "DEFAULT_FREE", "PeriodicResult", "SOLVER_RESIDUALS", "gait_of_timing",
           "initial_guess", "periodic_functions", "periodic_residuals", "solve_periodic", "solve_periodic_once"]

#: Parameters the solver frees by default: ``mu`` (energy balance, docs/model.md section 6), the leg and
#: torso parameters, and the stride's eight swing stiffnesses, which set each swing's duration.
#: With ``mu`` and ``k_r`` alone the orbit nearest a template is often another gallop.
DEFAULT_FREE: tuple[str, ...] = (
    "mu", "k", "k_r", "J", "l", *(f"k_pre_{leg}" for leg in LEGS), *(f"k_swing_{leg}_0" for leg in LEGS),
)

def periodic_residuals(model: Model, state0: State, schedule: Schedule, engine: Engine | None = None) -> np.ndarray:
    """The 25 active residuals of a single stride (all 1e3 if the stride cannot be completed).

    ``engine`` (default: the analytic one) must support the prescribed mode.
    """
    engine = engine or AnalyticEngine(dense=False)
    tr = engine.simulate(model, state0, 1, schedule)
    if not tr.success:
        return np.full(ACTIVE_RESIDUALS.size, 1e3)
    return tr.residuals[0, ACTIVE_RESIDUALS]


@dataclass(frozen=True)
class PeriodicResult:
    """Outcome of :func:`solve_periodic`.

    ``residual_norm``: |R| of every active residual (dimensionless, docs/model.md section 6);
    ``timing_rms``: RMS of the event times' distance to the template (stride fractions);
    ``duration_error``: stride time minus the template's (s); ``evaluations``: strides simulated;
    ``seconds``: wall time of the solve (s).
    """

    solution: Solution
    residual_norm: float
    success: bool
    message: str
    gait: str
    target_gait: str
    timing_rms: float
    duration_error: float
    evaluations: int
    seconds: float
    history: list[float] = field(default_factory=list)
    #: exact Jacobians taken (stride sensitivities; 0 on the finite-difference path, whose
    #: differences are counted in ``evaluations``) and the :func:`solve_periodic_once` runs made
    jacobians: int = 0
    attempts: int = 1
    #: each run of :func:`solve_periodic`: ``free`` (unknown parameters), ``weights`` (homotopy
    #: schedule), ``success``, ``cpu_s`` (process CPU time, s), ``strides``, ``jacobians``
    runs: list[dict] = field(default_factory=list)


#: Homotopy schedules tried in turn until one converges (template weights of stage 2).
RETRY_SCHEDULES: tuple[tuple[float, ...], ...] = ((1.0, 0.3), (3.0, 1.0, 0.3), (1.0, 0.3, 0.1, 0.0))


def _trf_homotopy(resid, template_terms, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  template_weights: Sequence[float], stage_evaluations: int, max_newton: int,
                  tol: float, jac=None, template_jac=None) -> tuple[np.ndarray, list[float]]:
    """``method="trf"`` of :func:`solve_periodic_once`: least-squares stages, then Newton steps
    (with the exact Jacobians ``jac`` of ``resid`` and ``template_jac`` of the template terms
    when given, else finite differences)."""
    x = x0
    for w in template_weights:
        kw = {}
        if jac is not None:
            kw["jac"] = lambda z, w=w: np.vstack([jac(z), template_jac(z, w)])
        x = least_squares(lambda z, w=w: np.concatenate([resid(z), template_terms(z, w)]), x, bounds=(lo, hi),
                          method="trf", xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=stage_evaluations, **kw).x
    r = resid(x)
    nw = newton_min_norm(resid, x, lo, hi, tol=0.3 * tol, f0=r, max_iter=max_newton, max_jac=max_newton,
                         secant=False, bounded=False, jac=jac)
    history = [float(np.linalg.norm(r)), float(nw.cost)]
    x = nw.x
    return x, history


#: Homotopy schedules of the refinement that frees the swing stiffnesses from a steady orbit.
REFINE_SCHEDULES: tuple[tuple[float, ...], ...] = ((0.1,), (0.3,))


def _is_swing_stiffness(name: str) -> bool:
    return name.startswith("k_pre_") or name.startswith("k_swing_")


def default_method(jacobian: str = "exact", engine: Engine | None = None) -> str:
    """The periodic solve's default method: ``"consistent"`` with exact Jacobians (``jacobian="exact"``
    and an engine with derivatives; 0.07-0.09 s CPU a gallop from the built guess, docs/performance.md
    "Periodic solve"), ``"broyden"`` (the homotopy) otherwise."""
    exact = jacobian == "exact" and (engine is None or engine.capabilities.derivatives)
    return "consistent" if exact else "broyden"


def solve_periodic(
    model: Model,
    timing: Sequence[float],
    duration: float,
    *,
    free_params: Sequence[str] | None = None,
    schedules: Sequence[Sequence[float]] = RETRY_SCHEDULES,
    guess: tuple[State, Schedule] | None = None,
    **options,
) -> PeriodicResult:
    """A periodic stride near the template ``timing`` (anatomical, stride fractions) and ``duration``.

    The method is ``options["method"]``, by default :func:`default_method`'s (``"consistent"`` with
    exact Jacobians: one level with every parameter of ``free_params`` free; if it fails, the
    homotopy's levels below from the built guess, and ``message`` says so). With the homotopy
    (``"broyden"``, ``"trf"``, ``"sqp"``), when ``free_params`` (default :data:`DEFAULT_FREE`)
    includes swing stiffnesses, the solve has two levels: a steady orbit first, with the swing stiffnesses held at the model's values
    (fewer unknowns: it converges from the physics-built guess for every gallop), then the
    swing stiffnesses freed from that orbit with a light template pull (:data:`REFINE_SCHEDULES`).
    Each level runs :func:`solve_periodic_once` with its homotopy schedules in turn until one
    succeeds. If the refinement fails, the steady orbit is returned (a periodic stride near the
    template, its swing stiffnesses those of ``model``; ``message`` says so); if the steady level
    fails, every parameter of ``free_params`` is freed from the start (``schedules`` again).
    Returns the first success, or the attempt with the smallest residual. ``guess`` (an apex
    state and schedule) replaces :func:`initial_guess` as the start. Options are those of
    :func:`solve_periodic_once`.
    """
    t0 = time.perf_counter()
    free = tuple(DEFAULT_FREE if free_params is None else free_params)
    if options.get("method") is None:
        options = {**options, "method": default_method(options.get("jacobian", "exact"), options.get("engine"))}
    nearest = options.get("method") == "sqp"  # the levels as "broyden", then one SQP from the orbit
    if nearest:
        options = {**options, "method": "broyden"}
    evaluations = n_jac = attempts = 0
    best: PeriodicResult | None = None
    runs: list[dict] = []

    def attempt(m: Model, names: Sequence[str], schedule_list, guess=None, **extra) -> PeriodicResult:
        nonlocal evaluations, n_jac, attempts, best
        last = None
        for weights in schedule_list:
            c0 = time.process_time()
            res = solve_periodic_once(m, timing, duration, free_params=names, guess=guess,
                                      template_weights=tuple(weights), **{**options, **extra})
            runs.append({"free": len(names), "weights": tuple(weights), "success": res.success,
                         "cpu_s": time.process_time() - c0, "strides": res.evaluations, "jacobians": res.jacobians})
            evaluations += res.evaluations
            n_jac += res.jacobians
            attempts += 1
            if best is None or (res.success and not best.success) or (not best.success and res.residual_norm < best.residual_norm):
                best = res
            last = res
            if res.success:
                break
        assert last is not None
        return last

    base = tuple(n for n in free if not _is_swing_stiffness(n))
    done = None
    if options.get("method") == "consistent":  # one level, every parameter of free_params freed
        done = attempt(model, free, [()], guess)
        if not done.success:  # the default's levels, from the built guess
            options = {**options, "method": "broyden"}
            fallback = solve_periodic(model, timing, duration, free_params=free, schedules=schedules, guess=guess, **options)
            evaluations += fallback.evaluations
            n_jac += fallback.jacobians
            attempts += fallback.attempts
            runs += fallback.runs
            done = replace(fallback, message=f"{fallback.message} (homotopy: method='consistent' did not, {done.message})")
            best = done
    elif base != free:
        steady = attempt(model, base, schedules, guess)
        if steady.success:
            s = steady.solution
            refined = attempt(s.model, free, REFINE_SCHEDULES, guess=(s.state0, s.schedule))
            done = refined if refined.success else replace(
                steady, message=f"converged (steady orbit: freeing the swing stiffnesses did not, {refined.message})")
    if done is None:
        done = attempt(model, free, schedules, guess)
    out = done if done.success else best
    assert out is not None
    if nearest and out.success:
        sol = out.solution
        space = pack(sol.model.with_params(sol.model.params.with_vary(sol.model.params, False).with_vary(free, True)),
                     sol.state0, sol.schedule, free_state=DEFAULT_FREE_STATE)
        scale = np.array([space[n].scale for n in space.varying()])
        near = attempt(model, free, [()], guess, sqp_start=space.as_vector(scaled=False) / scale, method="sqp")
        out = near if near.success else replace(out, message=f"converged (homotopy's orbit: the SQP did not, {near.message})")
    return replace(out, evaluations=evaluations, jacobians=n_jac, attempts=attempts, runs=runs,
                   seconds=time.perf_counter() - t0)


def periodic_functions(model: Model, timing: Sequence[float], duration: float, *,
                       free_params: Sequence[str] = DEFAULT_FREE, guess: tuple[State, Schedule] | None = None,
                       force_mean: float | None = None, engine: Engine | None = None, jacobian: str = "exact",
                       jacobian_tol: float = 1e-10, stage_tol: float | None = None) -> SimpleNamespace:
    """The unknowns and functions :func:`solve_periodic_once` solves with (for it and for tests).

    Returns a namespace: ``x0, lo, hi`` (the scaled decision vector of ``model`` with only
    ``free_params`` free, the state but ``x`` and ``dz``, and the events; its bounds), ``resid(x)``
    (:data:`SOLVER_RESIDUALS`), ``template_terms(x, w)``, ``jac(x)`` and ``template_jac(x, w)``
    (their exact Jacobians; None with ``jacobian="fd"`` or an engine without derivatives),
    ``split(x)`` (the model, state and schedule of ``x``), ``count`` (simulations), ``jac_count``
    (exact Jacobians), ``engine``, ``model``, ``dmap`` (the decision map), ``chain`` (its
    :class:`~sledmj.solvers.chain.DecisionChain`; None without exact Jacobians) and ``jacobian_tol``.
    """
    target = np.asarray(timing, dtype=float)
    fast = engine or AnalyticEngine(dense=False, rtol=1e-12, atol=1e-12)
    require(fast, mode="prescribed")
    params = model.params.with_vary(model.params, False).with_vary(free_params, True)
    model = model.with_params(params)
    state0, schedule = guess if guess is not None else initial_guess(model, target, duration, force_mean=force_mean)
    space = pack(model, state0, schedule, free_state=DEFAULT_FREE_STATE)
    lo, hi = space.bounds(scaled=True)
    x0 = np.clip(space.as_vector(scaled=True), lo + 1e-9, hi - 1e-9)
    count = [0]
    jac_count = [0]
    dmap = DecisionMap(space, 1)
    runner = fast.prepare(model)

    def split(x: np.ndarray) -> tuple[Model, State, Schedule]:
        return unpack(dmap.to_parameters(x), model, 1)

    def resid(x: np.ndarray, runner=runner) -> np.ndarray:
        count[0] += 1
        values, y0, table = dmap.arrays(x)
        tr = runner.simulate(values, y0, 1, table)
        return tr.residuals[0, SOLVER_RESIDUALS] if tr.success else np.full(SOLVER_RESIDUALS.size, 1e3)

    coarse_runner = (fast.with_tolerance(stage_tol, stage_tol).prepare(model)
                     if stage_tol is not None and fast.capabilities.tolerance else runner)

    def resid_stage(x: np.ndarray) -> np.ndarray:
        return resid(x, coarse_runner)

    last: dict = {}  # the solvers ask for the template terms, and their Jacobian, where they just simulated

    def events_table(x: np.ndarray) -> np.ndarray:
        key = np.asarray(x, dtype=float).tobytes()
        if last.get("x") != key:
            last["x"], last["table"] = key, dmap.arrays(x)[2]
        return last["table"]

    def template_terms(x: np.ndarray, w: float) -> np.ndarray:
        table = events_table(x)
        T = table[0, T_STRIDE]
        tv = (np.mod(table[0, :N_EVENTS], T) / T)[list(ANAT_FROM_MODEL)]
        dt = (tv - target + 0.5) % 1.0 - 0.5
        return np.concatenate([w * dt, [w * (T - duration) / duration]])

    jac = template_jac = chain = None
    if jacobian == "exact" and fast.capabilities.derivatives:
        jeng = fast.with_tolerance(jacobian_tol, jacobian_tol) if fast.capabilities.tolerance else fast
        jrunner = jeng.prepare(model)
        chain = DecisionChain(dmap.names, dmap.scale, tuple(model.params), 1, ties=None)
        ev_rows = chain.event_rows()
        lo_u, hi_u = dmap.lower, dmap.upper

        def jac(x: np.ndarray) -> np.ndarray:
            jac_count[0] += 1
            values, y0, table = dmap.arrays(x)
            try:
                jj = jacobians(jrunner, values, y0, 1, table)
            except (ValueError, ZeroDivisionError, FloatingPointError):
                jj = None
            if jj is None or not np.all(np.isfinite(jj.dres_dp)) or jj.status in _FAILED_STATUS:
                return fd_jacobian(resid, x, resid(x), lo, hi, 1e-7)  # a stride that failed: no derivative
            inside = DecisionChain.mask(np.asarray(x) * dmap.scale, lo_u, hi_u)
            return residual_jacobian(jj, chain, SOLVER_RESIDUALS) * inside

        def template_jac(x: np.ndarray, w: float) -> np.ndarray:
            key = (np.asarray(x, dtype=float).tobytes(), w)
            if last.get("jx") == key:  # a rejected step: same iterate
                return last["jac"]
            table = events_table(x)
            T = table[0, T_STRIDE]
            ev = table[0, :N_EVENTS]
            inside = DecisionChain.mask(np.asarray(x) * dmap.scale, lo_u, hi_u)
            d_ev = ev_rows[:N_EVENTS] / T - np.outer(ev / T**2, ev_rows[T_STRIDE])  # d(mod(ev, T) / T)
            out = np.vstack([w * d_ev[list(ANAT_FROM_MODEL)], w * ev_rows[T_STRIDE] / duration]) * inside
            out.setflags(write=False)
            last["jx"], last["jac"] = key, out
            return out

    return SimpleNamespace(engine=fast, model=model, x0=x0, lo=lo, hi=hi, count=count, jac_count=jac_count,
                           split=split, resid=resid,
                           resid_stage=resid_stage,
                           template_terms=template_terms, jac=jac, template_jac=template_jac, dmap=dmap,
                           chain=chain, jacobian_tol=jacobian_tol)


def solve_periodic_once(
    model: Model,
    timing: Sequence[float],
    duration: float,
    *,
    free_params: Sequence[str] | None = None,
    force_mean: float | None = None,
    guess: tuple[State, Schedule] | None = None,
    template_weights: Sequence[float] = (1.0, 0.3),
    tol: float = 1e-9,
    max_newton: int = 25,
    stage_iterations: int = 60,
    stage_jacobians: int = 6,
    newton_jacobians: int = 12,
    stage_ftol: float = 1e-10,
    method: str | None = None,
    jacobian: str = "exact",
    jacobian_tol: float = 1e-10,
    refresh: bool = False,
    stage_tol: float | None = None,
    engine: Engine | None = None,
    name: str = "",
    sqp_start: np.ndarray | None = None,
    polish_steps: int = 6,
) -> PeriodicResult:
    """A periodic stride near the template ``timing`` (anatomical, stride fractions) and ``duration``.

    The initial apex state and events come from :func:`initial_guess` unless ``guess`` is given;
    ``free_params`` (default :data:`DEFAULT_FREE`) are freed alongside them; every other model
    parameter is held. Success means ``|R| <= tol`` and a touchdown order of the same gallop as
    the template.

    ``method=None`` (default): :func:`default_method` (``"consistent"`` with exact Jacobians, else
    ``"broyden"``). ``method="broyden"``: the homotopy stages and Newton steps of :mod:`sledmj.solvers`,
    Jacobians rebuilt only when a step fails. ``method="trf"``: each stage by
    ``scipy.optimize.least_squares`` (trust-region reflective, a fresh finite-difference Jacobian
    every iteration, at most ``stage_iterations`` evaluations per stage), then Newton steps with a
    fresh Jacobian whenever one stalls: 3-7x the simulations, and each stage ends nearer its
    minimum, which makes it the fits' cold start (:func:`sledmj.fit.coldstart.cold_start`).

    ``jacobian="exact"`` (default): every Jacobian of the residuals is the exact one, from the
    engine's stride sensitivities (:func:`sledmj.engines.base.jacobians`, at ``jacobian_tol``;
    chained to the scaled decision vector by :class:`sledmj.solvers.chain.DecisionChain`).
    ``method="trf"`` takes it at every iteration; ``method="broyden"`` takes it wherever the
    finite-difference path would rebuild one, with Broyden updates in between (``refresh=False``,
    the default: measured in ``benchmarks/bench_analytic.py``, about half the time of a fresh
    exact Jacobian at every accepted iterate, ``refresh=True``, which also lands on other
    gallops' orbits more often from these guesses). ``stage_tol``: tolerance of the homotopy
    stages' simulations (None: the engine's; Newton always at the engine's).
    ``jacobian="fd"``: forward differences (Broyden-updated with ``method="broyden"``), the path
    of before, and of an engine without derivatives, which falls back to it.

    ``engine`` (default: the analytic one at 1e-12, without dense output) must support the
    prescribed mode (:class:`~sledmj.errors.UnsupportedError` otherwise).
    ``method="sqp"``: the homotopy of ``"broyden"``, then from its orbit (or from ``sqp_start``,
    a scaled decision vector of this problem, without the homotopy) the constrained least
    squares ``min |timing - template|^2 + prox^2 |x - x0|^2 s.t. R = 0`` with a stance floor
    (:mod:`sledmj.solvers.nearest`; exact Jacobians only; measured in docs/performance.md
    "Periodic solve"). ``method="consistent"``: no homotopy; the built guess's swing legs made
    consistent, exact Newton, a short polish towards the orbit nearest the template
    (:mod:`sledmj.solvers.consistent`; exact Jacobians only; with :func:`solve_periodic`, one
    level with every parameter of ``free_params`` free, the default's levels if it fails);
    ``polish_steps``: its polish's steps (more: nearer the template, slower).
    """
    if free_params is None:
        free_params = DEFAULT_FREE
    if method is None:
        method = default_method(jacobian, engine)
    t0 = time.perf_counter()
    if jacobian not in ("exact", "fd"):
        raise ValueError(f"jacobian must be 'exact' or 'fd', got {jacobian!r}")
    target = np.asarray(timing, dtype=float)
    target_gait = gait_of_timing(target)
    pf = periodic_functions(model, target, duration, free_params=free_params, guess=guess, force_mean=force_mean,
                            engine=engine, jacobian=jacobian, jacobian_tol=jacobian_tol, stage_tol=stage_tol)
    fast, model, x0, lo, hi, count = pf.engine, pf.model, pf.x0, pf.lo, pf.hi, pf.count
    split, resid, template_terms, jac, template_jac = pf.split, pf.resid, pf.template_terms, pf.jac, pf.template_jac

    if method == "trf":
        x, history = _trf_homotopy(resid, template_terms, x0, lo, hi, template_weights, stage_iterations,
                                   max_newton, tol, jac=jac, template_jac=template_jac)
    elif method == "sqp" and sqp_start is not None:
        x, history = np.clip(np.asarray(sqp_start, dtype=float), lo, hi), []
    elif method == "consistent":
        cs = consistent_periodic(pf, target, duration, tol=tol, max_newton=max_newton, polish_steps=polish_steps)
        x, history = cs.x, cs.history
    elif method in ("broyden", "sqp"):
        x, J, r = x0, None, None
        for w in template_weights:  # homotopy: from the template towards the nearest periodic orbit
            tj = None if template_jac is None else (lambda z, w=w: template_jac(z, w))
            st = levenberg_marquardt(pf.resid_stage, x, lo, hi, extra=lambda z, w=w: template_terms(z, w), jac0=J, f0=r,
                                     extra_jac=tj,
                                     max_iter=stage_iterations, max_jac=stage_jacobians, jac=jac, ftol=stage_ftol, refresh=refresh,
                                     xtol=stage_ftol)
            x, J, r = st.x, st.jac, st.fun
        if stage_tol is not None:
            r = resid(x)  # Newton at the solver's own tolerance
        history = [float(np.linalg.norm(r))]
        # R = 0 from the last stage's Jacobian: Gauss-Newton minimum-norm steps, else damped steps
        nw = newton_min_norm(resid, x, lo, hi, tol=0.3 * tol, jac0=J, f0=r, max_iter=max_newton,
                             max_jac=newton_jacobians, jac=jac, refresh=refresh)
        history.append(float(nw.cost))
        if not nw.success:
            nw2 = levenberg_marquardt(resid, x, lo, hi, jac0=J, f0=r, max_iter=4 * max_newton, max_jac=8,
                                      lam0=1e-6, ftol=0.0, xtol=0.0, f_target=0.3 * tol, marquardt=False, jac=jac, refresh=refresh)
            history.append(float(np.linalg.norm(nw2.fun)))
            nw = nw2 if np.linalg.norm(nw2.fun) < nw.cost else nw
        x = nw.x
    else:
        raise ValueError(f"method must be 'broyden', 'trf', 'sqp' or 'consistent', got {method!r}")
    sqp_note = f" ({cs.message})" if method == "consistent" else ""
    if method == "sqp":  # from the homotopy's orbit (or sqp_start) to the orbit nearest the template
        x, more, sq = sqp_periodic(pf, target, duration, tol=tol, start=x)
        history += more
        sqp_note = f" (SQP: {sq.message}, stationarity {sq.stationarity:.1e}, {sq.iterations} iterations)"
    m, s, sch = split(x)
    tv = sch.normalised_timing()[0]
    gait = gait_of_timing(tv)
    rn = float(np.linalg.norm(periodic_residuals(m, s, sch, fast)))  # all active residuals
    duty = np.mod(tv[list(TIMING_LO)] - tv[list(TIMING_TD)], 1.0)  # per limb
    duty_target = np.mod(target[list(TIMING_LO)] - target[list(TIMING_TD)], 1.0)
    short = [LIMBS[j] for j in range(4) if duty[j] < 0.5 * duty_target[j]]
    ok = rn <= tol and (gait == target_gait or target_gait == "other") and not short
    other_events = False
    if ok and method == "consistent":  # its Newton steps see no path constraint: the forward run must agree
        fwd = fast.simulate(m, s, 1)
        other_events = not (fwd.success and np.allclose(fwd.events, sch.as_array(), atol=1e-6 * sch.durations[0]))
        ok = not other_events
    if ok:
        msg = "converged"
    elif rn > tol:
        msg = f"residual norm {rn:.2e} > {tol:.0e}"
    elif short:
        msg = f"degenerate stance of {', '.join(short)} (duty factor under half the template's)"
    elif other_events:
        msg = "the forward (event-driven) run of the orbit takes other events"
    else:
        msg = f"converged to a {gait} stride, not {target_gait}"
    msg += sqp_note
    sol = Solution(m, s, 1, sch, name=name, meta={"source": "sledmj.solvers.periodic.solve_periodic", "free_params": list(free_params)})
    return PeriodicResult(
        solution=sol, residual_norm=rn, success=ok, message=msg, gait=gait, target_gait=target_gait,
        timing_rms=float(np.sqrt(np.mean(((tv - target + 0.5) % 1.0 - 0.5) ** 2))),
        duration_error=float(sch.durations[0] - duration), evaluations=count[0],
        seconds=time.perf_counter() - t0, history=history, jacobians=pf.jac_count[0],
    )
