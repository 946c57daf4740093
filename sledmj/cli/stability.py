"""Floquet stability of a periodic gallop: ``python -m sledmj.stability``.

::

    python -m sledmj.stability (--solution F.json | --anchor-solution F.mat)
        [--method exact|fd] [--step H] [--plot F.png] [--json]

    python -m sledmj.stability margin --solution F.json [--case NAME] [--targets 2 1.5 1.2 1]
        [--weights 10 100 1000 10000] [--samples N] [--cold-starts N] [--out F.json [--overwrite]] [--json]

``--json`` prints ``multipliers`` (``[re, im]``, largest modulus first), ``moduli``,
``neutral`` (index of the multiplier taken as the neutral family direction, or -1),
``spectral_radius`` (largest modulus of the others), ``stable``, ``coordinates`` (the section's
14 coordinates: rows and columns of ``monodromy``), ``monodromy``, ``fixed_point_error``
(``|P(s) - s|`` of the stride used), ``method`` and ``seconds``. The mathematics:
``docs/stability.md``.

``margin`` fits the gallop again with a stability margin (:mod:`sledmj.stability.margin`): for
each ``--targets`` value the fit's cost plus ``w_s sum max(0, |lambda| - target)^2`` at each
``--weights`` value in turn, the trade-off curve of the Table II scores against the spectral
radius, every verdict checked against perturbed forward runs; ``--samples N`` also refits ``N``
perturbed starts without the margin (:func:`sledmj.stability.optima.sample_optima`) for the
spread of the spectral radius over near-equal optima, and ``--cold-starts N`` fits the case
from its cold start with seeds 1..N (:func:`sledmj.stability.optima.sample_cold_starts`). ``--out`` writes the whole record as JSON
(atomically; an existing file only with ``--overwrite``); ``--json`` prints it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from sledmj.cli import common


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.stability", "Floquet multipliers of a periodic gallop at the apex section.")
    common.add_solution_source(p)
    p.add_argument("--method", choices=("exact", "fd"), default="exact",
                   help="exact forward-mode sensitivities (default) or central differences of the return map")
    p.add_argument("--step", type=float, default=1e-5, help="relative step of --method fd (default 1e-5)")
    p.add_argument("--plot", metavar="F.png", default=None, help="draw the multipliers against the unit circle")
    common.add_json(p)
    p.set_defaults(runner=run)
    return p


def run(args: argparse.Namespace) -> int:
    from sledmj.stability import floquet
    from sledmj.stability.floquet import ReturnMapError

    sol = common.load_solution_source(args)
    if not (args.step > 0 and args.step < 0.1):
        raise common.UsageError(f"--step must be in (0, 0.1), got {args.step}")
    try:
        f = floquet(sol.model, sol.state0, method=args.method, step=args.step)
    except ReturnMapError as exc:
        raise common.Failed(f"{sol.name}: the return map cannot be differentiated here: {exc}") from None
    if args.plot:
        _plot(f, sol.name, args.plot)
    doc = {"solution": sol.name, **f.to_json_dict()}
    if args.json:
        common.print_json(doc)
    else:
        verdict = "stable" if f.stable else "unstable"
        print(f"{sol.name}: spectral radius {f.spectral_radius:.4f} ({verdict} passive orbit), "
              f"{len(f.multipliers)} multipliers, neutral {'+1 at index ' + str(f.neutral) if f.neutral >= 0 else 'none'}")
    return 0


def _plot(f, name: str, path: str) -> None:
    from sledmj.figures.floquet import multipliers_plot
    from sledmj.figures.style import new_axes

    ax = new_axes(6.0, 6.0)
    multipliers_plot({name: f.multipliers}, neutral={name: f.neutral}, ax=ax,
                     title=f"{name}: Floquet multipliers ({f.method})")
    common.save_figure(ax.figure, path)


def build_margin_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.stability margin",
                      "Refit a single-stride gallop with a stability margin: the trade-off of scores against rho.")
    p.add_argument("--solution", metavar="FILE.json", required=True,
                   help="a committed single-stride gait result (fitting/results/<case>.json)")
    p.add_argument("--case", default=None, help="the fit case (default: the solution's meta 'case')")
    p.add_argument("--cases-dir", default=None, help="the fit cases (default: fitting/cases)")
    p.add_argument("--targets", type=common.positive_float, nargs="+", default=[2.0, 1.5, 1.2, 1.0],
                   help="spectral-radius targets, run in the order given (default 2 1.5 1.2 1)")
    p.add_argument("--weights", type=common.positive_float, nargs="+", default=None,
                   help="penalty weights w_s tried in turn for each target (default 10 100 1000 10000)")
    p.add_argument("--max-iter", type=common.positive_int, default=25, help="iterations of each LM run (default 25)")
    p.add_argument("--samples", type=common.non_negative_int, default=0,
                   help="refits from perturbed starts without the margin (default 0)")
    p.add_argument("--cold-starts", type=common.non_negative_int, default=0,
                   help="also fit the case from its cold start with seeds 1..N (default 0)")
    p.add_argument("--seed", type=common.non_negative_int, default=0, help="seed of the samples' perturbations")
    p.add_argument("--out", default=None, metavar="F.json", help="write the record here (atomically)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    common.add_json(p)
    p.set_defaults(runner=run_margin)
    return p


def run_margin(args: argparse.Namespace) -> int:
    import sys
    import time
    from pathlib import Path

    from sledmj._version import __version__, git_commit
    from sledmj.atomic import atomic_write_json, json_safe
    from sledmj.fit import load_case
    from sledmj.stability.margin import DEFAULT_WEIGHTS, tradeoff
    from sledmj.stability.optima import case_problem, sample_cold_starts, sample_optima, spread

    common.refuse_overwrite(args.out, [("the solution", args.solution)])
    if args.out is not None and Path(args.out).exists() and not args.overwrite:
        raise common.UsageError(f"--out {args.out} exists: give --overwrite to replace it, or another file")
    sol = common.load_solution_file(solution=args.solution)
    name = args.case or sol.meta.get("case")
    if not name:
        raise common.UsageError(f"{args.solution}: the solution names no fit case (meta 'case'): give --case")
    case = load_case(name, args.cases_dir)
    try:
        problem = case_problem(sol, case)
    except ValueError as exc:
        raise common.UsageError(str(exc)) from None
    note = (lambda text: None) if args.quiet else (lambda text: print(f"{case.name}: {text}", file=sys.stderr, flush=True))
    t0 = time.process_time()
    commit = git_commit()
    x0 = problem.x0()
    curve = tradeoff(problem, x0, args.targets, weights=tuple(args.weights or DEFAULT_WEIGHTS), floors=case.check,
                     max_iter=args.max_iter, note=note)
    doc = {"case": case.name, "solution": str(args.solution), "targets_floors": dict(case.targets),
           "decision_names": list(problem.names),
           "weights": list(args.weights or DEFAULT_WEIGHTS), "max_iter": args.max_iter, **curve}
    if args.samples or args.cold_starts:
        samples = sample_optima(problem, case, x0, samples=args.samples, seed=args.seed, note=note) if args.samples else []
        if args.cold_starts:
            samples += sample_cold_starts(case, range(1, args.cold_starts + 1), note=note)
        doc["samples"] = samples
        start = {"sample": "start", "sigma": 0.0, **curve["start"]}
        doc["spread"] = spread([start, *samples])
    doc.update(samples_requested=args.samples, cold_starts=args.cold_starts, seed=args.seed, cpu_seconds=time.process_time() - t0,
               code_version=__version__, git_commit=commit)
    doc = json_safe(doc)
    if args.out is not None:
        try:
            atomic_write_json(args.out, doc)
        except OSError as exc:
            raise common.cannot_write(args.out, exc) from None
    if args.json:
        common.print_json(doc)
    else:
        s = doc["start"]
        print(f"{case.name}: start rho {_num(s['spectral_radius'], '.4f')}, R2_w {_num(s['scores'].get('R2_w'), '.4f')}")
        for row in doc["targets"]:
            r, sc = row["result"], row["result"]["scores"]
            print(f"  target {row['target']:g}: rho {_num(r['spectral_radius'], '.4f')} "
                  f"({'stable' if r['stable'] else 'unstable'}, forward check "
                  f"{'agrees' if r['forward'].get('agrees') else 'DISAGREES'}), "
                  + " ".join(f"{k} {_num(sc.get(k), '.4f')}" for k in ("R2_T", "R2_F", "R2_D", "R2_w"))
                  + f" |R| {_num(sc.get('residual_norm'), '.1e')}, floors {'met' if r['all_floors'] else 'MISSED'}")
        if "spread" in doc:
            sp = doc["spread"]
            print(f"  near-equal optima ({sp.get('near_equal', 0)} within {sp.get('near', 0)} of R2_w): "
                  f"rho {_num(sp.get('rho_min'), '.4f')} to {_num(sp.get('rho_max'), '.4f')}")
    return 0


def _num(v, spec: str) -> str:
    """``v`` formatted, or ``n/a`` for a missing value (JSON null: a point without a verdict)."""
    return "n/a" if v is None else format(v, spec)


def main(argv: Sequence[str] | None = None) -> int:
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["margin"]:
        return common.run(build_margin_parser, args[1:])
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
