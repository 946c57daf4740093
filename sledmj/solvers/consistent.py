"""``method="consistent"`` of :func:`sledmj.solvers.periodic.solve_periodic_once`: the built guess
made consistent, exact Newton to ``R = 0``, then a few steps towards the orbit nearest the template.

On the functions of :func:`sledmj.solvers.periodic.periodic_functions` (exact Jacobians only):

1. **The swing legs made consistent** (:func:`consistent_swing`). At the built guess most of
   ``|R|`` (2-5) is the swing legs' periodicity: :func:`~sledmj.solvers.guess.initial_guess`
   puts each swing leg on half a cosine, which the swing spring does not follow, so the legs'
   angle rates miss their start by 1-3 rad/s. The leg angles and rates at the apex and the
   swing stiffnesses (pre and post liftoff) are solved, every other unknown held, for the eight
   leg-angle periodicity rows alone: a square system (8 x 16 least squares, minimum-norm), whose
   rows hardly see the body, so a few Gauss-Newton steps bring ``|R|`` to ~0.45 with the events,
   body state and leg/torso parameters still the guess's.
2. **Newton** on all of ``R`` from there (:func:`transversal_newton`): minimum-norm
   Gauss-Newton steps with exact Jacobians, every touchdown held transversal (the foot comes
   down onto the ground at ``v_i <= -v_max``, :func:`touchdown_states`, a linearised
   inequality). Without that bound the nearest zero of ``R`` has, on five of the six gallops,
   a fore foot that rises from below the ground to touch down: ``R`` (the foot height at the
   event) cannot tell that from a landing, the forward (event-driven) run can (it never arms
   that touchdown), so the orbit is no gallop. From the raw guess the direct Newton collapses a
   stance instead; from the consistent guess every stance keeps 0.96-1.01 of the template's duty
   factor.
3. **A polish towards the orbit nearest the template** (:func:`polish`): feasible Gauss-Newton
   SQP steps on ``min 1/2 |t|^2 + 1/2 prox^2 |x - x_g|^2 s.t. R = 0`` (``t`` the template terms
   at weight 1, ``x_g`` the built guess) with the stance floor and the touchdown bound, as
   :func:`sledmj.solvers.sqp.nearest_on_manifold`, but with a trust radius and each trial point
   brought back onto ``R = 0`` by chord steps with the Jacobian of the current iterate,
   Broyden-updated (strides only; one exact sensitivity run per trial point). A fixed small number of steps (6): it
   lowers the timing distance, it does not converge to the minimiser (Gauss-Newton's linear rate,
   docs/performance.md, "Periodic solve"); then Newton to ``|R| <= 0.3 tol``.

The touchdown states come from the analytic engine's sensitivities
(:func:`sledmj.engines.analytic.sensitivity.stride_jacobians` with ``states_on_grid``, at
``pf.jacobian_tol``): the method needs the analytic engine. Every number is measured in
docs/performance.md, "Periodic solve".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from sledmj.engines.analytic.sensitivity import stride_jacobians
from sledmj.model.layout import ALPHA, DALPHA, DPITCH, DZ, PITCH, RESIDUAL_NAMES, SOLVER_RESIDUALS, T_STRIDE, TD
from sledmj.model.legs import IS_HIND
from sledmj.solvers.chain import FAILED_STATUS, DecisionChain, residual_jacobian
from sledmj.solvers.nearest import stance_floor
from sledmj.solvers.sqp import kkt_step
from sledmj.solvers.steps import _broyden, newton_min_norm

#: the solver residuals of the swing legs' periodicity (angle and rate of each leg)
LEG_ROWS: tuple[int, ...] = tuple(i for i, k in enumerate(SOLVER_RESIDUALS)
                                  if RESIDUAL_NAMES[k].startswith(("alpha_", "dalpha_")))


@dataclass
class ConsistentResult:
    """Outcome of :func:`consistent_periodic`: ``x`` (scaled decision vector), ``fun`` (``R(x)``),
    ``history`` (``|R|`` at the guess, after step 1, after Newton, after the polish), ``message``,
    ``polish_steps`` (accepted polish steps) and ``timing`` (``|t|`` before and after the polish)."""

    x: np.ndarray
    fun: np.ndarray
    history: list[float]
    message: str
    polish_steps: int
    timing: tuple[float, float]


def touchdown_states(pf, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What happens at each leg's touchdown, with derivatives in the scaled decision vector of
    ``pf``, from one exact sensitivity run (the state on a grid at the touchdown times, whose own
    derivative is the state's rate there,
    :func:`sledmj.engines.analytic.sensitivity.stride_jacobians`):

    * ``psi`` (4) and ``dpsi`` (4 x n): the leg's angle from the vertical ``alpha_i + theta``
      just before touchdown;
    * ``v`` (4) and ``dv`` (4 x n): the foot's vertical velocity then (rest-length foot,
      ``d/dt (h_i - l cos psi_i) = z' + s_i l_i cos(theta) theta' + l sin(psi_i) psi_i'``): a
      touchdown the forward (event-driven) mode takes needs ``v < 0`` (the foot comes down
      onto the ground; ``v > 0`` is a foot rising from below it);
    * ``J``: the Jacobian of ``R`` (the same run).
    """
    model, state, schedule = pf.split(x)
    T = float(schedule.durations[0])
    raw = np.asarray(schedule.events[0], dtype=float)
    times = np.array([np.mod(raw[TD[i]], T) for i in range(4)])
    jj = stride_jacobians(model, state, 1, schedule, rtol=pf.jacobian_tol, atol=pf.jacobian_tol, grid=times,
                          states_on_grid=True)
    pf.jac_count[0] += 1
    if jj.status in FAILED_STATUS or jj.grid_state is None or not np.all(np.isfinite(jj.dres_dp)):
        raise FloatingPointError(f"no derivative at the touchdowns ({jj.message})")
    chain = pf.chain
    ev_rows = chain.event_rows()
    inside = DecisionChain.mask(np.asarray(x) * pf.dmap.scale, pf.dmap.lower, pf.dmap.upper)
    names = list(pf.dmap.names)
    l, l_b = model.params.value("l"), model.params.value("l_b")
    col_l = names.index("l") if "l" in names else None
    col_lb = names.index("l_b") if "l_b" in names else None
    psi, v = np.empty(4), np.empty(4)
    dpsi, dv = np.empty((4, x.size)), np.empty((4, x.size))
    for i in range(4):
        d_y = chain.apply(jj.dgrid_state_dy0[i], jj.dgrid_state_dp[i], jj.dgrid_state_dtau[i])  # at fixed time
        d_time = ev_rows[TD[i]] - np.floor(raw[TD[i]] / T) * ev_rows[T_STRIDE]  # the grid time is the event's
        d_y = d_y + np.outer(jj.grid_rate[i], d_time)
        y = jj.grid_state[i]
        side, arm = (-1.0, l_b) if IS_HIND[i] else (1.0, 1.0 - l_b)
        p, dp = y[ALPHA[i]] + y[PITCH], y[DALPHA[i]] + y[DPITCH]
        psi[i] = p
        dpsi[i] = (d_y[ALPHA[i]] + d_y[PITCH]) * inside
        v[i] = y[DZ] + side * arm * np.cos(y[PITCH]) * y[DPITCH] + l * np.sin(p) * dp
        g = (d_y[DZ] + side * arm * (np.cos(y[PITCH]) * d_y[DPITCH] - np.sin(y[PITCH]) * y[DPITCH] * d_y[PITCH])
             + l * np.cos(p) * dp * (d_y[ALPHA[i]] + d_y[PITCH]) + l * np.sin(p) * (d_y[DALPHA[i]] + d_y[DPITCH]))
        if col_l is not None:
            g[col_l] += np.sin(p) * dp * pf.dmap.scale[col_l]
        if col_lb is not None:
            g[col_lb] += side * (1.0 if IS_HIND[i] else -1.0) * np.cos(y[PITCH]) * y[DPITCH] * pf.dmap.scale[col_lb]
        dv[i] = g * inside
    J = residual_jacobian(jj, chain, SOLVER_RESIDUALS) * inside
    return psi, dpsi, v, dv, J


