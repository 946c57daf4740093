"""The stability of the committed gallops: a Markdown table and the multipliers figure.

``python -m sledmj.reports.stability [--results-dir DIR] [--plot F.png] [--json]`` computes the
Floquet multipliers (exact forward-mode sensitivities, ``docs/stability.md``) of every committed
single-stride gait result, prints the table the fit report carries, and draws the multipliers of
each dog's gallops against the unit circle.

``python -m sledmj.reports.stability --margin fitting/stability`` prints instead the tables of
the stability-margin experiment (``python -m sledmj.stability margin ... --out``, one JSON file a
gallop): the trade-off of the Table II scores against the spectral radius and the spread of the
radius over near-equal optima (``docs/stability.md`` section 5).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sledmj.cli import common


def analyse(path: Path):
    """The :class:`sledmj.stability.Floquet` of the gallop in result file ``path``."""
    from sledmj.io.solution import load_solution
    from sledmj.stability import floquet

    sol = load_solution(path)
    return floquet(sol.model, sol.state0)


def stability_lines(results: Sequence[tuple[str, str, Path]]) -> list[str]:
    """The report's section for ``(case, template, result file)`` triples of single-stride fits."""
    from sledmj.stability.floquet import ReturnMapError

    lines = [
        "## Stability of the fitted gallops",
        "",
        "Floquet multipliers of the apex return map (exact forward-mode sensitivities; the neutral +1 of",
        "the speed family left out of the spectral radius; `python -m sledmj.stability --solution <result>`).",
        "",
        "| case | template | spectral radius | stable | largest multipliers (modulus) |",
        "|---|---|---|---|---|",
    ]
    for case, template, path in results:
        try:
            f = analyse(path)
        except ReturnMapError as exc:
            lines.append(f"| {case} | {template} | not computed ({exc}) | | |")
            continue
        mods = [abs(z) for k, z in enumerate(f.multipliers) if k != f.neutral][:4]
        lines.append(f"| {case} | {template} | {f.spectral_radius:.3f} | {'yes' if f.stable else 'no'} | "
                     f"{', '.join(f'{m:.3f}' for m in mods)} |")
    lines += ["", "Every gallop is unstable as a passive orbit; the README's 'Stability of the gallops' says what",
              "that means for the study's multistable repertoire.", ""]
    return lines


def multipliers_figure(by_dog: dict[str, dict[str, Any]], *, fig=None):
    """One panel per dog: ``by_dog[dog][label] = Floquet``; returns the figure."""
    from sledmj.figures.floquet import multipliers_plot
    from sledmj.figures.style import new_figure

    if fig is None:
        fig, axes = new_figure(6.5 * len(by_dog), 6.5, 1, len(by_dog))
    else:
        axes = fig.subplots(1, len(by_dog))
    axes = axes if hasattr(axes, "__len__") else [axes]
    for ax, (dog, fl) in zip(axes, by_dog.items()):
        multipliers_plot({k: f.multipliers for k, f in fl.items()}, neutral={k: f.neutral for k, f in fl.items()},
                         ax=ax, title=f"{dog}: Floquet multipliers of the committed gallops")
    return fig


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and v == v and abs(v) != float("inf")


