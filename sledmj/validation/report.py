"""Cross-validation of the MuJoCo engine against the analytic engine, and its convergence study.

Both engines start from the same apex state and run forward (event-driven), the analytic engine
with the ``"consistent"`` swing option, which is what a real small foot feels. The cases
(:mod:`sledmj.validation.cases`): the periodic gallop of every single-stride template, each run
for one stride and for two (gallops are not stable orbits: the second stride tests how close the
stride-end state is), and the authors' two-stride transitions when the reference files are
present. The measures are those of :mod:`sledmj.validation.compare`.

The convergence study repeats one case over foot masses and timesteps; the gap between the
analytic ``"authors"`` and ``"consistent"`` swing options (the authors' omission of the
tugline from the swing equation) is reported separately, per case.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

from sledmj import config
from sledmj.atomic import json_safe
from sledmj.validation.cases import PINNED_GALLOPS, Case, Unsolved, pinned_gallop, solved_gallops, transition_cases
from sledmj.validation.compare import Comparison, run_case, swing_option_gap

#: Foot masses and timesteps of the convergence study.
FOOT_MASSES = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4)
TIMESTEPS = (1e-3, 5e-4, 2.5e-4, 1e-4)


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


@dataclass
class Report:
    cases: list[Comparison] = field(default_factory=list)
    convergence: list[dict[str, float]] = field(default_factory=list)
    swing_option_gap: list[dict[str, Any]] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON types; a measure that could not be taken (a failed case) is ``null``."""
        return json_safe({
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

        results = [c for c in self.cases if c.name.startswith("result ")]
        one = [c for c in self.cases if c.name.endswith(" x1")]
        two = [c for c in self.cases if not c.name.endswith(" x1") and c not in results]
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
            "results": len(results),
            "results_failing": {c.name: c.message for c in results if not c.meets_targets()},
            "event_error_max_results": worst("event_error_max", results),
            "swing_gap_one_stride": [min(gap1), max(gap1)] if gap1 else [],
            "swing_gap_two_strides": [min(gap2), max(gap2)] if gap2 else [],
        }


def validate(*, pinned: bool = False, templates_dir: Path | None = None, reference_dir: Path | None = None,
             results_dir: Path | None = None,
             with_convergence: bool = True, convergence_case: str | None = None,
             mujoco_settings: dict[str, Any] | None = None, log=None, with_reference: bool = True,
             with_results: bool = True) -> Report:
    """Run the cross-validation (and the convergence study); the MuJoCo engine's defaults unless
    ``mujoco_settings`` (keywords of :class:`~sledmj.engines.mujoco.MujocoEngine`) say otherwise.

    ``with_reference=False`` leaves out, on request, what needs the authors' reference files
    (the transitions and the anchor starts); the command line refuses a missing folder otherwise."""
    from sledmj.engines.mujoco import MujocoEngine

    log = log or (lambda s: None)
    templates_dir = config.templates_dir() if templates_dir is None else templates_dir
    reference_dir = config.reference_dir() if reference_dir is None else reference_dir
    found: list[Case | Unsolved] = []
    if not pinned and any(Path(templates_dir).glob("*.json")):
        log("periodic gallops (analytic solver, consistent swing):")
        found = solved_gallops(templates_dir, reference_dir=reference_dir, results_dir=results_dir,
                               friction=(mujoco_settings or {}).get("friction"), log=log, with_reference=with_reference)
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
    if with_reference and (Path(reference_dir) / "anchor-solutions").is_dir():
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
    if with_results:  # every committed result re-simulated on MuJoCo (sledmj.validation.results)
        from sledmj.validation.results import validate_results

        log("committed results (MuJoCo forward vs the analytic forward run, the results' own options):")
        report.cases += validate_results(config.results_dir() if results_dir is None else results_dir,
                                         mujoco_settings=settings, log=log)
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
