"""Milliseconds per stride of the MuJoCo engine: the defaults beside the earlier settings, in one run.

    python benchmarks/bench_mujoco.py [--repeat 7] [--case NAME ...] [--baseline-rev REV] [--quick] [--only TEXT ...]
    python benchmarks/bench_mujoco.py --convergence [--case NAME ...]   (the README's table)
    python benchmarks/bench_mujoco.py --profile [--repeat 7] [--preset fast]   (where a stride's CPU time goes)
    python benchmarks/bench_mujoco.py --convergence --preset fast   (the table with a preset's other settings)
    python benchmarks/bench_mujoco.py --convergence --before   (with the settings before dt 1.6e-3)
    python benchmarks/bench_mujoco.py --checks   (the default's gates for the settings tried)
    python benchmarks/bench_mujoco.py --fd-jacobian [--repeat 3]   (a fit's differences, batched or not)

Each configuration simulates each case (a pinned gallop over two strides, or a committed result
``fitting/results/<name>.json`` over its own strides) through ``engine.simulate`` (model build,
native rollouts, event location, output) and through a prepared runner (the compiled model
reused, as in a fit whose geometry does not change). Times are per stride, as wall-clock and as
CPU time of this process (the better measure on a shared machine), each the **median** over
``--repeat`` rounds taken round-robin over the configurations, so that load spikes hit every
configuration alike. ``steps``: native steps kept per stride; ``rolled``: steps computed per
stride (a block is cut at an event; the rest is thrown away); ``events``: the largest touchdown
/ liftoff error against the analytic engine (the same model options) in % of a stride, over
the cases. The load average at the start and end is printed: on a shared 2-core machine it
says how far the times are from an idle machine's.

``--baseline-rev REV`` adds the engine package of a git revision (``sledmj/engines/mujoco/`` and
``models/quad_load.xml`` at REV, imported beside today's, on today's model code) with that
revision's defaults: e.g. 0810148, the engine before the bit-for-bit cuts of docs/mujoco-model.md
section 4 ("Where the time goes"); 3aa38f0, the engine that switched the model at step boundaries
(dt 5e-4, Newton, damping ratio 4, hard leg stop: its defaults; its package falls back to its
``engine.py`` on today's package if it no longer imports).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from sledmj.engines.analytic import AnalyticEngine
from sledmj.engines.mujoco import PRESETS, MujocoEngine
from sledmj.validation import compare, pinned_gallop

ROOT = Path(__file__).resolve().parents[1]
#: The defaults until issue 15's last step (dt 1e-3, contact time constant 2 steps = 2e-3, 8 PGS sweeps).
BEFORE = dict(timestep=1e-3, contact_steps=2.0, iterations=8)
#: The settings of the engine before events were applied inside steps (README, 3aa38f0).
EARLIER = dict(timestep=5e-4, solver="newton", contact_steps=2.0, iterations=8, contact_dampratio=4.0, leg_stop="limit",
               adaptive_blocks=False, block_steps=40)
VARIANTS: list[tuple[str, dict]] = [
    ("defaults (dt 1.6e-3, contact tc 2e-3 = 1.25 steps, 20 PGS sweeps)", {}),
    ("defaults before (dt 1e-3, contact 2 steps, 8 PGS sweeps)", BEFORE),
    ("earlier settings (dt 5e-4, Newton, ratio 4, limit, blocks 40)", EARLIER),
    ("dt 5e-4, contact 2 steps, 8 sweeps", {**BEFORE, "timestep": 5e-4}),
    ("dt 2e-3, contact 2 steps, 8 sweeps", {**BEFORE, "timestep": 2e-3}),
    ("preset 'fast' (dt 2e-3, contact 2 steps, 20 PGS sweeps, liftoff arm 1e-3 l)", PRESETS["fast"]),
    ("dt 1.5e-3, contact 2 steps, 8 sweeps", {**BEFORE, "timestep": 1.5e-3}),
    ("dt 1.5e-3, contact tc 2e-3 (4/3 steps), 20 PGS sweeps", dict(timestep=1.5e-3, contact_steps=4 / 3)),
    ("solver Newton", {"solver": "newton"}),
    ("leg stop: limit row", {"leg_stop": "limit"}),
    ("fixed blocks of 40", {"adaptive_blocks": False, "block_steps": 40}),
    ("damping ratio 4", {"contact_dampratio": 4.0}),
    ("integrator rk4", {"integrator": "rk4"}),
]
QUICK = {VARIANTS[0][0], VARIANTS[1][0], VARIANTS[2][0]}
DEFAULT_CASES = ("individual_2_RotL", "ind1-rotl-tranr")


def load_case(name: str):
    """(model, state0, strides) of a pinned gallop (two strides) or a committed result."""
    path = ROOT / "fitting" / "results" / f"{name}.json"
    if path.is_file():
        from sledmj.io.solution import load_solution

        sol = load_solution(path)
        return sol.model, sol.state0, sol.n_strides
    case = pinned_gallop(name)
    return case.model_for(2), case.state0, 2


#: Where ``--baseline-rev`` keeps the engine package of a revision (written once, so that its
#: compiled kernels' numba cache stays valid between runs).
BASELINE_DIR = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "sledmj-bench"


def _git_show(rev: str, path: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"], check=True, capture_output=True,
                          text=True).stdout


def baseline_engine_class(rev: str):
    """``MujocoEngine`` of the whole engine package ``sledmj/engines/mujoco`` at git revision ``rev``
    (with that revision's ``models/quad_load.xml``), imported as its own package beside today's:
    the engine, its run, events, kernels and spec as they were, on today's model code. A revision
    whose package does not import on today's tree falls back to its ``engine.py`` alone on today's
    package (how this option worked before; said on stdout)."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=12", rev], check=True, capture_output=True,
                         text=True).stdout.strip()
    name = f"_sledmj_mujoco_{sha}"
    base = BASELINE_DIR / sha
    pkg = base / "sledmj" / "engines" / name  # spec.py finds ../../../models/quad_load.xml from here
    if not (pkg / "engine.py").is_file():
        files = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "--name-only", rev, "sledmj/engines/mujoco/"],
                               check=True, capture_output=True, text=True).stdout.split()
        BASELINE_DIR.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=BASELINE_DIR))
        (tmp / "pkg").mkdir()
        for f in files:
            if f.endswith(".py"):
                text = _git_show(rev, f).replace("sledmj.engines.mujoco", name)
                (tmp / "pkg" / Path(f).name).write_text(text)
        (base / "models").mkdir(parents=True, exist_ok=True)
        (base / "models" / "quad_load.xml").write_text(_git_show(rev, "models/quad_load.xml"))
        pkg.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp / "pkg", pkg)  # whole, or not at all
    if str(pkg.parent) not in sys.path:
        sys.path.insert(0, str(pkg.parent))
    try:
        return importlib.import_module(f"{name}.engine").MujocoEngine
    except ImportError as e:
        print(f"(the engine package at {rev} does not import on today's tree: {e}; its engine.py alone, on today's package)")
    src = _git_show(rev, "sledmj/engines/mujoco/engine.py")
    tmp = Path(tempfile.mkdtemp()) / f"engine_{sha}.py"
    tmp.write_text(src)
    spec = importlib.util.spec_from_file_location(f"sledmj_mujoco_engine_{sha}", tmp)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod.MujocoEngine


