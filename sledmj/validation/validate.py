"""Cross-validation of the MuJoCo engine against the analytic engine, and its convergence study.

``python -m sledmj.validate [--json]``

Cases (both engines start from the same apex state, forward mode, the analytic engine with the
``"consistent"`` swing option, which is what a real small foot feels):

* the periodic gallop of every single-stride template in ``fitting/templates/*.json``: the
  analytic periodic-orbit solver (:func:`sledmj.solvers.periodic.solve_periodic`) is started from its
  physics-built guess, then (if that orbit is not admissible) from the authors' P3 anchor
  solution of the same individual and gallop, then from the committed fit
  (``fitting/results``); the first orbit that the analytic forward run reproduces is used
  (:func:`solved_gallops`). Each is run for one stride and for two strides (the second stride
  tests how close the stride-end state is: gallops are not stable orbits). A template for which
  no start gives an admissible orbit is a failing case of the report, never left out;
* the authors' two-stride transition solutions (``P4_*.mat``, when the reference files are
  present), which have stride-wise swing stiffnesses.

Measures per case:

* ``event_error_max``: the largest difference of a touchdown or liftoff instant (from the
  sequence start), as a fraction of that stride's analytic duration;
* ``duration_error_max``: the largest relative difference of a stride's duration (apex to apex);
* ``force_r2``: R^2 of the MuJoCo tugline tension against the analytic one on a uniform grid;
* ``state_rms``: RMS difference of the 16 stride-relative state entries at each stride end (max).

The convergence study repeats one case over foot masses and timesteps; the gap between the
analytic ``"authors"`` and ``"consistent"`` swing options (the authors' omission of the
tugline from the swing equation) is reported separately, per case.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from sledmj.errors import SledmjError
from sledmj.model import LEGS, Model, ModelOptions, State, Trajectory, default_parameters

ROOT = Path(__file__).resolve().parents[2]
TEMPLATES_DIR = ROOT / "fitting" / "templates"
RESULTS_DIR = ROOT / "fitting" / "results"
REFERENCE_DIR = ROOT.parent / "shared" / "reference"
CONSISTENT = ModelOptions(swing="consistent")

#: Foot masses and timesteps of the convergence study.
FOOT_MASSES = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4)
TIMESTEPS = (1e-3, 5e-4, 2.5e-4, 1e-4)
#: The targets of the issue.
EVENT_TARGET = 5e-3
FORCE_R2_TARGET = 0.99

#: Periodic gallops found by ``sledmj.solvers.periodic.solve_periodic`` (consistent swing, the solver's
#: default free parameters) for the recorded templates (:func:`solved_gallops`); pinned here so
#: that tests and quick runs need no solver. Residual norm < 1e-9 when solved; values rounded to
#: 10 digits. ``individual_2_TranR`` is solved from the committed fit (its parameters, ``J`` at
#: its bound 40): from the built guess the orbit is not admissible, and from the authors' anchor
#: its feet would need a friction coefficient of 4.
PINNED_GALLOPS: dict[str, dict[str, dict[str, float]]] = {
    "individual_2_RotL": {
        "params": {
            "k": 21.0132048553, "k_r": 0.6217944035, "J": 0.4296439868, "l": 1.0443253048, "l_b": 0.5,
            "M_L": 0.1, "k_t": 10.0, "l_t": 2.0, "mu": 0.1003346721, "theta_s": 0.1, "H_L": 0.7,
            "k_pre_BL": 10.3230222117, "k_pre_FL": 23.3529342433, "k_pre_BR": 21.565733873,
            "k_pre_FR": 14.2415610806, "k_swing_BL_0": 14.0306706635, "k_swing_FL_0": 13.6543251506,
            "k_swing_BR_0": 12.6714395288, "k_swing_FR_0": 18.9413527772,
        },
        "state0": {
            "x": 0.0, "dx": 1.4743062361, "z": 1.0693844385, "dz": 0.0, "pitch": -0.0057347611,
            "dpitch": 0.4547670377, "alpha_BL": 0.1725392455, "dalpha_BL": 0.7056157328,
            "alpha_FL": -0.2645860424, "dalpha_FL": 1.3038531286, "alpha_BR": 0.3515126547,
            "dalpha_BR": -1.125619707, "alpha_FR": -0.3835405483, "dalpha_FR": -0.9228910471,
            "x_load": -1.8407245747, "dx_load": 2.0343909266,
        },
    },
    "individual_1_RotR": {
        "params": {
            "k": 11.7864573235, "k_r": 0.7908905665, "J": 1.0995735895, "l": 1.0990160676, "l_b": 0.5,
            "M_L": 0.1, "k_t": 10.0, "l_t": 2.0, "mu": 0.1003346721, "theta_s": 0.1, "H_L": 0.7,
            "k_pre_BL": 20.4687535027, "k_pre_FL": 20.6420293583, "k_pre_BR": 19.064926687,
            "k_pre_FR": 22.3578149761, "k_swing_BL_0": 21.6338854515, "k_swing_FL_0": 22.7341837428,
            "k_swing_BR_0": 25.6337899863, "k_swing_FR_0": 22.9524663643,
        },
        "state0": {
            "x": 0.0, "dx": 2.6716517653, "z": 1.0279880851, "dz": 0.0, "pitch": 0.0049137768,
            "dpitch": 0.1223722008, "alpha_BL": 0.6418451455, "dalpha_BL": -1.1942770643,
            "alpha_FL": -0.4962000282, "dalpha_FL": -1.8425676742, "alpha_BR": 0.5066489657,
            "dalpha_BR": 1.8400227174, "alpha_FR": -0.3458635317, "dalpha_FR": 2.4645673879,
            "x_load": -1.9748171626, "dx_load": 2.8498939742,
        },
    },
    "individual_2_TranR": {
        "params": {
            "k": 3.2667159347, "k_r": 0.8847253864, "J": 39.9999999998, "l": 1.1195677053, "l_b": 0.5,
            "M_L": 0.1816578567, "k_t": 2.4613771922, "l_t": 1.8343375438, "mu": 0.1345893437,
            "theta_s": 0.1337854, "H_L": 0.7326895706, "k_pre_BL": 15.1939806471, "k_pre_FL": 14.9475371873,
            "k_pre_BR": 15.4199220551, "k_pre_FR": 15.6908117522, "k_swing_BL_0": 15.1939806471,
            "k_swing_FL_0": 14.9475371873, "k_swing_BR_0": 15.4199220551, "k_swing_FR_0": 15.6908117522,
        },
        "state0": {
            "x": 0.0, "dx": 4.699965416, "z": 0.5931257723, "dz": 0.0, "pitch": 0.0744753836,
            "dpitch": 0.0044510965, "alpha_BL": 1.2073426437, "dalpha_BL": -1.4858649856,
            "alpha_FL": -0.8029301116, "dalpha_FL": 3.2762042284, "alpha_BR": 1.1189734325,
            "dalpha_BR": 2.5352546727, "alpha_FR": -1.2129765054, "dalpha_FR": -0.7636021351,
            "x_load": -1.8666337744, "dx_load": 4.8587460506,
        },
    },
}


@dataclass(frozen=True)
class Case:
    """A starting point shared by both engines: a model (any number of strides) and an apex state.

    A single-stride model is continued periodically by :meth:`model_for`: the swing that starts
    in stride n >= 1 has stride 0's stiffness.
    """

    name: str
    model: Model
    state0: State
    strides: int = 1
    #: where the case came from (for a solved gallop: the start the solver converged from)
    source: str = ""

    def model_for(self, strides: int) -> Model:
        have = self.model.n_strides
        if have >= strides:
            return self.model
        values = self.model.params.valuesdict()
        values.update({f"k_swing_{leg}_{n}": values[f"k_swing_{leg}_{have - 1}"] for n in range(have, strides) for leg in LEGS})
        return Model(_widen(default_parameters(strides), values), self.model.options)

    def with_strides(self, strides: int) -> "Case":
        return Case(f"{self.name.split(' x')[0]} x{strides}", self.model_for(strides), self.state0, strides, self.source)


@dataclass(frozen=True)
class Unsolved:
    """A single-stride template for which no admissible periodic gallop was found (a failing case)."""

    name: str
    message: str

    def comparison(self, strides: int) -> "Comparison":
        nan = math.nan
        return Comparison(f"{self.name} x{strides}", strides, nan, nan, nan, nan, nan, nan, False,
                          f"no admissible periodic gallop: {self.message}")


def pinned_gallop(name: str) -> Case:
    """One of :data:`PINNED_GALLOPS` as a one-stride :class:`Case` (consistent swing)."""
    try:
        d = PINNED_GALLOPS[name]
    except KeyError:
        raise KeyError(f"no pinned gallop {name!r} (have: {', '.join(PINNED_GALLOPS)})") from None
    params = default_parameters(1)
    params = _widen(params, d["params"])
    return Case(name, Model(params, CONSISTENT), State.from_mapping(d["state0"]), 1)


def _widen(params, values):
    for name, v in values.items():
        p = params[name]
        if not p.min <= v <= p.max:
            params = params.set(name, min=min(p.min, v), max=max(p.max, v))
        params = params.set(name, value=v)
    return params


# -- where the cases come from ------------------------------------------------------------------

def _anchor_starts(reference_dir: Path, individual: str, gait: str) -> list[tuple[str, Any]]:
    """The authors' single-stride anchors (P3_*.mat) of ``individual`` whose timing is ``gait``.

    Matched by the gallop of the stored schedule, not by the file name (two Individual-1 files
    are named the other way round, MODEL.md section 2)."""
    from sledmj.io.anchor import load_anchor
    from sledmj.solvers.periodic import gait_of_timing

    out = []
    for path in sorted((Path(reference_dir) / "anchor-solutions").glob("P3_*.mat")):
        if path.stem[3:].rsplit("_", 1)[0].lower() != individual.lower():
            continue
        sol = load_anchor(path)
        if gait_of_timing(sol.schedule.normalised_timing()[0]) == gait:
            out.append((f"the authors' {path.stem}", sol))
    return out


def _fit_starts(results_dir: Path, templates_path: Path, gait: str) -> list[tuple[str, Any]]:
    """Committed single-stride analytic fits (``fitting/results/*.json``) of this template's ``gait``."""
    import tomllib

    from sledmj.io.solution import load_solution

    out = []
    for path in sorted(Path(results_dir).glob("*.json")):
        try:
            d = json.loads(path.read_text())
            if d.get("n_strides") != 1 or d.get("engine") != "analytic" or d.get("gaits") != [gait]:
                continue
            case_file = ROOT / d["case_file"]
            templates = tomllib.loads(case_file.read_text())["case"]["templates"]
        except (OSError, KeyError, TypeError, ValueError):
            continue
        if Path(templates).stem == Path(templates_path).stem:
            out.append((f"the fit {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}", load_solution(path)))
    return out


def foot_friction_needed(model: Model, state0: State, strides: int = 2) -> float:
    """The largest ``|tan psi|`` of a stance leg in the analytic forward run: the foot-ground
    friction coefficient that holds every foot (the model's leg force is along the leg)."""
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.model import STATE_INDEX

    case = Case("", model, state0, 1)
    tr = AnalyticEngine().simulate(case.model_for(strides), state0, strides)
    psi = tr.states[:, [STATE_INDEX["pitch"]]] + tr.states[:, [STATE_INDEX[f"alpha_{leg}"] for leg in LEGS]]
    ratio = np.where(tr.stance, np.abs(np.tan(psi)), 0.0)
    return float(ratio.max()) if ratio.size else 0.0


def inadmissible(sol, friction: float | None = None) -> str:
    """Why a solved periodic orbit cannot serve as a forward-mode case ("" if it can).

    * the analytic forward (event-driven) run must take the events of the solved schedule (no
      foot crosses the ground before its touchdown, no stance degenerates);
    * over two strides, every stance leg's ``|tan psi|`` must stay within the MuJoCo feet's
      friction coefficient (``friction``, default :class:`PhysicsSettings`'s): the analytic foot
      is pinned, a real one slips beyond it.
    """
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.engines.mujoco import PhysicsSettings

    fwd = AnalyticEngine().simulate(sol.model, sol.state0, 1)
    if not (fwd.success and np.allclose(fwd.events, sol.schedule.as_array(), atol=1e-6 * sol.schedule.durations[0])):
        return "the forward run takes other events"
    mu = PhysicsSettings.friction if friction is None else float(friction)
    need = foot_friction_needed(sol.model, sol.state0)
    if need > mu:
        return f"its stance legs need a foot friction coefficient of {need:.2f} (|tan psi|), above the MuJoCo feet's {mu:g}"
    return ""


def solved_gallops(templates_dir: Path = TEMPLATES_DIR, *, reference_dir: Path = REFERENCE_DIR,
                   results_dir: Path = RESULTS_DIR, friction: float | None = None, log=None) -> list[Case | Unsolved]:
    """An admissible periodic gallop (consistent swing) for every single-stride template.

    For each template, :func:`sledmj.solvers.periodic.solve_periodic` is started in turn from

    1. its physics-built guess (Table-I parameters), continued from the authors' swing option
       if the consistent one does not converge from there;
    2. the authors' P3 anchor solution of that individual and gallop (its parameters and
       state; ``reference_dir``, when present);
    3. the committed analytic fit of that template (``results_dir``);

    and the first converged orbit that is admissible (:func:`inadmissible`: the analytic
    forward run reproduces its schedule, and its feet hold with the MuJoCo feet's friction) is
    kept. A template with none is returned as :class:`Unsolved` (a failing case).
    """
    from sledmj.solvers.periodic import solve_periodic
    from sledmj.data.templates import load_templates

    out: list[Case | Unsolved] = []
    for path in sorted(Path(templates_dir).glob("*.json")):
        templates = load_templates(path)
        for gait, tpl in templates.gaits.items():
            name = f"{path.stem}_{gait}"
            force = float(np.mean(tpl.force_mean))
            timing, duration = tpl.timing_mean, tpl.duration_mean

            def built():
                res = solve_periodic(Model(default_parameters(1), CONSISTENT), timing, duration, force_mean=force, name=name)
                if not res.success:  # continuation in the swing option: from the authors' orbit
                    base = solve_periodic(Model(default_parameters(1)), timing, duration, force_mean=force, name=name)
                    if base.success:
                        b = base.solution
                        res = solve_periodic(Model(b.model.params, CONSISTENT), timing, duration,
                                             guess=(b.state0, b.schedule), name=name)
                return res

            def from_solution(sol):
                return lambda: solve_periodic(Model(sol.model.params, CONSISTENT), timing, duration,
                                              guess=(sol.state0, sol.schedule), name=name)

            starts = [("the built guess", built)]
            starts += [(who, from_solution(sol)) for who, sol in _anchor_starts(reference_dir, path.stem, gait)]
            starts += [(who, from_solution(sol)) for who, sol in _fit_starts(results_dir, path, gait)]
            tried = []
            found = None
            for who, solve in starts:
                res = solve()
                why = res.message if not res.success else inadmissible(res.solution, friction)
                if why:
                    tried.append(f"from {who}: {why}")
                else:
                    found = Case(name, Model(res.solution.model.params, CONSISTENT), res.solution.state0, 1, who)
                    break
            if found is not None:
                out.append(found)
            else:
                out.append(Unsolved(name, "; ".join(tried)))
            if log:
                for line in tried:
                    log(f"  {name}: no admissible orbit {line}")
                log(f"  {name}: " + (f"periodic gallop from {found.source}" if found else "FAILED: no admissible periodic gallop"))
    return out


def transition_cases(reference_dir: Path = REFERENCE_DIR) -> list[Case]:
    """The authors' two-stride transition solutions (P4_*.mat), run forward with the consistent swing."""
    from sledmj.io.anchor import load_anchor

    out = []
    for path in sorted((Path(reference_dir) / "anchor-solutions").glob("P4_*.mat")):
        sol = load_anchor(path)
        out.append(Case(path.stem, Model(sol.model.params, CONSISTENT), sol.state0, sol.n_strides))
    return out


# -- comparing the engines ----------------------------------------------------------------------

@dataclass(frozen=True)
class Comparison:
    name: str
    strides: int
    event_error_max: float
    duration_error_max: float
    force_r2: float
    force_error_max: float
    state_rms: float
    ms_per_stride: float
    success: bool = True
    message: str = ""

    def meets_targets(self) -> bool:
        return self.success and self.event_error_max <= EVENT_TARGET and self.force_r2 >= FORCE_R2_TARGET


def r2(y: np.ndarray, ref: np.ndarray) -> float:
    """Coefficient of determination of ``y`` against the reference ``ref``."""
    ss_tot = float(np.sum((ref - ref.mean()) ** 2))
    return 1.0 - float(np.sum((y - ref) ** 2)) / ss_tot if ss_tot > 0 else float("nan")


def compare(ref: Trajectory, test: Trajectory, model: Model, *, seconds: float = float("nan"), name: str = "") -> Comparison:
    """Measures of ``test`` (MuJoCo) against ``ref`` (analytic) over their common strides."""
    from sledmj.engines.mujoco.measures import tug_tension

    done_ref = int(np.sum(np.isfinite(ref.events[:, 8])))
    done_test = int(np.sum(np.isfinite(test.events[:, 8])))
    n = min(done_ref, done_test)
    message = ""
    if not (ref.success and test.success):
        why = "; ".join(f"{who}: {tr.message}" for who, tr in (("analytic", ref), ("mujoco", test)) if not tr.success)
        agree = not ref.success and not test.success and done_ref == done_test and n >= 1
        if not agree:
            return Comparison(name, n, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, False, why)
        # both engines stop in the same stride: compare the strides both completed
        message = f"both engines stop in stride {n} ({why})"
    T = ref.events[:n, 8]
    abs_ref = ref.events[:n, :8] + ref.stride_start[:n, None]
    abs_test = test.events[:n, :8] + test.stride_start[:n, None]
    event_err = float(np.max(np.abs(abs_test - abs_ref) / T[:, None]))
    dur_err = float(np.max(np.abs(test.events[:n, 8] - T) / T))
    t_end = min(ref.stride_start[n - 1] + T[-1], test.stride_start[n - 1] + test.events[n - 1, 8])
    grid = np.linspace(0.0, t_end, 200 * n)
    f_ref = tug_tension(model, ref.sample(grid))
    f_test = np.interp(grid, test.t, test.tug_force)
    ends_ref = _stride_end_states(ref, n)
    ends_test = _stride_end_states(test, n)
    rms = float(np.max(np.sqrt(np.mean((ends_test - ends_ref) ** 2, axis=1))))
    return Comparison(name, n, event_err, dur_err, r2(f_test, f_ref), float(np.max(np.abs(f_test - f_ref))), rms,
                      seconds * 1e3 / max(n, 1), True, message)


def _stride_end_states(tr: Trajectory, n: int) -> np.ndarray:
    """(n x 16) states at each stride's end apex, ``x`` and ``x_load`` from that stride's start."""
    from sledmj.model import STATE_INDEX

    ix, il = STATE_INDEX["x"], STATE_INDEX["x_load"]
    out = np.empty((n, 16))
    for k in range(n):
        t0, t1 = tr.stride_start[k], tr.stride_start[k] + tr.events[k, 8]
        start = tr.states[int(np.argmin(np.abs(tr.t - t0)))]
        end = tr.states[int(np.flatnonzero(np.abs(tr.t - t1) < 1e-12)[0])]
        out[k] = end
        out[k, [ix, il]] -= start[ix]
    return out


def run_case(case: Case, *, mujoco_settings: dict[str, Any] | None = None, analytic=None) -> Comparison:
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.engines.mujoco import MujocoEngine

    model = case.model_for(case.strides)
    ref = (analytic or AnalyticEngine()).simulate(model, case.state0, case.strides)
    engine = MujocoEngine(**(mujoco_settings or {}))
    t0 = time.perf_counter()
    test = engine.simulate(model, case.state0, case.strides)
    seconds = time.perf_counter() - t0
    return compare(ref, test, model, seconds=seconds, name=case.name)


def swing_option_gap(case: Case) -> dict[str, float | str]:
    """How far the analytic ``"authors"`` swing option is from ``"consistent"`` on a case."""
    from sledmj.engines.analytic import AnalyticEngine

    model = case.model_for(case.strides)
    eng = AnalyticEngine()
    cons = eng.simulate(model, case.state0, case.strides)
    auth = eng.simulate(Model(model.params, ModelOptions(swing="authors", friction=model.options.friction)), case.state0, case.strides)
    c = compare(cons, auth, model, name=case.name)
    return {"name": case.name, "strides": case.strides, "event_gap_max": c.event_error_max,
            "duration_gap_max": c.duration_error_max, "force_r2": c.force_r2}


def convergence(case: Case, foot_masses: Sequence[float] = FOOT_MASSES, timesteps: Sequence[float] = TIMESTEPS,
                *, log=None) -> list[dict[str, float]]:
    """Event and force error of ``case`` over a grid of foot masses and timesteps."""
    rows = []
    for dt in timesteps:
        for mf in foot_masses:
            c = run_case(case, mujoco_settings={"foot_mass": mf, "timestep": dt})
            rows.append({"foot_mass": mf, "timestep": dt, "event_error_max": c.event_error_max,
                         "duration_error_max": c.duration_error_max, "force_r2": c.force_r2,
                         "force_error_max": c.force_error_max, "ms_per_stride": c.ms_per_stride})
            if log:
                log(f"  m_foot {mf:7.0e}  dt {dt:7.1e}  events {c.event_error_max:8.2e}  duration {c.duration_error_max:8.2e}"
                    f"  force R2 {c.force_r2:.5f}  |dF| {c.force_error_max:.4f}  {c.ms_per_stride:6.0f} ms/stride")
    return rows


def plot_convergence(rows: list[dict[str, float]], path: Path, *, title: str = "") -> Path:
    """Event error and force error against foot mass, one line per timestep."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), constrained_layout=True)
    dts = sorted({r["timestep"] for r in rows}, reverse=True)
    colors = plt.cm.viridis(np.linspace(0.0, 0.85, len(dts)))
    for dt, col in zip(dts, colors):
        sel = sorted((r for r in rows if r["timestep"] == dt), key=lambda r: r["foot_mass"])
        mf = [r["foot_mass"] for r in sel]
        axes[0].loglog(mf, [r["event_error_max"] for r in sel], "o-", color=col, label=f"dt = {dt:g}")
        axes[1].loglog(mf, [1.0 - r["force_r2"] for r in sel], "o-", color=col, label=f"dt = {dt:g}")
    axes[0].axhline(EVENT_TARGET, color="0.4", ls="--", lw=1)
    axes[0].text(1.1e-4, EVENT_TARGET * 1.1, "target 0.5 %", color="0.3", fontsize=8)
    axes[1].axhline(1.0 - FORCE_R2_TARGET, color="0.4", ls="--", lw=1)
    axes[1].text(1.1e-4, (1.0 - FORCE_R2_TARGET) * 1.1, "target R$^2$ = 0.99", color="0.3", fontsize=8)
    for ax, target in zip(axes, (EVENT_TARGET, 1.0 - FORCE_R2_TARGET)):  # room for the target labels
        ax.set_ylim(top=max(ax.get_ylim()[1], 2.5 * target))
    axes[0].set_ylabel("max touchdown/liftoff error [stride]")
    axes[1].set_ylabel("1 - R$^2$ of tugline tension")
    for ax in axes:
        ax.set_xlabel("foot mass [torso mass]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# -- the whole study ----------------------------------------------------------------------------

@dataclass
class Report:
    cases: list[Comparison] = field(default_factory=list)
    convergence: list[dict[str, float]] = field(default_factory=list)
    swing_option_gap: list[dict[str, Any]] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON types; a measure that could not be taken (a failed case) is ``null``."""
        def clean(v: Any) -> Any:
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, list):
                return [clean(x) for x in v]
            if isinstance(v, float) and not math.isfinite(v):
                return None
            return v

        return clean({
            "cases": [asdict(c) for c in self.cases],
            "convergence": self.convergence,
            "swing_option_gap": self.swing_option_gap,
            "settings": self.settings,
            "summary": self.summary(),
        })

    def ok(self) -> bool:
        return bool(self.cases) and all(c.meets_targets() for c in self.cases)

    def summary(self) -> dict[str, Any]:
        """Counts and extremes: the numbers the README quotes."""
        def worst(key, sel, fn=max):
            vals = [getattr(c, key) for c in sel if math.isfinite(getattr(c, key))]
            return fn(vals) if vals else math.nan

        one = [c for c in self.cases if c.name.endswith(" x1")]
        two = [c for c in self.cases if not c.name.endswith(" x1")]
        gap1 = [g["event_gap_max"] for g in self.swing_option_gap if g["strides"] == 1]
        gap2 = [g["event_gap_max"] for g in self.swing_option_gap if g["strides"] == 2]
        return {
            "cases": len(self.cases),
            "gallop_cases": sum(1 for c in self.cases if c.name.endswith((" x1", " x2"))),
            "meeting_targets": sum(1 for c in self.cases if c.meets_targets()),
            "failing": [c.name for c in self.cases if not c.meets_targets()],
            "event_error_max_one_stride": worst("event_error_max", one),
            "event_error_max_two_strides": worst("event_error_max", two),
            "force_r2_min": worst("force_r2", self.cases, min),
            "swing_gap_one_stride": [min(gap1), max(gap1)] if gap1 else [],
            "swing_gap_two_strides": [min(gap2), max(gap2)] if gap2 else [],
        }


def validate(*, pinned: bool = False, templates_dir: Path = TEMPLATES_DIR, reference_dir: Path = REFERENCE_DIR,
             with_convergence: bool = True, convergence_case: str | None = None,
             mujoco_settings: dict[str, Any] | None = None, log=None) -> Report:
    """Run the cross-validation (and the convergence study); the MuJoCo engine's defaults unless
    ``mujoco_settings`` (keywords of :class:`~sledmj.engines.mujoco.MujocoEngine`) say otherwise."""
    from sledmj.engines.mujoco import MujocoEngine

    log = log or (lambda s: None)
    found: list[Case | Unsolved] = []
    if not pinned and any(Path(templates_dir).glob("*.json")):
        log("periodic gallops (analytic solver, consistent swing):")
        found = solved_gallops(templates_dir, reference_dir=reference_dir,
                               friction=(mujoco_settings or {}).get("friction"), log=log)
    else:
        log("using the pinned gallops")
        found = [pinned_gallop(n) for n in PINNED_GALLOPS]
    gallops = [g for g in found if isinstance(g, Case)]
    unsolved = [g for g in found if isinstance(g, Unsolved)]
    chosen = None
    if with_convergence and gallops:
        want = (convergence_case or gallops[0].name).split(" x")[0]
        chosen = next((g for g in gallops if g.name == want), None)
        if chosen is None:
            raise ValueError(f"no gallop {convergence_case!r} for the convergence study (have: {', '.join(g.name for g in gallops)})")
    cases: list[Case | Comparison] = []
    for strides in (1, 2):  # every template once per stride count, in template order
        cases += [g.with_strides(strides) if isinstance(g, Case) else g.comparison(strides) for g in found]
    if (Path(reference_dir) / "anchor-solutions").is_dir():
        cases += transition_cases(reference_dir)
    settings = dict(mujoco_settings or {})
    eng = MujocoEngine(**settings)
    report = Report(settings={"mujoco": repr(eng), "gallop_starts": {g.name: g.source for g in gallops if g.source},
                              "unsolved_templates": [u.name for u in unsolved]})
    log(f"cross-validation ({eng!r} vs analytic, consistent swing):")
    for case in cases:
        c = case if isinstance(case, Comparison) else run_case(case, mujoco_settings=settings)
        report.cases.append(c)
        log(f"  {c.name:34s} strides {c.strides}  events {c.event_error_max:8.2e}  duration {c.duration_error_max:8.2e}"
            f"  force R2 {c.force_r2:.5f}  state rms {c.state_rms:8.2e}  {c.ms_per_stride:5.0f} ms/stride"
            f"  {('ok' if c.meets_targets() else 'MISSES TARGET') + (' - ' + c.message if c.message else '')}")
        if isinstance(case, Case):
            report.swing_option_gap.append(swing_option_gap(case))
    if chosen is not None:
        log(f"convergence ({chosen.name}, one stride):")
        report.convergence = convergence(chosen.with_strides(1), log=log)
        report.settings["convergence_case"] = chosen.with_strides(1).name
    return report


def convergence_markdown(rows: list[dict[str, float]]) -> str:
    """The convergence table as Markdown (event error in % of a stride, force 1 - R^2)."""
    dts = sorted({r["timestep"] for r in rows}, reverse=True)
    mfs = sorted({r["foot_mass"] for r in rows}, reverse=True)
    head = "| foot mass | " + " | ".join(f"dt {dt:g}" for dt in dts) + " |"
    sep = "|---|" + "---|" * len(dts)
    lines = [head, sep]
    for mf in mfs:
        cells = []
        for dt in dts:
            r = next(r for r in rows if r["foot_mass"] == mf and r["timestep"] == dt)
            cells.append(f"{100 * r['event_error_max']:.3f} % / {r['force_r2']:.5f}")
        lines.append(f"| {mf:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sledmj.validate", description=__doc__.split("\n\n")[0])
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--pinned", action="store_true", help="use the pinned gallops instead of solving for them")
    p.add_argument("--no-convergence", action="store_true", help="skip the convergence study")
    p.add_argument("--convergence-case", default=None, help="gallop of the convergence study (default: the first)")
    p.add_argument("--plot", type=Path, default=None, help="write the convergence plot (PNG) here")
    p.add_argument("--table", type=Path, default=None, help="write the convergence table (Markdown) here")
    p.add_argument("--foot-mass", type=float, default=None, help="MuJoCo foot mass (default: the engine's)")
    p.add_argument("--timestep", type=float, default=None, help="MuJoCo timestep (default: the engine's)")
    p.add_argument("--templates", type=Path, default=TEMPLATES_DIR, help="directory of template JSON files")
    p.add_argument("--reference", type=Path, default=REFERENCE_DIR, help="the authors' reference files")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    log = (lambda s: print(s, file=sys.stderr)) if args.json else print
    settings = {k: v for k, v in (("foot_mass", args.foot_mass), ("timestep", args.timestep)) if v is not None}
    try:
        report = validate(pinned=args.pinned, templates_dir=args.templates, reference_dir=args.reference,
                          with_convergence=not args.no_convergence, convergence_case=args.convergence_case,
                          mujoco_settings=settings, log=log)
    except (ValueError, SledmjError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if report.convergence:
        case = report.settings["convergence_case"]
        table = convergence_markdown(report.convergence)
        log(f"\nconvergence ({case}; max event error, % of stride / tugline R2):\n{table}")
        if args.plot:
            plot_convergence(report.convergence, args.plot,
                             title=f"MuJoCo vs analytic engine (consistent swing): {case.split(' x')[0]}, one stride")
            log(f"wrote {args.plot}")
        if args.table:
            args.table.parent.mkdir(parents=True, exist_ok=True)
            args.table.write_text(f"<!-- python -m sledmj.validate: convergence, {case} -->\n{table}\n")
            log(f"wrote {args.table}")
    if args.json:
        print(json.dumps(report.to_json(), indent=1, allow_nan=False))
    else:
        print("\nswing-option gap (analytic authors vs consistent):")
        for g in report.swing_option_gap:
            print(f"  {g['name']:34s} events {g['event_gap_max']:8.2e}  duration {g['duration_gap_max']:8.2e}  force R2 {g['force_r2']:.5f}")
        sm = report.summary()
        print(f"\n{sm['meeting_targets']} of {sm['cases']} cases meet the targets"
              + ("" if report.ok() else f"; FAILING: {', '.join(sm['failing'])}"))
    return 0 if report.ok() else 1


if __name__ == "__main__":
    sys.exit(main())