def consistent_swing(pf, x: np.ndarray, r: np.ndarray, iterations: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Step 1 of the module doc: Gauss-Newton on the leg-periodicity rows of ``R`` in the leg
    angles, leg rates and swing stiffnesses that ``pf`` frees (the rest held; minimum-norm
    steps). Returns the point and ``R`` there; a step that raises ``|R|`` ends it (the point
    before is kept)."""
    names = list(pf.dmap.names)
    cols = [j for j, n in enumerate(names)
            if n.startswith(("state.alpha_", "state.dalpha_", "k_pre_", "k_swing_"))]
    rows = list(LEG_ROWS)
    if not cols:
        return x, r
    for _ in range(iterations):
        s = np.zeros_like(x)
        s[cols] = np.linalg.lstsq(pf.jac(x)[np.ix_(rows, cols)], -r[rows], rcond=1e-12)[0]
        xn = np.clip(x + s, pf.lo, pf.hi)
        rn = pf.resid(xn)
        if not np.all(np.isfinite(rn)) or np.linalg.norm(rn) >= np.linalg.norm(r):
            break
        x, r = xn, rn
    return x, r


def transversal_newton(pf, x: np.ndarray, r: np.ndarray, *, tol: float, v_max: float, max_iter: int = 25,
                       chord_below: float = 1e-3, lin: tuple | None = None) -> tuple[np.ndarray, np.ndarray, bool, str, tuple]:
    """Step 2 of the module doc: minimum-norm Newton steps on ``R`` (exact Jacobians) with every
    touchdown kept transversal, ``v_i <= -v_max`` (:func:`touchdown_states`, linearised; a step
    that would cross is solved with the crossing rows held on the bound,
    :func:`sledmj.solvers.sqp.kkt_step`). A step is halved (at most 4 times) until ``|R|``
    falls (or is below 1e-4: near ``R = 0`` a step along it that restores a touchdown may raise
    ``|R|`` a little, the next step takes it back). Below ``|R| = chord_below`` the last exact
    Jacobian is kept (chord steps, one stride each, the touchdowns' velocities predicted by their
    linearisation) while each step at least halves ``|R|``; ``lin`` (``(x_j, v, dv, J)`` of
    :func:`touchdown_states` at a point ``x_j`` near ``x``) starts them with a kept one. Returns
    the point, ``R``, success (``|R| <= tol`` and every touchdown transversal), a message and the
    last linearisation."""
    lo, hi = pf.lo, pf.hi
    eye = np.eye(x.size)
    zero = np.zeros(x.size)
    norm = float(np.linalg.norm(r))
    # (x, v, dv, J) of the last exact sensitivity run
    for it in range(max_iter):
        if lin is None:
            try:
                _, _, v, dv, J = touchdown_states(pf, x)
            except FloatingPointError as exc:
                return x, r, False, str(exc), None
            lin = (x, v, dv, J)
        xj, vj, dv, J = lin
        v = vj + dv @ (x - xj)
        if norm <= tol and np.all(v <= -v_max * (1 - 1e-6)):
            return x, r, True, f"converged ({it} steps)", lin
        s = kkt_step(eye, zero, J, r, x, lo, hi, -dv, -(v + v_max))[0]
        chord = xj is not x
        a = 1.0
        for _ in range(1 if chord else 5):
            xn = np.clip(x + a * s, lo, hi)
            rn = pf.resid(xn)
            nn = float(np.linalg.norm(rn))
            if np.isfinite(nn) and (nn < (0.5 if chord else 1.0) * norm or (not chord and nn < 1e-4)):
                break
            a *= 0.5
        else:
            if chord:  # the kept Jacobian misled: a fresh one at x
                lin = None
                continue
            return x, r, False, f"line search failed (|R| {norm:.1e})", lin
        x, r, norm = xn, rn, nn
        if norm > chord_below:
            lin = None
    return x, r, False, f"iteration limit (|R| {norm:.1e})", lin


def polish(pf, x: np.ndarray, r: np.ndarray, target: Sequence[float], duration: float, *,
           x_ref: np.ndarray, prox: float, steps: int, v_max: float, duty_floor: float = 0.5,
           chord: int = 8, chord_tol: float = 1e-6, rescue: float = 1e-2,
           lam: float = 1e-2, radius0: float = 1.0, broyden: bool = True, rescue_steps: int = 2,
           lin: tuple | None = None) -> tuple[np.ndarray, np.ndarray, int, tuple]:
    """Step 3 of the module doc from a point ``x`` on ``R = 0`` (``r = R(x)``): ``steps`` KKT
    steps of the damped Gauss-Newton model (``lam`` times the largest diagonal entry of ``A^T A``
    on the diagonal, :func:`sledmj.solvers.sqp.kkt_step`) with the inequalities linearised: every
    stance at least ``duty_floor`` of the template's duty factor, every touchdown transversal
    (``v_i <= -v_max``, :func:`touchdown_states`). Each step is cut to a trust radius (from
    ``radius0`` in the scaled decision vector: halved below the step on a rejection, times 1.5
    after an accepted full-radius step), its trial point brought back to ``|R| <= chord_tol`` by
    at most ``chord`` minimum-norm steps with the Jacobian of ``x``, Broyden-updated by each
    (``broyden``; a step that does not halve ``|R|`` ends them; then at most ``rescue_steps``
    exact Newton steps where ``|R| <= rescue``) and accepted
    when the objective fell and no inequality went below its bound (or below where it was).
    One exact sensitivity run per trial point (its Jacobian and touchdowns); ``lin`` (as
    :func:`transversal_newton`'s) stands in for the run at ``x``. Returns the point (``|R| <=
    chord_tol``: the caller finishes with Newton), ``R`` there, the steps accepted and the
    linearisation at the point."""
    floor = stance_floor(pf, target, duration, duty_floor)
    lo, hi = pf.lo, pf.hi
    eye = np.eye(x.size)

    def objective(z: np.ndarray) -> float:
        t = pf.template_terms(z, 1.0)
        return 0.5 * float(t @ t) + 0.5 * prox**2 * float((z - x_ref) @ (z - x_ref))

    def inequalities(z: np.ndarray, near: tuple | None = None) -> tuple[np.ndarray, np.ndarray, tuple]:
        c, C = floor(z)
        if near is None:
            _, _, v, dv, Jz = touchdown_states(pf, z)
            near = (z, v, dv, Jz)
        zj, vj, dv, _ = near
        v = vj + dv @ (z - zj)
        return np.concatenate([c, -(v + v_max)]), np.vstack([C, -dv]), near

    f = objective(x)
    c, C, lin = inequalities(x, lin)
    J = lin[3]
    radius = radius0
    accepted = 0
    for _ in range(steps):
        A = pf.template_jac(x, 1.0)
        t = pf.template_terms(x, 1.0)
        AtA = A.T @ A
        scale = max(float(np.max(np.diag(AtA))), 1e-300)
        s = kkt_step(AtA + prox**2 * eye + lam * scale * eye, A.T @ t + prox**2 * (x - x_ref), J, r, x, lo, hi, C, c)[0]
        size = float(np.linalg.norm(s))
        if size > radius:  # R = 0 curves away from its tangent: a trust radius on the step
            s *= radius / size
        xs = np.clip(x + s, lo, hi)
        rs = pf.resid(xs)
        Jb = J.copy()
        for _ in range(chord):  # back onto R = 0: the Jacobian of x, Broyden-updated (strides only)
            if not np.all(np.isfinite(rs)) or np.linalg.norm(rs) <= chord_tol:
                break
            xn = np.clip(xs + np.linalg.lstsq(Jb, -rs, rcond=1e-12)[0], lo, hi)
            rn = pf.resid(xn)
            if broyden:
                _broyden(Jb, xn - xs, rn - rs)
            if not np.linalg.norm(rn) < 0.5 * np.linalg.norm(rs):
                break
            xs, rs = xn, rn
        if np.all(np.isfinite(rs)) and chord_tol < np.linalg.norm(rs) <= rescue:  # near: Newton proper
            nw = newton_min_norm(pf.resid, xs, lo, hi, tol=chord_tol, f0=rs, max_iter=rescue_steps, jac=pf.jac)
            xs, rs = nw.x, nw.fun
        ok = bool(np.all(np.isfinite(rs))) and np.linalg.norm(rs) <= chord_tol
        fs = objective(xs) if ok else np.inf
        ok = ok and fs < f
        if ok:
            try:
                cs, Cs, lin_s = inequalities(xs)
            except FloatingPointError:
                ok = False
            else:
                ok = bool(np.all(cs >= np.minimum(0.0, c)))
        if not ok:
            radius = 0.5 * min(radius, size)
            continue
        x, r, f, c, C, lin = xs, rs, fs, cs, Cs, lin_s
        J = lin[3]
        accepted += 1
        if size >= radius:
            radius *= 1.5
    return x, r, accepted, lin


def consistent_periodic(pf, target: Sequence[float], duration: float, *, tol: float, max_newton: int = 25,
                        swing_iterations: int = 4, polish_steps: int = 6, prox: float = 1e-3, v_max: float = 0.2,
                        duty_floor: float = 0.5, lam: float = 1e-2, reuse: bool = True) -> ConsistentResult:
    """The three steps of the module doc from ``pf.x0``; ``tol`` bounds ``|R|`` (the Newton steps
    aim at ``0.3 tol``); ``v_max``: the touchdowns' least downward foot speed (model units);
    ``polish_steps=0`` stops after Newton."""
    if pf.jac is None or getattr(pf, "chain", None) is None:
        raise ValueError("method='consistent' needs exact Jacobians (jacobian='exact' and an engine with derivatives)")
    x0 = np.asarray(pf.x0, dtype=float)
    r = pf.resid(x0)
    history = [float(np.linalg.norm(r))]
    x, r = consistent_swing(pf, x0, r, swing_iterations)
    history.append(float(np.linalg.norm(r)))
    x, r, ok, message, lin = transversal_newton(pf, x, r, tol=0.3 * tol, v_max=v_max, max_iter=max_newton)
    history.append(float(np.linalg.norm(r)))
    t0 = float(np.linalg.norm(pf.template_terms(x, 1.0)))
    done = 0
    if ok and polish_steps > 0:
        xp, rp, done, lin = polish(pf, x, r, target, duration, x_ref=x0, prox=prox, steps=polish_steps, v_max=v_max,
                                   duty_floor=duty_floor, lam=lam, lin=lin if reuse else None)
        fin = True
        if np.linalg.norm(rp) > 0.3 * tol:  # Newton (touchdowns held transversal), from the polish's Jacobian
            xp, rp, fin, _, _ = transversal_newton(pf, xp, rp, tol=0.3 * tol, v_max=v_max, max_iter=max_newton,
                                                   lin=lin if reuse else None)
        if fin:
            x, r = xp, rp
        else:  # Newton's point (the polish's did not get back onto R = 0)
            done = 0
        history.append(float(np.linalg.norm(r)))
    t1 = float(np.linalg.norm(pf.template_terms(x, 1.0)))
    message = f"Newton: {message}, polish: {done} of {polish_steps} steps"
    return ConsistentResult(x=x, fun=r, history=history, message=message, polish_steps=done, timing=(t0, t1))