class Counter:
    """Counts the steps computed by the engine's native blocks (``rolled``), today's and a baseline
    package's (:meth:`patch` its ``_Run``)."""

    def __init__(self):
        from sledmj.engines.mujoco import run as R

        self.steps = 0
        self.patch(R._Run)

    def patch(self, run_class) -> None:
        counter, orig = self, run_class.roll

        def roll(run, cur, n):
            counter.steps += n
            return orig(run, cur, n)

        run_class.roll = roll


CONVERGENCE_CASES = ("ind1-rotl", "ind2-rotl", "ind1-rotl-tranr", "ind1-tranr-rotl", "individual_2_RotL",
                     "individual_2_TranR")
CONVERGENCE_DTS = (2e-3, 1.6e-3, 1e-3, 5e-4, 2.5e-4, 1e-4)


def convergence_table(names, dts=CONVERGENCE_DTS, engine_class=MujocoEngine, rough_dt=1.6e-3, **kw) -> str:
    """Markdown: per case and timestep, the largest event error against the analytic engine (% of
    its stride, over every stride) / tugline R^2; and the events' roughness in the step: the
    largest second difference of any event time over six timesteps dt (1 ... 1.01), % of a stride
    (a model switched at the next step boundary jumps by up to dt between neighbours)."""
    lines = ["| case | " + " | ".join(f"dt {dt:g}" for dt in dts) + f" | roughness at dt {rough_dt:g} |",
             "|---|" + "---|" * (len(dts) + 1)]
    for name in names:
        model, s0, k = load_case(name)
        ref = AnalyticEngine().simulate(model, s0, k)
        cells = []
        for dt in dts:
            tr = engine_class(timestep=dt, **kw).simulate(model, s0, k)
            if not tr.success:
                cells.append("failed")
                continue
            c = compare(ref, tr, model)
            cells.append(f"{100 * c.event_error_max:.3f} % / {c.force_r2:.5f}")
        ev = np.array([engine_class(timestep=rough_dt * f, **kw).simulate(model, s0, k).events[:, :-1].ravel()
                       for f in np.linspace(1.0, 1.01, 6)])
        rough = np.abs(np.diff(ev, 2, axis=0)).max() / ref.events[0, -1]
        lines.append(f"| {name}{'' if (ROOT / 'fitting' / 'results' / f'{name}.json').is_file() else ' (gallop)'}, {k} "
                     f"stride{'s' if k > 1 else ''} | " + " | ".join(cells) + f" | {100 * rough:.4f} % |")
    return "\n".join(lines)