def margin_lines(docs: Sequence[dict]) -> list[str]:
    """Markdown tables of stability-margin records (the JSON of ``python -m sledmj.stability margin``)."""

    def row(case: str, label: str, p: dict) -> str:
        sc = p["scores"]
        fw = p.get("forward", {})
        return (f"| {case} | {label} | {p['spectral_radius']:.3f} | {p.get('volume', float('nan')):.3f} | "
                f"{sc['R2_T']:.4f} | {sc['R2_F']:.4f} | {sc['R2_D']:.4f} | {sc['R2_w']:.4f} | {sc['residual_norm']:.0e} | "
                f"{'yes' if p['all_floors'] else 'no'} | {fw.get('verdict', '?')} ({fw.get('rate', float('nan')):.3f}) |")

    lines = ["| case | target (w_s) | rho | volume | R2_T | R2_F | R2_D | R2_w | abs R | floors met | forward runs (rate) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for d in docs:
        lines.append(row(d["case"], "committed", d["start"]))
        for t in d["targets"]:
            r = t["result"]
            lines.append(row(d["case"], f"{t['target']:g} ({r['weight']:g})", r))
    lines += ["", "| case | committed rho | lowest rho, floors met | its R2_w | lowest rho, any | its R2_w | "
              "near-equal optima (n) | their rho | best R2_w |", "|---|---|---|---|---|---|---|---|---|"]
    for d in docs:
        pts = [d["start"], *[r for t in d["targets"] for r in t["runs"]]]
        pts = [p for p in pts if _finite(p["spectral_radius"]) and _finite(p["scores"].get("residual_norm"))
               and p["scores"]["residual_norm"] <= 1e-6]
        met = [p for p in pts if p["all_floors"]]
        lo_met = min(met, key=lambda p: p["spectral_radius"]) if met else None
        lo = min(pts, key=lambda p: p["spectral_radius"])
        sp = d.get("spread", {})
        near = (f"{sp['near_equal']} | {sp['rho_min']:.3f}-{sp['rho_max']:.3f} | {sp['best_R2_w']:.4f}"
                if sp.get("near_equal") else "0 | | ")
        lines.append(f"| {d['case']} | {d['start']['spectral_radius']:.3f} | "
                     + (f"{lo_met['spectral_radius']:.3f} | {lo_met['scores']['R2_w']:.4f}" if lo_met else "none | ")
                     + f" | {lo['spectral_radius']:.3f} | {lo['scores']['R2_w']:.4f} | {near} |")
    fws = [p.get("forward", {}) for d in docs
           for p in [d["start"], *[r for t in d["targets"] for r in t["runs"]], *d.get("samples", [])]
           if _finite(p["spectral_radius"])]
    unstable = [p for d in docs for p in [d["start"], *[r for t in d["targets"] for r in t["runs"]], *d.get("samples", [])]
                if _finite(p["spectral_radius"]) and not p["stable"]]
    grows = sum(1 for p in unstable if p.get("forward", {}).get("verdict") == "grows")
    errs = sorted(f["linear_error"] for f in fws if _finite(f.get("linear_error")))
    failed = sum(1 for d in docs for p in d.get("samples", []) if not _finite(p["spectral_radius"]))
    lines += ["", f"Verdicts checked against perturbed forward runs: {len(fws)} verdicts ({len(unstable)} unstable); "
              f"the perturbed runs grow on {grows} of the {len(unstable)} unstable ones; they follow the linearisation "
              f"to 5 % on {sum(e <= 0.05 for e in errs)}, to 25 % on {sum(e <= 0.25 for e in errs)} of {len(errs)} "
              f"(worst {errs[-1] if errs else float('nan'):.2f}); all criteria together ('agrees'): "
              f"{sum(bool(f.get('agrees')) for f in fws)} of {len(fws)}; {failed} samples whose refit left the "
              "model's domain have no verdict.", ""]
    return lines


def margin_figure(docs: Sequence[dict], *, score: str = "R2_w", low: float = 0.9):
    """R2_w against rho of every periodic point of the margin records (points with ``score`` below
    ``low`` left out, to keep the near-equal region readable); returns the figure."""
    from sledmj.figures.floquet import tradeoff_plot
    from sledmj.figures.style import new_figure

    def pts(rows):
        return [(p["spectral_radius"], p["scores"][score]) for p in rows
                if _finite(p["spectral_radius"]) and _finite(p["scores"].get(score)) and p["scores"][score] >= low
                and p["scores"]["residual_norm"] <= 1e-6]

    curves = {d["case"]: {"committed": pts([d["start"]]),
                          "margin": pts(sorted((r for t in d["targets"] for r in t["runs"]),
                                               key=lambda p: -p["spectral_radius"])),
                          "optima": pts(d.get("samples", []))} for d in docs}
    fig, ax = new_figure(8.0, 5.5)
    tradeoff_plot(curves, ax=ax, score=score, title=f"{score} against the spectral radius (periodic fits, {score} >= {low})")
    return fig


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.reports.stability", "Stability of the committed single-stride gallops.")
    p.add_argument("--results-dir", default=None, help="the committed results (default: fitting/results)")
    p.add_argument("--cases-dir", default=None, help="the fit cases (default: fitting/cases)")
    p.add_argument("--plot", default=None, metavar="F.png")
    p.add_argument("--margin", default=None, metavar="DIR",
                   help="print the tables of the stability-margin records in DIR (e.g. fitting/stability) instead")
    common.add_json(p)
    p.set_defaults(runner=run)
    return p


def run(args: argparse.Namespace) -> int:
    from sledmj import config
    from sledmj.fit.cases import list_cases, load_case

    if args.margin is not None:
        import json

        folder = Path(args.margin)
        if not folder.is_dir():
            raise common.UsageError(f"--margin {folder}: no such folder")
        docs = [json.loads(f.read_text()) for f in sorted(folder.glob("*.json"))]
        if args.plot:
            common.save_figure(margin_figure(docs), args.plot, dpi=150)
        if args.json:
            common.print_json({"margin": docs})
        else:
            print("\n".join(margin_lines(docs)))
        return 0
    results, cases = config.results_dir(args.results_dir), config.cases_dir(args.cases_dir)
    rows, by_dog = [], {}
    for name in list_cases(cases):
        c = load_case(name, cases)
        path = results / f"{c.name}.json"
        if c.kind != "gait" or not path.is_file():
            continue
        f = analyse(path)
        dog = "Individual 1" if c.name.startswith("ind1") else "Individual 2" if c.name.startswith("ind2") else "other"
        by_dog.setdefault(dog, {})[f"{c.name} ({c.template_name})"] = f
        rows.append({"case": c.name, "template": c.template_name, **f.to_json_dict()})
    if args.plot:
        common.save_figure(multipliers_figure(by_dog), args.plot, dpi=150)
    if args.json:
        common.print_json({"gallops": rows})
    else:
        for r in rows:
            print(f"{r['case']} ({r['template']}): spectral radius {r['spectral_radius']:.3f}, "
                  f"{'stable' if r['stable'] else 'unstable'}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
