"""Cross-validation of the MuJoCo engine against the analytic engine, and its convergence study.

``python -m sledmj.validate [--json]``

Cases (both engines start from the same apex state, forward mode, the analytic engine with the
``"consistent"`` swing option, which is what a real small foot feels):

* every periodic gallop the analytic periodic-orbit solver (:func:`sledmj.periodic.solve_periodic`)
  finds for a single-stride template in ``fitting/templates/*.json``, kept when the analytic
  forward run reproduces its schedule; each is run for one stride and for two strides (the
  second stride tests how close the stride-end state is: gallops are not stable orbits);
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

from sledmj.model import LEGS, Model, ModelOptions, State, Trajectory, default_parameters

ROOT = Path(__file__).resolve().parents[1]
TEMPLATES_DIR = ROOT / "fitting" / "templates"
REFERENCE_DIR = ROOT.parent / "shared" / "reference"
CONSISTENT = ModelOptions(swing="consistent")

#: Foot masses and timesteps of the convergence study.
FOOT_MASSES = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4)
TIMESTEPS = (1e-3, 5e-4, 2.5e-4, 1e-4)
#: The targets of the issue.
EVENT_TARGET = 5e-3
FORCE_R2_TARGET = 0.99

#: Periodic gallops found by ``sledmj.periodic.solve_periodic`` (consistent swing, the solver's
#: default free parameters) for the recorded templates; pinned here so that tests and quick runs
#: need no solver. Residual norm < 1e-9 when solved; values rounded to 10 digits.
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

    def model_for(self, strides: int) -> Model:
        have = self.model.n_strides
        if have >= strides:
            return self.model
        values = self.model.params.valuesdict()
        values.update({f"k_swing_{leg}_{n}": values[f"k_swing_{leg}_{have - 1}"] for n in range(have, strides) for leg in LEGS})
        return Model(_widen(default_parameters(strides), values), self.model.options)

    def with_strides(self, strides: int) -> "Case":
        return Case(f"{self.name.split(' x')[0]} x{strides}", self.model_for(strides), self.state0, strides)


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

def solved_gallops(templates_dir: Path = TEMPLATES_DIR, *, log=None) -> list[Case]:
    """Periodic gallops for every single-stride template, kept if the forward analytic run reproduces them."""
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.periodic import solve_periodic
    from sledmj.templates import load_templates

    cases = []
    for path in sorted(Path(templates_dir).glob("*.json")):
        templates = load_templates(path)
        for gait, tpl in templates.gaits.items():
            name = f"{path.stem}_{gait}"
            force = float(np.mean(tpl.force_mean))
            res = solve_periodic(Model(default_parameters(1), CONSISTENT), tpl.timing_mean, tpl.duration_mean,
                                 force_mean=force, name=name)
            if not res.success:  # continuation in the swing option: from the authors' orbit
                base = solve_periodic(Model(default_parameters(1)), tpl.timing_mean, tpl.duration_mean,
                                      force_mean=force, name=name)
                if base.success:
                    b = base.solution
                    res = solve_periodic(Model(b.model.params, CONSISTENT), tpl.timing_mean, tpl.duration_mean,
                                         guess=(b.state0, b.schedule), name=name)
            sol = res.solution
            ok = res.success
            if ok:
                fwd = AnalyticEngine().simulate(sol.model, sol.state0, 1)
                ok = fwd.success and np.allclose(fwd.events, sol.schedule.as_array(), atol=1e-6 * sol.schedule.durations[0])
                why = "" if ok else "the forward run takes other events (degenerate stance)"
            else:
                why = res.message
            if log:
                log(f"  {name}: {'periodic gallop' if ok else 'skipped: ' + why}")
            if ok:
                cases.append(Case(name, Model(sol.model.params, CONSISTENT), sol.state0, 1))
    return cases


def transition_cases(reference_dir: Path = REFERENCE_DIR) -> list[Case]:
    """The authors' two-stride transition solutions (P4_*.mat), run forward with the consistent swing."""
    from sledmj.anchor import load_anchor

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
        })

    def ok(self) -> bool:
        return bool(self.cases) and all(c.meets_targets() for c in self.cases)


