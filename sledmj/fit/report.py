"""The fitting report: ``python -m sledmj.fit --report DIR`` (Markdown and small PNG figures).

:func:`write_report` is :func:`sledmj.reports.fit.write_fit_report` with the default folders of
:mod:`sledmj.fit.cases`; the sections of the report are built there, one function each.
"""

from __future__ import annotations

from pathlib import Path

from sledmj.fit.cases import CASES_DIR, RESULTS_DIR
from sledmj.reports.fit import write_fit_report


def write_report(out_dir: str | Path, *, results_dir: str | Path = RESULTS_DIR, cases_dir: str | Path = CASES_DIR,
                 figures: bool = True, render: bool = True) -> Path:
    """Write ``out_dir/README.md`` and its figures; return the Markdown path (:func:`write_fit_report`)."""
    return write_fit_report(out_dir, results_dir=results_dir, cases_dir=cases_dir, figures=figures, render=render)


__all__ = ["write_report"]
