"""Floquet stability of a periodic gallop: ``python -m sledmj.stability``.

::

    python -m sledmj.stability (--solution F.json | --anchor-solution F.mat)
        [--method exact|fd] [--step H] [--plot F.png] [--json]

``--json`` prints ``multipliers`` (``[re, im]``, largest modulus first), ``moduli``,
``neutral`` (index of the multiplier taken as the neutral family direction, or -1),
``spectral_radius`` (largest modulus of the others), ``stable``, ``coordinates`` (the section's
14 coordinates: rows and columns of ``monodromy``), ``monodromy``, ``fixed_point_error``
(``|P(s) - s|`` of the stride used), ``method`` and ``seconds``. The mathematics:
``docs/stability.md``.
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


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