#: Settings tried for the default (``--checks``): the defaults before, timesteps with the contacts'
#: time constant in steps (2) or held at 2e-3, and the fast preset.
CANDIDATES: list[tuple[str, dict]] = [
    ("defaults", {}),
    ("before: dt 1e-3, contact 2 steps, 8 sweeps", BEFORE),
    *[(f"dt {dt:g}, contact 2 steps, 20 sweeps", dict(timestep=dt, contact_steps=2.0, iterations=20))
      for dt in (1.25e-3, 1.5e-3, 1.75e-3, 2e-3)],
    *[(f"dt {dt:g}, contact tc 2e-3 ({2e-3 / dt:.3g} steps), 20 sweeps", dict(timestep=dt, contact_steps=2e-3 / dt,
                                                                                  iterations=20))
      for dt in (1.5e-3, 1.6e-3, 1.75e-3)],
    ("dt 1.6e-3, contact tc 2e-3, 8 sweeps", dict(iterations=8)),
    ("preset 'fast'", PRESETS["fast"]),
    ("preset 'fast', integrator implicitfast", {**PRESETS["fast"], "integrator": "implicitfast"}),
]


def checks_table(candidates=CANDIDATES) -> str:
    """Markdown: per setting, the gates a default must pass besides ``validate``: the pinned two-stride
    gallops of the convergence table (< 0.5 % of a stride), three committed results, and the authors'
    Octave run of P3_Individual_2_TR with their swing option (largest event error over its stride, < 1e-3)."""
    from sledmj.config import folder
    from sledmj.io.anchor import load_anchor
    from sledmj.model.layout import N_EVENT_COLUMNS, T_STRIDE

    names = ["individual_2_RotL", "individual_2_TranR", "ind1-rotl-tranr", "ind2-rotl", "ind1-tranr-rotl"]
    cases = [(n, *load_case(n)) for n in names]
    refs = [AnalyticEngine().simulate(m, s0, k) for _, m, s0, k in cases]
    ref_dir = folder("reference")
    octave = None
    if (ref_dir / "octave-runs" / "P3_Individual_2_TR.npz").is_file():
        sol = load_anchor(ref_dir / "anchor-solutions" / "P3_Individual_2_TR.mat")
        p = np.load(ref_dir / "octave-runs" / "P3_Individual_2_TR.npz")["P"][0, :N_EVENT_COLUMNS]
        octave = (sol.model, sol.state0, p, T_STRIDE)
    lines = ["| setting | " + " | ".join(names) + " | Octave run |", "|---|" + "---|" * (len(names) + 1)]
    for label, kw in candidates:
        eng, cells = MujocoEngine(**kw), []
        for (name, m, s0, k), ref in zip(cases, refs):
            tr = eng.simulate(m, s0, k)
            cells.append(f"{100 * compare(ref, tr, m).event_error_max:.3f} %" if tr.success else "failed")
        if octave is None:
            cells.append("(no reference)")
        else:
            m, s0, p, t = octave
            tr = eng.simulate(m, s0, 1)
            cells.append(f"{np.abs((tr.events[0] - p) / p[t]).max():.2e}" if tr.success else "failed")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def profile(cases, repeat: int, preset: str | None = None) -> str:
    """CPU time per stride of the defaults (or of a preset) split into the native rollout calls (by the number of
    foot contacts active at each block's end) and everything else (Python: scan, event location,
    switches, samples, model build)."""
    from sledmj.engines.mujoco import run as R

    eng, strides = (MujocoEngine.preset(preset) if preset else MujocoEngine()), sum(k for *_, k in cases)
    acc = {"native": 0.0}
    per = {}

    class Timed:
        def __init__(self, inner):
            self.inner = inner

        def rollout(self, ms, ds, *a, **kw):
            c0 = time.process_time()
            out = self.inner.rollout(ms, ds, *a, **kw)
            c = time.process_time() - c0
            acc["native"] += c
            key = int(ds[0].ncon)
            t, n = per.get(key, (0.0, 0))
            per[key] = (t + c, n + int(kw["nstep"]))
            return out

    for _, m, s0, k in cases:
        eng.simulate(m, s0, k)
    plain = R._ROLLOUT
    c0 = time.process_time()
    for _ in range(repeat):
        for _, m, s0, k in cases:
            eng.simulate(m, s0, k)
    total_plain = (time.process_time() - c0) / repeat / strides
    R._ROLLOUT = Timed(plain)
    try:
        c0 = time.process_time()
        for _ in range(repeat):
            for _, m, s0, k in cases:
                eng.simulate(m, s0, k)
        total = (time.process_time() - c0) / repeat / strides
    finally:
        R._ROLLOUT = plain
    native = acc["native"] / repeat / strides
    lines = [f"CPU ms per stride: {1e3 * total_plain:.1f} (timed: {1e3 * total:.1f}); native rollout calls {1e3 * native:.1f} "
             f"({100 * native / total:.0f} %), the rest (Python) {1e3 * (total - native):.1f}"]
    for key in sorted(per):
        t, n = per[key]
        lines.append(f"  blocks ending with {key} foot contact(s): {n / repeat / strides:6.0f} steps a stride, "
                     f"{1e6 * t / n:5.2f} us a step")
    return "\n".join(lines)


