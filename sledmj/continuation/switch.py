"""Switching onto the period-doubled (two-stride) branch at a period doubling (``docs/continuation.md`` 5).

At a period doubling of the one-stride branch found by :func:`sledmj.continuation.branch.run_branch`:

1. the crossing is refined on the one-stride branch to where ``det(M + I) = 0`` (``M`` the
   monodromy: a real multiplier exactly at -1; the branch's own detector stops at a band of
   1e-3), by the Illinois method along the arclength, each trial corrected onto the branch;
2. the orbit there is lifted to the two-stride system (:class:`~sledmj.continuation.doubled.GallopStrides`,
   both strides alike), where it is a branch point: the Jacobian's kernel is two-dimensional,
   the lifted tangent and the doubled branch's direction (``lam`` held), which
   :func:`~sledmj.continuation.nstride.pitchfork_direction` returns; its state part is the
   multiplier's eigenvector (checked: ``eigenvector_alignment``);
3. a first point is corrected off the branch point along that direction (:func:`~sledmj.continuation.nstride.seed`)
   and the doubled branch is continued from it with the same pseudo-arclength machinery, which
   lands on the continued parameter's bounds and ends there naming the bound, as a one-stride
   branch does.

Files under ``out``: ``point_NNN.json`` (two-stride solution files) and ``branch.json``, atomic and
resumable as for a one-stride branch.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np
from scipy.optimize import brentq

from sledmj.atomic import atomic_write_json
from sledmj.continuation.arclength import Branch, Inspection, Point, Settings, continue_branch, correct, tangent
from sledmj.continuation.branch import (FORMAT, failure_cause, fingerprint, load_checkpoint, make_system, multiplier_tests,
                                       parameter_bounds)
from sledmj.continuation.doubled import GallopStrides, amplitude, apex_states, check_strides, edge_event, floquet_n, gaits_of
from sledmj.continuation.gallop import FREE_STATE, GallopSystem, STATE_SCALE
from sledmj.continuation.nstride import pitchfork_direction, seed
from sledmj.io.solution import Solution
from sledmj.model import layout as L
from sledmj.stability.floquet import floquet

#: A doubled branch whose strides come closer than this fraction of the first point's amplitude
#: has come back to the one-stride branch (at another period doubling).
RETURN_FRACTION = 0.25


def flip_test(system: GallopSystem, u: np.ndarray) -> tuple[float, np.ndarray]:
    """(``det(M + I)``, the monodromy ``M``) of the one-stride orbit ``u`` (exact multipliers)."""
    sol = system.solution_at(u)
    M = floquet(sol.model, sol.state0, engine=system.engine).monodromy
    return float(np.linalg.det(M + np.eye(len(M)))), M


def refine_period_doubling(system: GallopSystem, u: np.ndarray, t: np.ndarray, ds: float, settings: Settings,
                           *, tol: float = 1e-9, max_iter: int = 40) -> np.ndarray:
    """The one-stride orbit with a multiplier at -1 between ``u`` and the point ``ds`` further along ``t``."""
    F, J = system.residual, system.jacobian
    Ju = J(u)

    def at(s: float) -> tuple[np.ndarray, float]:
        v = u if s == 0.0 else correct(F, J, u + s * t, t, settings, J0=Ju)[0]
        if v is None:
            raise RuntimeError(f"the corrector failed at arclength {s:g} from the bracketing point")
        return v, flip_test(system, v)[0]

    seen: dict[float, np.ndarray] = {}

    def f(s: float) -> float:
        v, value = at(s)
        seen[s] = v
        return value

    fa, fb = f(0.0), f(ds)
    if np.sign(fa) == np.sign(fb):
        raise RuntimeError("det(M + I) does not change sign between the bracketing points")
    s = brentq(f, 0.0, ds, xtol=tol, maxiter=max_iter, disp=False)
    return seen[s] if s in seen else at(s)[0]


@dataclass
class StridesInspector:
    """Inspects each corrected n-stride point: every stride's gait, the event-driven run, the
    n-stride multipliers, and the strides' amplitude (the branch ends back at the period-1 branch)."""

    system: GallopStrides
    gait: str
    min_amplitude: float = 0.0

    def __call__(self, u: np.ndarray) -> Inspection:
        sol = self.system.solution_at(u)
        gaits = gaits_of(sol.schedule)
        other = [g for g in gaits if g != self.gait]
        if other:
            return Inspection(stop=f"footfall order changed ({self.gait} -> {'/'.join(gaits)})", info={"gait": gaits[0]})
        why, fwd = check_strides(sol, self.system.base.engine)
        if why:
            return Inspection(stop=why, info={"gait": self.gait})
        a = amplitude(apex_states(fwd, sol.n_strides))
        if a < self.min_amplitude:
            return Inspection(stop=f"returned to the period-1 branch (stride amplitude {a:.2e})", info={"gait": self.gait})
        try:
            mult, neutral, rho = floquet_n(sol)
        except RuntimeError as exc:
            return Inspection(stop=f"solver failure (return map: {exc})", info={"gait": self.gait})
        return Inspection(tests=multiplier_tests(mult, neutral),
                          info={"gait": self.gait, "spectral_radius": rho, "stable": rho < 1.0, "multipliers": mult,
                                "neutral": neutral, "amplitude": a,
                                "stride_times": sol.schedule.durations.tolist()})


