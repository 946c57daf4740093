"""Where sledmj's folders are: fit cases, templates, results and the authors' reference files.

Each folder is resolved, in this order, from

1. the command-line flag (passed here as ``given``: ``--cases-dir``, ``--templates``,
   ``--results-dir``, ``--reference``);
2. its environment variable: ``SLEDMJ_CASES``, ``SLEDMJ_TEMPLATES``, ``SLEDMJ_RESULTS``,
   ``SLEDMJ_REFERENCE``;
3. its default. Running from a source checkout (the folder above the package holds
   ``pyproject.toml`` and ``fitting/``): ``fitting/cases``, ``fitting/templates`` and
   ``fitting/results`` of the checkout and ``../shared/reference`` beside it. Installed (a
   wheel): cases and templates from the copies the wheel carries (``<prefix>/share/sledmj/fitting/``),
   results in ``./fitting/results`` and the reference files in ``./reference`` under the current
   directory.

Fits write elsewhere by default (:func:`runs_dir`: ``fitting/runs``, git-ignored), so that the
main job leaves a checkout clean; ``--results-dir fitting/results`` regenerates the committed results.

A folder given by a flag or a variable must exist: :class:`~sledmj.errors.ConfigError` names it
and where it came from (never a silently empty list). A default folder may be absent (results
are created when written; without reference files the checks that need them are skipped). The
results folder, an output, is created when written, whoever named it.

The *data root* (:func:`data_root`) is the folder that holds ``fitting/``: the checkout, else the
installed copy. A case file names its templates relative to it (``fitting/templates/x.json``),
and a result file names its case file the same way.
"""

from __future__ import annotations

import os
import sysconfig
from pathlib import Path

from sledmj.errors import ConfigError

ENV = {"cases": "SLEDMJ_CASES", "templates": "SLEDMJ_TEMPLATES", "results": "SLEDMJ_RESULTS",
       "reference": "SLEDMJ_REFERENCE"}
FLAGS = {"cases": "--cases-dir", "templates": "--templates", "results": "--results-dir", "reference": "--reference"}
#: Where a wheel installs the fit cases and templates, under the install prefix.
INSTALLED = Path("share") / "sledmj"


def checkout_root() -> Path | None:
    """The source checkout sledmj runs from, or None when it runs from an installed copy."""
    root = Path(__file__).resolve().parents[1]
    return root if (root / "pyproject.toml").is_file() and (root / "fitting").is_dir() else None


def installed_root() -> Path | None:
    """``<prefix>/share/sledmj`` of the installed copy (the first that holds ``fitting/``), or None."""
    package = Path(__file__).resolve().parent
    candidates = [up / INSTALLED for up in list(package.parents)[:5]]
    for scheme in (None, f"{os.name}_user"):
        try:
            data = sysconfig.get_path("data", scheme) if scheme else sysconfig.get_path("data")
        except KeyError:
            continue
        candidates.append(Path(data) / INSTALLED)
    return next((c for c in candidates if (c / "fitting").is_dir()), None)


def data_root() -> Path:
    """The folder holding ``fitting/``: the checkout, else the installed copy, else the current directory."""
    return checkout_root() or installed_root() or Path.cwd()


def _default(kind: str) -> Path:
    root = checkout_root()
    if root is not None:
        return root.parent / "shared" / "reference" if kind == "reference" else root / "fitting" / kind
    if kind in ("cases", "templates"):
        return data_root() / "fitting" / kind
    return Path.cwd() / ("reference" if kind == "reference" else "fitting/results")


def folder(kind: str, given: str | Path | None = None, *, check: bool = True) -> Path:
    """The ``kind`` folder (``cases``, ``templates``, ``results`` or ``reference``), by the rule
    above; ``check=False`` skips the existence check (for defaults computed at import)."""
    if kind not in ENV:
        raise KeyError(f"unknown folder kind {kind!r} (known: {', '.join(ENV)})")
    if given is not None:
        path, source = Path(given).expanduser(), FLAGS[kind]
    elif os.environ.get(ENV[kind]):
        path, source = Path(os.environ[ENV[kind]]).expanduser(), f"${ENV[kind]}"
    else:
        return _default(kind)
    if check and kind != "results" and not path.is_dir():
        raise ConfigError(f"{path}: no such {kind} folder (given by {source})")
    return path


def source(kind: str, given: str | Path | None = None) -> str:
    """How :func:`folder` chose: the flag, the variable, or ``"default"``."""
    if given is not None:
        return FLAGS[kind]
    return f"${ENV[kind]}" if os.environ.get(ENV[kind]) else "default"


def cases_dir(given: str | Path | None = None) -> Path:
    return folder("cases", given)


def templates_dir(given: str | Path | None = None) -> Path:
    return folder("templates", given)


def results_dir(given: str | Path | None = None) -> Path:
    return folder("results", given)


def reference_dir(given: str | Path | None = None) -> Path:
    return folder("reference", given)


def runs_dir(given: str | Path | None = None) -> Path:
    """Where fits *write* their results: the flag (``--results-dir``), else ``$SLEDMJ_RESULTS``,
    else ``fitting/runs`` of the checkout (git-ignored), or ``./fitting/runs`` when installed.

    Unlike :func:`results_dir` (the committed results that the report, the validation and the
    tests read, ``fitting/results``), a default fit never touches a tracked file; the committed
    results are regenerated with ``--results-dir fitting/results``."""
    if given is not None or os.environ.get(ENV["results"]):
        return folder("results", given)
    root = checkout_root()
    return (root if root is not None else Path.cwd()) / "fitting" / "runs"


def resolve_templates(name: str | Path) -> Path:
    """A case's ``templates`` path: absolute as given; ``fitting/templates/X`` from
    :func:`templates_dir` (so ``$SLEDMJ_TEMPLATES`` redirects every case); else from :func:`data_root`."""
    p = Path(name)
    if p.is_absolute():
        return p
    if p.parts[:2] == ("fitting", "templates"):
        return templates_dir().joinpath(*p.parts[2:])
    return data_root() / p


def relative_to_root(path: str | Path) -> str:
    """``path`` relative to the data root where it lies inside it (how result files name files), else as given."""
    p, root = Path(path), data_root()
    return str(p.relative_to(root) if p.is_relative_to(root) else p)
