"""Every sledmj command line, on one shared layer (:mod:`sledmj.cli.common`).

Each tool module has ``build_parser()`` (testable alone), runners of a few lines that call the
library with explicit keywords (the library never sees the argparse namespace) and ``main(argv)``.
``python -m sledmj`` lists the tools; ``sledmj <tool> ...`` (the console script) and
``python -m sledmj.<tool> ...`` run the same ``main``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from importlib import import_module

#: tool -> (module under sledmj.cli, one line on what it does)
TOOLS: dict[str, tuple[str, str]] = {
    "data": ("data", "find or download the published recordings (fetch, where)"),
    "stats": ("stats", "gait statistics of recordings, and their figures"),
    "templates": ("templates", "per-gait and per-transition templates of a recording"),
    "simulate": ("simulate", "re-simulate a solution on an engine, write its trajectory"),
    "fit": ("fit", "fit the model to the templates with NLopt; the fitting report"),
    "validate": ("validate", "cross-validate the MuJoCo engine against the analytic engine"),
    "render": ("render", "offscreen MuJoCo renders of a solution (strip or video)"),
    "imu": ("imu", "stance from the harness IMU (train, predict, evaluate, delay)"),
    "stability": ("stability", "Floquet multipliers of a periodic stride (its monodromy matrix)"),
    "continuation": ("continuation", "continue a periodic gallop in one parameter (a branch of solutions)"),
    "survey": ("survey", "fit every window of recorded strides on Dask, with intervals and the Delta k test"),
}


def tool_main(tool: str):
    """The ``main(argv)`` of ``tool``."""
    return import_module(f"sledmj.cli.{TOOLS[tool][0]}").main


def usage() -> str:
    width = max(map(len, TOOLS))
    lines = ["usage: sledmj <tool> [options]   (or: python -m sledmj.<tool> [options]); tools:"]
    lines += [f"  {name:<{width}}  {about}" for name, (_, about) in TOOLS.items()]
    lines.append("every tool takes --help and --json; exit status 0 ok, 1 failed result, 2 bad input, 130 interrupted")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """``sledmj <tool> ...``: dispatch to the tool's ``main``; with no tool (or ``-h``) list the tools."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(usage())
        return 0
    if args[0] not in TOOLS:
        print(f"error: unknown tool {args[0]!r} (tools: {', '.join(TOOLS)})", file=sys.stderr)
        return 2
    return tool_main(args[0])(args[1:])