def _point_doc(k: int, p: Point, system: GallopStrides) -> dict[str, Any]:
    info = p.inspection.info
    return {"value": system.lam(p.u), "solution": f"point_{k:03d}.json", "residual_norm": p.residual_norm,
            "spectral_radius": info.get("spectral_radius"), "stable": info.get("stable"), "gait": info.get("gait"),
            "strides": system.n, "amplitude": info.get("amplitude"), "stride_times": info.get("stride_times"),
            "u": p.u.tolist(), "tangent": p.tangent.tolist(), "ds": p.ds, "newton_iterations": p.newton_iterations}


def run_doubled(solution: Solution, param: str, lam_range: tuple[float, float], period1: dict[str, Any],
                event: int, out: str | Path, *, engine=None, settings: Settings = Settings(), method: str = "exact",
                log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Continue the two-stride branch born at ``period1["events"][event]`` (a period doubling of the
    one-stride branch document ``period1`` of ``solution`` in ``param``); returns its document."""
    ev = period1["events"][event]
    if ev["kind"] != "period_doubling":
        raise ValueError(f"event {event} of the branch is a {ev['kind']}, not a period doubling")
    out = Path(out)
    system = make_system(solution, param, period1.get("pinned", "t_stride"), method, engine)
    strides = GallopStrides(system, 2, method=method)
    gait = period1["gait"]
    inspector = StridesInspector(strides, gait)
    bounds = parameter_bounds(system)  # the two-stride lam is the one-stride lam (u[-1], same scale)
    fp = fingerprint(solution, f"{param}|doubled|{period1['fingerprint']}|{event}|{method}", lam_range, settings, bounds)
    path = out / "branch.json"
    old, start = load_checkpoint(path, fp, inspector, log)
    if old is not None:
        return old
    t0 = time.perf_counter()
    # 1. the period doubling, refined on the one-stride branch; its eigenvector
    i, j = ev["between"]
    p_i, p_j = period1["points"][i], period1["points"][j]
    u_pd = refine_period_doubling(system, np.array(p_i["u"]), np.array(p_i["tangent"]), float(p_j["ds"]), settings)
    _, M = flip_test(system, u_pd)
    mults, vecs = np.linalg.eig(M)
    kf = int(np.argmin(np.abs(mults + 1.0)))
    eigvec = np.real(vecs[:, kf]) / np.linalg.norm(np.real(vecs[:, kf]))
    # 2. the branch point in the two-stride system and the doubled branch's direction
    t1 = tangent(system.jacobian(u_pd), np.array(p_i["tangent"]))
    u_bp, t_lift = strides.lift(u_pd), strides.lift(t1, tangent=True)
    t_lift /= np.linalg.norm(t_lift)
    J2 = strides.jacobian(u_bp)
    phi = pitchfork_direction(J2, t_lift)
    k = len(FREE_STATE)
    if phi[k + 2 * L.N_EVENTS] < 0:  # of the two senses (the same orbit, its strides swapped): stride 0 the longer
        phi = -phi
    state_dir = phi[:k] * STATE_SCALE
    alignment = float(abs(state_dir @ eigvec) / np.linalg.norm(state_dir))
    origin = {"kind": "period_doubling", "event": event, "value": system.lam(u_pd),
              "multiplier": [float(mults[kf].real), float(mults[kf].imag)], "eigenvector_alignment": alignment,
              "u": u_bp.tolist(), "direction": phi.tolist()}
    log(f"period doubling refined to {param} = {system.lam(u_pd):.9g} (multiplier {mults[kf].real:.9f}); "
        f"doubled-branch direction against the -1 eigenvector: |cos| = {alignment:.6f}")

    def doc(branch: Branch, reason: str = "") -> dict[str, Any]:
        n = max(len(branch.points), 1)
        return {"format": FORMAT, "fingerprint": fp, "source": solution.name, "param": param, "range": list(lam_range),
                "gait": gait, "strides": 2, "energy_parameter": system.energy, "pinned": "period", "origin": origin,
                "bounds": {("upper" if b.side > 0 else "lower"): b.lam * system.param.scale for b in bounds},
                "points": [_point_doc(q, p, strides) for q, p in enumerate(branch.points)],
                "events": [{"kind": sp.kind, "value": strides.lam(sp.u), "between": list(sp.between),
                            "multipliers": _mult_doc((sp.inspection or inspector(sp.u)).info.get("multipliers"))}
                           for sp in branch.special],
                "reason": reason, "seconds_per_point": (time.perf_counter() - t0) / n, "evaluations": strides.evaluations}

    def on_point(p: Point, branch: Branch) -> None:
        q = len(branch.points) - 1
        strides.solution_at(p.u, name=f"{solution.name}-{param}-2x-{q:03d}").save(out / f"point_{q:03d}.json")
        atomic_write_json(path, doc(branch))
        log(f"doubled point {q}: {param} = {strides.lam(p.u):.6g}, amplitude {p.inspection.info.get('amplitude', float('nan')):.3g}, "
            f"rho {p.inspection.info.get('spectral_radius', float('nan')):.3f}")

    out.mkdir(parents=True, exist_ok=True)
    F, J = strides.residual, strides.jacobian
    if start is None:
        # 3. the first point off the branch point, then the branch from it
        ds = settings.ds
        u0 = None
        while u0 is None and ds >= settings.ds_min:
            u0 = seed(F, J, u_bp, phi, ds, settings)
            ins = inspector(u0) if u0 is not None else None
            if ins is None or ins.stop:
                u0, ds = None, 0.5 * ds
        if u0 is None:
            final = doc(Branch(), "solver failure (no doubled orbit found off the branch point)")
            atomic_write_json(path, final)
            return final
        inspector.min_amplitude = RETURN_FRACTION * ins.info["amplitude"]
        start = Branch()
        p0 = Point(u0, tangent(J(u0), phi), float(np.linalg.norm(F(u0))), ds, 0, ins)
        start.points.append(p0)
        on_point(p0, start)
    else:
        inspector.min_amplitude = RETURN_FRACTION * (start.points[0].inspection.info.get("amplitude") or 0.0)
    scaled = (lam_range[0] / system.param.scale, lam_range[1] / system.param.scale)
    branch = continue_branch(F, J, start.points[0].u, lam_range=scaled, settings=replace(settings), inspect=inspector,
                             on_point=on_point, start=start, bounds=bounds)
    reason = branch.reason
    if reason == "solver failure" and branch.points:
        edge = edge_event(strides.solution_at(branch.points[-1].u).schedule)
        if edge:
            reason = f"solver failure: {edge} reaches the stride's apex (an event crosses the section)"
        else:
            reason += failure_cause(strides, branch)
    final = doc(branch, reason)
    atomic_write_json(path, final)
    return final


def _mult_doc(mult) -> list[list[float]] | None:
    return None if mult is None else [[float(z.real), float(z.imag)] for z in mult]