def fd_jacobian_timing(name: str, repeat: int) -> str:
    """Forward differences of a MuJoCo fit's residuals (the committed ``<name>.json``, forward
    mode): one by one against one ``simulate_batch`` call (:mod:`sledmj.fit.batched`), medians."""
    from dataclasses import replace

    from sledmj.fit.batched import batched_fd_jacobian
    from sledmj.fit.cases import load_case as load_fit_case
    from sledmj.fit.pipeline import build_target
    from sledmj.fit.problem import FitProblem
    from sledmj.io.solution import load_solution
    from sledmj.solvers.steps import fd_jacobian

    case = load_fit_case(name.removesuffix("-mujoco"))
    p = FitProblem.from_solution(load_solution(ROOT / "fitting" / "results" / f"{name}.json"), build_target(case),
                                 replace(case.weights, residual=1e2), kind=case.kind, mode="forward",
                                 engine=MujocoEngine(), free_state=case.free_state)
    x = p.x0()
    r0 = p.residuals(x)
    t = {"one by one": [], "batch": []}
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        J1 = fd_jacobian(p.residuals, x, r0, p.lower, p.upper, 1e-6)
        t["one by one"].append((time.perf_counter() - w0, time.process_time() - c0))
        w0, c0 = time.perf_counter(), time.process_time()
        J2 = batched_fd_jacobian(p, p.residuals, x, r0, 1e-6)[1]
        t["batch"].append((time.perf_counter() - w0, time.process_time() - c0))
    same = "equal" if np.array_equal(J1, J2) else f"differ by {np.abs(J1 - J2).max():.1e}"
    cells = [f"{k}: wall {np.median([a for a, _ in v]):.2f} s, CPU {np.median([b for _, b in v]):.2f} s" for k, v in t.items()]
    return f"{name}: {x.size} columns x {p.n_strides} strides; " + "; ".join(cells) + f"; Jacobians {same}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--case", action="append", default=None, help="a pinned gallop or a committed result (repeatable)")
    p.add_argument("--baseline-rev", default=None, help="also time the engine module of this git revision")
    p.add_argument("--quick", action="store_true", help="only the defaults and the earlier settings")
    p.add_argument("--only", action="append", default=None, metavar="TEXT",
                   help="only the configurations whose label contains TEXT (repeatable; the defaults always run)")
    p.add_argument("--convergence", action="store_true", help="print the convergence-with-dt table instead")
    p.add_argument("--profile", action="store_true", help="print where the defaults' CPU time goes instead")
    p.add_argument("--preset", default=None, choices=sorted(PRESETS), help="--profile/--convergence: that preset's settings")
    p.add_argument("--checks", action="store_true", help="print the default's gates for the CANDIDATES settings instead")
    p.add_argument("--before", action="store_true", help="--convergence: the settings before dt 1.6e-3 (BEFORE)")
    p.add_argument("--fd-jacobian", action="store_true", help="time a MuJoCo fit's differences, batched or not")
    args = p.parse_args(argv)
    if args.fd_jacobian:
        print(f"mujoco {mujoco.__version__}, load average {os.getloadavg()[0]:.2f}; batch on 2 threads")
        for name in args.case or ["ind1-tranr-rotl-mujoco"]:
            print(fd_jacobian_timing(name, args.repeat))
        print(f"load average at the end {os.getloadavg()[0]:.2f}")
        return 0
    if args.checks:
        print(f"event error (max over strides, % of a stride) against the analytic engine; mujoco {mujoco.__version__}")
        print(checks_table())
        return 0
    if args.profile:
        names = args.case or list(DEFAULT_CASES)
        print(f"mujoco {mujoco.__version__}, load average {os.getloadavg()[0]:.2f}; {', '.join(names)}")
        print(profile([(n, *load_case(n)) for n in names], args.repeat, args.preset))
        print(f"load average at the end {os.getloadavg()[0]:.2f}")
        return 0
    if args.convergence:
        names = args.case or list(CONVERGENCE_CASES)
        print(f"event error (max over strides, % of a stride) / tugline R2 against the analytic engine; mujoco {mujoco.__version__}")
        if args.preset:
            print(f"preset {args.preset!r}: {PRESETS[args.preset]}")
        kw = {k: v for k, v in PRESETS[args.preset].items() if k != "timestep"} if args.preset else {}
        if args.before:
            print(f"the settings before: {BEFORE}")
            kw = {k: v for k, v in BEFORE.items() if k != "timestep"}
        print(convergence_table(names, rough_dt=PRESETS[args.preset]["timestep"] if args.preset else 1e-3 if args.before
                                else 1.6e-3, **kw))
        if args.baseline_rev:
            print(f"\nthe engine at {args.baseline_rev} (its settings but the timestep):")
            Old = baseline_engine_class(args.baseline_rev)
            print(convergence_table(names, engine_class=Old, rough_dt=1e-3, solver="newton", contact_steps=2.0,
                                    contact_dampratio=4.0, leg_stop="limit"))
        return 0

    names = args.case or list(DEFAULT_CASES)
    cases = [(n, *load_case(n)) for n in names]
    refs = [AnalyticEngine().simulate(m, s0, k) for _, m, s0, k in cases]
    strides = sum(k for *_, k in cases)
    load0 = os.getloadavg()
    print(f"cases {', '.join(f'{n} ({k} strides)' for n, _, _, k in cases)}; mujoco {mujoco.__version__}, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average {load0[0]:.2f} "
          f"{load0[1]:.2f} {load0[2]:.2f}; medians of {args.repeat} rounds")
    configs = []
    counter = Counter()
    for label, kw in VARIANTS:
        if args.quick and label not in QUICK:
            continue
        if args.only and label != VARIANTS[0][0] and not any(t in label for t in args.only):
            continue
        configs.append([label, MujocoEngine(**kw)])
    if args.baseline_rev:
        Old = baseline_engine_class(args.baseline_rev)
        run_mod = sys.modules.get(Old.__module__.rsplit(".", 1)[0] + ".run")
        if run_mod is not None and run_mod.__name__ != "sledmj.engines.mujoco.run":
            counter.patch(run_mod._Run)
        configs.insert(1, [f"engine at {args.baseline_rev} (its defaults)", Old()])
    rows = []
    for label, engine in configs:
        errs, steps, ok = [], 0, True
        counter.steps = 0
        for (name, model, s0, k), ref in zip(cases, refs):
            tr = engine.simulate(model, s0, k)  # also warms up
            steps += tr.rhs_evaluations
            if tr.success:
                errs.append(compare(ref, tr, model).event_error_max)
            else:
                ok = False
                errs.append(np.nan)
        runners = [engine.prepare(model) for _, model, _, _ in cases]
        rows.append(dict(label=label, engine=engine, runners=runners, wall=[], cpu=[], wall_r=[], cpu_r=[],
                         steps=steps / strides, rolled=counter.steps / strides if counter.steps else np.nan,
                         events=max(errs), ok=ok))
    for _ in range(args.repeat):
        for r in rows:
            w0, c0 = time.perf_counter(), time.process_time()
            for name, model, s0, k in cases:
                r["engine"].simulate(model, s0, k)
            r["wall"].append((time.perf_counter() - w0) / strides)
            r["cpu"].append((time.process_time() - c0) / strides)
            w0, c0 = time.perf_counter(), time.process_time()
            for (name, model, s0, k), run in zip(cases, r["runners"]):
                run.simulate(None, s0.vector, k)
            r["wall_r"].append((time.perf_counter() - w0) / strides)
            r["cpu_r"].append((time.process_time() - c0) / strides)
    lw = max(62, *(len(r["label"]) for r in rows))
    head = (f"{'configuration':{lw}s} {'wall':>6s} {'CPU':>6s} {'runner':>7s} {'r. CPU':>7s} {'steps':>6s} {'rolled':>6s}"
            f" {'events':>8s}")
    print(head + "\n" + "-" * len(head))
    for r in rows:
        med = {k: 1e3 * float(np.median(r[k])) for k in ("wall", "cpu", "wall_r", "cpu_r")}
        acc = f"{100 * r['events']:7.3f}%" if r["ok"] else "  FAILED"
        print(f"{r['label']:{lw}s} {med['wall']:6.1f} {med['cpu']:6.1f} {med['wall_r']:7.1f} {med['cpu_r']:7.1f}"
              f" {r['steps']:6.0f} {r['rolled']:6.0f} {acc}")
    load1 = os.getloadavg()
    print(f"ms per stride (medians); runner: compiled model reused; load average at the end {load1[0]:.2f} "
          f"{load1[1]:.2f} {load1[2]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