def validate(*, pinned: bool = False, templates_dir: Path = TEMPLATES_DIR, reference_dir: Path = REFERENCE_DIR,
             with_convergence: bool = True, convergence_case: str | None = None,
             mujoco_settings: dict[str, Any] | None = None, log=None) -> Report:
    """Run the cross-validation (and the convergence study); the MuJoCo engine's defaults unless
    ``mujoco_settings`` (keywords of :class:`~sledmj.engines.mujoco.MujocoEngine`) say otherwise."""
    from sledmj.engines.mujoco import MujocoEngine

    log = log or (lambda s: None)
    gallops: list[Case] = []
    if not pinned and Path(templates_dir).is_dir():
        log("periodic gallops (analytic solver, consistent swing):")
        gallops = solved_gallops(templates_dir, log=log)
    if not gallops:
        log("using the pinned gallops")
        gallops = [pinned_gallop(n) for n in PINNED_GALLOPS]
    cases = [g.with_strides(1) for g in gallops] + [g.with_strides(2) for g in gallops]
    if (Path(reference_dir) / "anchor-solutions").is_dir():
        cases += transition_cases(reference_dir)
    settings = dict(mujoco_settings or {})
    eng = MujocoEngine(**settings)
    report = Report(settings={"mujoco": repr(eng)})
    log(f"cross-validation ({eng!r} vs analytic, consistent swing):")
    for case in cases:
        c = run_case(case, mujoco_settings=settings)
        report.cases.append(c)
        log(f"  {c.name:34s} strides {c.strides}  events {c.event_error_max:8.2e}  duration {c.duration_error_max:8.2e}"
            f"  force R2 {c.force_r2:.5f}  state rms {c.state_rms:8.2e}  {c.ms_per_stride:5.0f} ms/stride"
            f"  {('ok' if c.meets_targets() else 'MISSES TARGET') + (' - ' + c.message if c.message else '')}")
        report.swing_option_gap.append(swing_option_gap(case))
    if with_convergence:
        chosen = next((g for g in gallops if g.name == convergence_case), gallops[0])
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
    p.add_argument("--foot-mass", type=float, default=None, help="MuJoCo foot mass (default: the engine's)")
    p.add_argument("--timestep", type=float, default=None, help="MuJoCo timestep (default: the engine's)")
    p.add_argument("--templates", type=Path, default=TEMPLATES_DIR, help="directory of template JSON files")
    p.add_argument("--reference", type=Path, default=REFERENCE_DIR, help="the authors' reference files")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    log = (lambda s: print(s, file=sys.stderr)) if args.json else print
    settings = {k: v for k, v in (("foot_mass", args.foot_mass), ("timestep", args.timestep)) if v is not None}
    report = validate(pinned=args.pinned, templates_dir=args.templates, reference_dir=args.reference,
                      with_convergence=not args.no_convergence, convergence_case=args.convergence_case,
                      mujoco_settings=settings, log=log)
    if args.plot and report.convergence:
        plot_convergence(report.convergence, args.plot, title=f"MuJoCo vs analytic engine: {report.settings['convergence_case']}")
        log(f"wrote {args.plot}")
    if args.json:
        print(json.dumps(report.to_json(), indent=1, allow_nan=False))
    else:
        if report.convergence:
            print("\nconvergence (max event error, % of stride / tugline R2):")
            print(convergence_markdown(report.convergence))
        print("\nswing-option gap (analytic authors vs consistent):")
        for g in report.swing_option_gap:
            print(f"  {g['name']:34s} events {g['event_gap_max']:8.2e}  duration {g['duration_gap_max']:8.2e}  force R2 {g['force_r2']:.5f}")
        print("\nall cases meet the targets" if report.ok() else "\nSOME CASES MISS THE TARGETS")
    return 0 if report.ok() else 1


if __name__ == "__main__":
    sys.exit(main())
