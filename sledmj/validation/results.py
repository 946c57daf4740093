"""Validation of committed results on the MuJoCo engine: every ``<results>/*.json`` re-simulated.

For each result (a single stride or a transition, fitted on either engine) the check is:

1. **Reproducible on a physical engine?** (:func:`physical_cause`) A forward-mode physics engine
   can only re-create a sequence whose feet behave physically. The result's own analytic run
   (its schedule in the prescribed mode, else forward) is examined, and the first cause found is
   named:

   * a leg in stance at the start (the forward mode starts every leg in swing);
   * a stance leg leaning beyond the feet's friction cone (``|tan psi|`` above the MuJoCo feet's
     friction coefficient: the analytic foot is pinned, a real one slips);
   * a foot below the ground before its touchdown (after its re-emergence ahead of the hip, so a
     forward run touches down early), or never re-emerging above the ground ahead of its hip
     before its prescribed touchdown (a forward run never switches its contact on);
   * the analytic forward run taking other events than the fitted schedule (more than
     :data:`EVENT_TARGET` of a stride) for any other reason.

2. **MuJoCo against the analytic forward run** (same parameters and model options, the same
   number of strides): the gait of every stride the same, every touchdown and liftoff within
   :data:`EVENT_TARGET` of its stride, tugline tension ``R^2 >= FORCE_R2_TARGET``.

A result passes when both hold. :func:`validate_results` returns one
:class:`~sledmj.validation.compare.Comparison` per result (named ``result <file stem>``), its
``message`` naming the cause of a failure.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from sledmj.validation.compare import EVENT_TARGET, FORCE_R2_TARGET, Comparison, compare

#: Height below the ground (model units) that counts as "below the ground" before a touchdown.
GROUND_TOLERANCE = 1e-6
#: Samples per stride for the foot-height scan of the analytic run.
SCAN_SAMPLES = 4000


def result_files(results_dir: Path) -> list[Path]:
    """The result files of a folder: ``*.json`` that are not checkpoints."""
    return sorted(p for p in Path(results_dir).glob("*.json") if not p.name.endswith(".ckpt.json"))


def gaits_of(events: np.ndarray) -> list[str]:
    """The gallop of each stride of an event table (strides x 9, durations in the last column)."""
    from sledmj.data.gaits import gait_of_timing
    from sledmj.model import Schedule

    out = []
    for row in np.asarray(events, dtype=float).reshape(-1, events.shape[-1]):
        if not np.all(np.isfinite(row)):
            out.append("?")
            continue
        sched = Schedule(row[None, :8], row[None, 8])
        out.append(gait_of_timing(sched.normalised_timing()[0]))
    return out


def _stance_intervals(events: np.ndarray, starts: np.ndarray, leg: int) -> list[tuple[float, float]]:
    """Absolute ``(touchdown, liftoff)`` intervals of ``leg`` over the strides of an event table."""
    from sledmj.model.layout import LO, TD

    out = []
    for k in range(events.shape[0]):
        td, lo = starts[k] + events[k, TD[leg]], starts[k] + events[k, LO[leg]]
        out.append((td, lo if lo > td else lo + events[k, 8]))
    return out


def foot_below_ground(model, trajectory) -> str:
    """The first foot of ``trajectory`` (an analytic run with dense output) that is below the
    ground before its touchdown after re-emerging ahead of its hip, or that never re-emerges
    before its touchdown; ``""`` if none."""
    from sledmj.model import LEGS
    from sledmj.model.kinematics import Geometry, foot_heights

    geom = Geometry.of(model)
    n = int(np.sum(np.isfinite(trajectory.events[:, 8])))
    if n == 0:
        return ""
    ev, starts = trajectory.events[:n], trajectory.stride_start[:n]
    t_end = starts[-1] + ev[-1, 8]
    t = np.linspace(0.0, t_end, SCAN_SAMPLES * n)
    states = trajectory.sample(t)
    h = foot_heights(states, geom)
    from sledmj.model.layout import ALPHA, PITCH

    for leg in range(4):
        psi = states[:, PITCH] + states[:, ALPHA[leg]]
        hl = h[:, leg]
        prev_lo = 0.0
        for td, lo in _stance_intervals(ev, starts, leg):
            swing = (t >= prev_lo) & (t < td)
            prev_lo = lo
            idx = np.flatnonzero(swing)
            if idx.size == 0:
                continue
            out = (psi[idx] > 0.0) & (hl[idx] > 0.0)
            if not out.any():
                return (f"foot {LEGS[leg]} never re-emerges above the ground ahead of its hip before its touchdown "
                        f"at t = {td:.4f} (a forward run never switches its contact on)")
            first = idx[int(np.argmax(out))]
            after = idx[idx > first]
            if after.size and hl[after].min() < -GROUND_TOLERANCE:
                j = after[int(np.argmin(hl[after]))]
                return (f"foot {LEGS[leg]} is below the ground before its touchdown at t = {td:.4f} "
                        f"(h = {hl[j]:.2e} at t = {t[j]:.4f}; a forward run touches down early)")
    return ""


def physical_cause(solution, *, friction: float | None = None) -> str:
    """Why ``solution`` cannot be re-created by a forward-mode physics engine ("" if it can)."""
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.engines.mujoco import PhysicsSettings
    from sledmj.model.schedule import legs_in_stance_at_start
    from sledmj.validation.admissibility import foot_friction_needed

    n = solution.n_strides
    legs = legs_in_stance_at_start(solution.schedule)
    if legs:
        return (f"leg{'s' if len(legs) > 1 else ''} {', '.join(legs)} in stance at the start "
                "(the forward mode starts every leg in swing)")
    mu = PhysicsSettings.friction if friction is None else float(friction)
    need = foot_friction_needed(solution.model, solution.state0, n)
    if need > mu:
        return (f"a stance leg leans to |tan psi| = {need:.2f}: its foot needs a friction coefficient above the "
                f"feet's {mu:g} (the analytic foot is pinned, a real one slips)")
    if solution.schedule is None:
        return ""
    eng = AnalyticEngine(dense=True)
    fwd = eng.simulate(solution.model, solution.state0, n)
    sched = solution.schedule
    T = sched.durations
    if fwd.success and int(np.sum(np.isfinite(fwd.events[:, 8]))) == n:
        wrapped = np.mod(sched.events, T[:, None])
        diff = np.abs(np.mod(fwd.events[:, :8] - wrapped + T[:, None] / 2, T[:, None]) - T[:, None] / 2) / T[:, None]
        worst = float(max(diff.max(), np.max(np.abs(fwd.events[:, 8] - T) / T)))
        if worst <= EVENT_TARGET:
            return ""
    else:
        worst = math.inf
    pres = eng.simulate(solution.model, solution.state0, n, sched)
    below = foot_below_ground(solution.model, pres)
    if below:
        return below
    return (f"the analytic forward run takes other events than the fitted schedule "
            f"({'it fails: ' + fwd.message if not math.isfinite(worst) else f'{100 * worst:.2f} % of a stride'})")


def validate_result(path: Path, *, mujoco_settings: dict[str, Any] | None = None) -> Comparison:
    """One committed result on MuJoCo (forward) against the analytic forward run; see the module doc."""
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.engines.mujoco import MujocoEngine
    from sledmj.io.solution import load_solution

    name = f"result {Path(path).stem}"
    sol = load_solution(path)
    n = sol.n_strides
    nan = math.nan
    cause = physical_cause(sol, friction=(mujoco_settings or {}).get("friction"))
    ref = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, n)
    t0 = time.perf_counter()
    try:
        test = MujocoEngine(**(mujoco_settings or {})).simulate(sol.model, sol.state0, n)
    except Exception as exc:  # a refused start (stance at start) is a failing case with its cause
        return Comparison(name, n, nan, nan, nan, nan, nan, nan, False, f"not reproducible on a physical engine: "
                          f"{cause or exc}")
    seconds = time.perf_counter() - t0
    c = compare(ref, test, sol.model, seconds=seconds, name=name)
    msgs = []
    if cause:
        msgs.append(f"not reproducible on a physical engine: {cause}")
    if c.success:
        g_ref, g_test = gaits_of(ref.events[:n]), gaits_of(test.events[:n])
        if g_ref != g_test:
            msgs.append(f"gait sequence {'-'.join(g_test)} on MuJoCo, {'-'.join(g_ref)} on the analytic engine")
        if c.strides < n:
            msgs.append(f"{c.strides} of {n} strides compared")
    elif c.message:
        msgs.append(c.message)
    ok = c.success and not cause and not msgs
    return Comparison(name, c.strides, c.event_error_max, c.duration_error_max, c.force_r2, c.force_error_max,
                      c.state_rms, c.ms_per_stride, ok, "; ".join(msgs))


def validate_results(results_dir: Path, *, mujoco_settings: dict[str, Any] | None = None, log=None) -> list[Comparison]:
    """:func:`validate_result` of every result file in ``results_dir`` (in name order)."""
    out = []
    for path in result_files(results_dir):
        c = validate_result(path, mujoco_settings=mujoco_settings)
        out.append(c)
        if log:
            log(f"  {c.name:34s} strides {c.strides}  events {c.event_error_max:8.2e}  duration {c.duration_error_max:8.2e}"
                f"  force R2 {c.force_r2:.5f}  {c.ms_per_stride:5.0f} ms/stride"
                f"  {('ok' if c.meets_targets() else 'MISSES TARGET') + (' - ' + c.message if c.message else '')}")
    return out


__all__ = ["GROUND_TOLERANCE", "foot_below_ground", "gaits_of", "physical_cause", "result_files", "validate_result",
           "validate_results", "FORCE_R2_TARGET"]
