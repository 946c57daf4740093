"""Follow a gallop's branch: stability and gait at every point, special points, files and checkpoints.

:func:`run_branch` continues the periodic gallop of a solution file in one named parameter
(:func:`sledmj.continuation.gallop.continuation_parameter`) and writes, under ``out``:

* ``point_NNN.json``: every accepted point as a solution file (re-simulates like any other);
* ``branch.json``: the branch so far (points, special points, the reason it ended, and the
  inputs' fingerprint). It is rewritten atomically after every point, so a stopped run resumes
  from its last point (:func:`run_branch` says so); a finished branch is not recomputed.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from sledmj.atomic import atomic_write_json
from sledmj.continuation.arclength import Bound, Branch, Inspection, Point, Settings, SpecialPoint, continue_branch
from sledmj.continuation.gallop import GallopSystem, admissibility, continuation_parameter, gait_of
from sledmj.errors import ParameterError
from sledmj.io.solution import Solution
from sledmj.stability.floquet import ReturnMapError, floquet

if TYPE_CHECKING:
    from sledmj.continuation.doubled import GallopStrides

FORMAT = "sledmj.branch/1"
#: Test functions whose sign change marks a special point, from the non-neutral multipliers.
TESTS = ("multiplier_plus_one", "period_doubling", "neimark_sacker")


#: Multipliers within this distance of the unit circle count as on it (finite-difference and
#: integration noise is far smaller; some gallops have pairs that stay on the circle).
CIRCLE_TOL = 1e-3


def multiplier_tests(mult: np.ndarray, neutral: int, *, tol: float = CIRCLE_TOL) -> dict[str, float]:
    """Test functions that change sign when a non-neutral multiplier leaves or enters the unit circle.

    Each is ``(-1)^N`` with ``N`` the number outside the circle (by more than ``tol``) of one kind:
    real beyond +1 (``multiplier_plus_one``), real beyond -1 (``period_doubling``), complex pairs
    (``neimark_sacker``, one per pair).
    """
    z = np.delete(np.asarray(mult, dtype=complex), neutral) if neutral >= 0 else np.asarray(mult, dtype=complex)
    real = np.abs(z.imag) <= 1e-8 * np.maximum(1.0, np.abs(z))
    n_plus = int(np.sum(z[real].real > 1.0 + tol))
    n_minus = int(np.sum(z[real].real < -1.0 - tol))
    n_pairs = int(np.sum((np.abs(z) > 1.0 + tol) & ~real & (z.imag > 0)))
    return {"multiplier_plus_one": float((-1) ** n_plus), "period_doubling": float((-1) ** n_minus),
            "neimark_sacker": float((-1) ** n_pairs)}


@dataclass
class Inspector:
    """Inspects each corrected point: gait, admissibility, Floquet multipliers (exact or by differences)."""

    system: GallopSystem
    gait: str
    method: str = "exact"

    def __call__(self, u: np.ndarray) -> Inspection:
        sol = self.system.solution_at(u)
        gait = gait_of(sol.schedule)
        if gait != self.gait:
            return Inspection(stop=f"footfall order changed ({self.gait} -> {gait})", info={"gait": gait})
        why, _ = admissibility(sol, self.system.engine)
        if why:
            return Inspection(stop=why, info={"gait": gait})
        try:
            f = floquet(sol.model, sol.state0, engine=self.system.engine, method=self.method)
        except ReturnMapError as exc:
            return Inspection(stop=f"solver failure (return map: {exc})", info={"gait": gait})
        return Inspection(tests=multiplier_tests(f.multipliers, f.neutral),
                          info={"gait": gait, "spectral_radius": f.spectral_radius, "stable": f.stable,
                                "multipliers": f.multipliers, "neutral": f.neutral})


def fingerprint(solution: Solution, param: str, lam_range, settings: Settings, bounds: tuple[Bound, ...] = ()) -> str:
    """The inputs' hash; ``bounds`` (landed on since the bounds were honoured) keeps a branch that
    ended as a "solver failure" at a bound before then from being returned as finished."""
    doc = json.dumps([solution.to_json_dict(), param, list(map(float, lam_range)), settings.__dict__]
                     + ([[b.lam, b.side, b.reason] for b in bounds] if bounds else []), sort_keys=True, default=str)
    return hashlib.sha256(doc.encode()).hexdigest()[:16]


def make_system(solution: Solution, param: str, pin: str = "t_stride", method: str = "exact", engine=None) -> GallopSystem:
    """The one-stride periodic system of ``solution`` in ``param`` (the energy parameter ``mu``, or
    ``theta_s`` when ``mu`` is continued), on the analytic engine at 1e-12 unless ``engine`` is given."""
    if engine is None:
        from sledmj.engines.analytic import AnalyticEngine

        engine = AnalyticEngine(dense=False, rtol=1e-12, atol=1e-12)
    cp = continuation_parameter(param, solution.model)
    return GallopSystem(solution, cp, engine, energy="theta_s" if "mu" in cp.coefficients else "mu", pin=pin,
                        method=method)


def parameter_bounds(system: GallopSystem) -> tuple[Bound, ...]:
    """The bounds of ``system``'s continuation parameter (from its parameters' bounds in the model), in
    the scaled ``lam`` of ``u``, each moved inward by 1e-12 (relative) so that the corrector's last
    iterates, a few rounding steps off the bound, stay inside it, and further if the model needs it."""
    cp, params = system.param, system.solution.model.params
    out = []
    for lam, side, why in cp.limits(system.solution.model):
        x = lam / cp.scale
        x -= side * 1e-12 * max(abs(x), 1.0)
        for k in range(60):
            try:
                params.with_values(cp.values(x * cp.scale))
                break
            except ParameterError:
                x -= side * 2.0 ** k * np.spacing(max(abs(x), 1.0))
        else:
            continue  # not reachable: no bound to land on
        out.append(Bound(float(x), side, why))
    return tuple(out)


def load_checkpoint(path: Path, fp: str, inspector: Callable[[np.ndarray], Inspection],
                    log: Callable[[str], None]) -> tuple[dict[str, Any] | None, Branch | None]:
    """(the finished branch document at ``path``, or None; the interrupted branch to resume, or None)."""
    if not path.is_file():
        return None, None
    old = json.loads(path.read_text(encoding="utf-8"))
    if old.get("fingerprint") == fp and old.get("reason"):
        log(f"{path}: this branch is already complete ({old['reason']}); not recomputed")
        return old, None
    if old.get("fingerprint") == fp and old.get("points"):
        start = Branch()
        for d in old["points"]:
            u = np.array(d["u"])
            start.points.append(Point(u, np.array(d["tangent"]), d["residual_norm"], d["ds"],
                                      d["newton_iterations"], inspector(u)))
        log(f"{path}: resuming from point {len(start.points) - 1} of an interrupted run")
        return None, start
    return None, None


def _point_doc(k: int, p: Point, system: GallopSystem) -> dict[str, Any]:
    info = p.inspection.info
    return {
        "value": system.lam(p.u), "solution": f"point_{k:03d}.json", "residual_norm": p.residual_norm,
        "spectral_radius": info.get("spectral_radius"), "stable": info.get("stable"), "gait": info.get("gait"),
        "u": p.u.tolist(), "tangent": p.tangent.tolist(), "ds": p.ds, "newton_iterations": p.newton_iterations,
    }


def _special_doc(sp: SpecialPoint, system: GallopSystem, inspector: Inspector) -> dict[str, Any]:
    ins = sp.inspection if sp.inspection is not None else inspector(sp.u)
    mult = ins.info.get("multipliers")
    return {"kind": sp.kind, "value": system.lam(sp.u), "between": list(sp.between),
            "multipliers": None if mult is None else [[float(z.real), float(z.imag)] for z in mult]}


def run_branch(solution: Solution, param: str, lam_range: tuple[float, float], out: str | Path, *,
               engine=None, settings: Settings = Settings(), direction: float = 1.0, method: str = "exact",
               pin: str = "t_stride", log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Continue ``solution``'s gallop in ``param`` over ``lam_range``; returns the branch document."""
    out = Path(out)
    cp = continuation_parameter(param, solution.model)
    if not (min(lam_range) <= cp.lam0 <= max(lam_range)):
        raise ValueError(f"{solution.name}: its {param} = {cp.lam0:.6g} lies outside the range "
                         f"[{min(lam_range):g}, {max(lam_range):g}]")
    system = make_system(solution, param, pin, method, engine)
    gait = gait_of(solution.schedule)
    inspector = Inspector(system, gait, method)
    bounds = parameter_bounds(system)
    fp = fingerprint(solution, f"{param}|{pin}|{direction}|{method}", lam_range, settings, bounds)
    path = out / "branch.json"
    old, start = load_checkpoint(path, fp, inspector, log)
    if old is not None:
        return old
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    def doc(branch: Branch, reason: str = "") -> dict[str, Any]:
        n = max(len(branch.points), 1)
        return {"format": FORMAT, "fingerprint": fp, "source": solution.name, "param": param,
                "range": list(lam_range), "gait": gait, "energy_parameter": system.energy,
                "pinned": pin, "bounds": {("upper" if b.side > 0 else "lower"): b.lam * cp.scale for b in bounds},
                "points": [_point_doc(k, p, system) for k, p in enumerate(branch.points)],
                "events": [_special_doc(sp, system, inspector) for sp in branch.special], "reason": reason,
                "seconds_per_point": (time.perf_counter() - t0) / n, "evaluations": system.evaluations}

    def on_point(p: Point, branch: Branch) -> None:
        k = len(branch.points) - 1
        system.solution_at(p.u, name=f"{solution.name}-{param}-{k:03d}").save(out / f"point_{k:03d}.json")
        atomic_write_json(path, doc(branch))
        log(f"point {k}: {param} = {system.lam(p.u):.6g}, rho {p.inspection.info.get('spectral_radius', float('nan')):.3f}")

    scaled_range = (lam_range[0] / cp.scale, lam_range[1] / cp.scale)
    branch = continue_branch(system.residual, system.jacobian, system.start(), lam_range=scaled_range,
                             direction=direction, settings=settings, inspect=inspector, on_point=on_point, start=start,
                             bounds=bounds)
    final = doc(branch, branch.reason + (failure_cause(system, branch) if branch.reason == "solver failure" else ""))
    atomic_write_json(path, final)
    return final


def failure_cause(system: GallopSystem | GallopStrides, branch: Branch) -> str:
    """Why a branch's corrector failed, where a parameter bound says it (``system``: anything with
    ``model_of(u)``, the one-stride or the n-stride system): the first of the last
    point's predicted next points (its last step, halved down to 1/16) whose model is refused
    (a solved parameter such as ``mu`` leaving its bounds: the continued one is landed on instead,
    :func:`parameter_bounds`); ``""`` if every predicted point is a valid model."""
    if not branch.points:
        return ""
    p = branch.points[-1]
    for k in range(5):
        try:
            system.model_of(p.u + p.ds * 0.5 ** k * p.tangent)
        except ParameterError as exc:
            return f" (the predicted next point leaves a parameter's bounds: {exc})"
    return ""
