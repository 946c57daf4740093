"""The stability of the committed gallops: a Markdown table and the multipliers figure.

``python -m sledmj.reports.stability [--results-dir DIR] [--plot F.png] [--json]`` computes the
Floquet multipliers (exact forward-mode sensitivities, ``docs/stability.md``) of every committed
single-stride gait result, prints the table the fit report carries, and draws the multipliers of
each dog's gallops against the unit circle.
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


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.reports.stability", "Stability of the committed single-stride gallops.")
    p.add_argument("--results-dir", default=None, help="the committed results (default: fitting/results)")
    p.add_argument("--cases-dir", default=None, help="the fit cases (default: fitting/cases)")
    p.add_argument("--plot", default=None, metavar="F.png")
    common.add_json(p)
    p.set_defaults(runner=run)
    return p


def run(args: argparse.Namespace) -> int:
    from sledmj import config
    from sledmj.fit.cases import list_cases, load_case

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
