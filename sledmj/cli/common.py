"""What every sledmj command line shares: parser, argument groups, JSON printer, error wrapper.

* :class:`Parser`: an :class:`argparse.ArgumentParser` whose usage errors are one line
  (``error: ...``, exit status 2) instead of the usage text;
* :func:`add_solution_source` / :func:`load_solution_source`: ``--solution F.json |
  --anchor-solution F.mat``;
* :func:`add_recording_arguments` / :func:`recording_paths` / :func:`load_recording_arg`:
  ``--data`` and the metadata of an unknown recording (``--rate-hz --mass-kg --l0-m --limbs``);
* :func:`add_json` / :func:`print_json`: ``--json`` prints one JSON object, ``indent=2``, NaN and
  infinities as ``null`` (:func:`sledmj.atomic.json_safe`);
* :func:`run`: calls a command's runner and turns what it raises into an exit status:

  ====== =====================================================================================
  status meaning
  ====== =====================================================================================
  0      done
  1      done, but the result is a failure (:class:`Failed`: a simulation that did not finish,
         targets missed); one ``error: ...`` line says why
  2      bad input: a usage error, a typed :class:`~sledmj.errors.SledmjError`, an unreadable
         or unwritable file; one ``error: ...`` line, never a traceback
  130    interrupted (Ctrl-C); one line
  ====== =====================================================================================
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from sledmj.atomic import json_safe
from sledmj.errors import SledmjError, SolutionFileError

if TYPE_CHECKING:  # pragma: no cover
    from sledmj.data.recording import Recording
    from sledmj.io.solution import Solution

Runner = Callable[[argparse.Namespace], "int | None"]


class UsageError(SledmjError, ValueError):
    """The command line itself is wrong (an unknown option, a missing or bad value)."""


class Failed(Exception):
    """The command ran, but its result is a failure (exit status 1); the message says why."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors raise :class:`UsageError` (one line, status 2, via :func:`run`)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see {self.prog} --help)")


def parser(prog: str, description: str) -> Parser:
    """A command's parser, named ``python -m sledmj.<tool>``."""
    return Parser(prog=prog, description=description)


# -- typed values --------------------------------------------------------------------------------

def positive_int(text: str) -> int:
    """An argparse ``type``: a whole number >= 1 (``--strides``, ``--frames``, ``--width``, ...)."""
    return _int_at_least(text, 1)


def non_negative_int(text: str) -> int:
    """An argparse ``type``: a whole number >= 0 (``--repeat``)."""
    return _int_at_least(text, 0)


def _int_at_least(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be {'positive' if low == 1 else f'>= {low}'}, got {value}")
    return value


def positive_float(text: str) -> float:
    """An argparse ``type``: a finite number > 0 (NaN and infinities refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


# -- outputs -------------------------------------------------------------------------------------

def _same_file(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def refuse_overwrite(out: str | Path | None, inputs: Iterable[tuple[str, "str | Path | None"]], *, flag: str = "--out") -> None:
    """Refuse (:class:`UsageError`) an output path that is one of the command's inputs.

    ``inputs`` are ``(what, path)`` pairs (``("the recording", path)``); a ``None`` path is skipped.
    Checked before anything is computed or written, so the input is never touched.
    """
    if out is None:
        return
    o = Path(out).expanduser()
    for what, path in inputs:
        if path is not None and _same_file(o, Path(path).expanduser()):
            raise UsageError(f"{flag} {out} is {what} this command reads: it would be overwritten; choose another file")


def refuse_overwrite_in(out: str | Path | None, folders: Iterable[tuple[str, "str | Path | None"]], *,
                        flag: str) -> None:
    """Refuse an output path that is an existing file inside one of the input ``folders``
    (``(what, folder)`` pairs), which the command reads."""
    if out is None:
        return
    o = Path(out).expanduser()
    if not o.is_file():
        return
    for what, folder in folders:
        if folder is not None and Path(folder).is_dir() and o.resolve().is_relative_to(Path(folder).resolve()):
            raise UsageError(f"{flag} {out} is a file of {what} ({folder}) this command reads: it would be "
                             "overwritten; choose another file")


# -- JSON ----------------------------------------------------------------------------------------

def add_json(p: argparse.ArgumentParser, what: str = "the result") -> None:
    p.add_argument("--json", action="store_true", help=f"print {what} as one JSON object on stdout")


def to_json(obj: Any) -> str:
    """The one ``--json`` text: strict JSON (NaN and infinities as null), indented by 2."""
    return json.dumps(json_safe(obj), indent=2, allow_nan=False)


def print_json(obj: Any) -> None:
    if not isinstance(obj, dict):
        raise TypeError(f"--json prints an object, not {type(obj).__name__}")
    print(to_json(obj), flush=True)


def one_or_many(items: Sequence[dict[str, Any]], key: str) -> dict[str, Any]:
    """The ``--json`` object of a command over one or several inputs: the one object, else ``{key: [...]}``."""
    return dict(items[0]) if len(items) == 1 else {key: list(items)}


# -- solutions -----------------------------------------------------------------------------------

def add_solution_source(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--anchor-solution", metavar="FILE.mat", help="one of the authors' solution files")
    src.add_argument("--solution", metavar="FILE.json", help="a sledmj solution (e.g. fitting/results/<case>.json)")


def load_solution_file(*, anchor: str | Path | None = None, solution: str | Path | None = None) -> "Solution":
    """The solution in an authors' ``.mat`` file (``anchor``) or a sledmj JSON file (``solution``),
    refused by name when its model is not physical (:meth:`sledmj.model.Model.validate`)."""
    if (anchor is None) == (solution is None):
        raise UsageError("give one of --anchor-solution FILE.mat or --solution FILE.json")
    if anchor is not None:
        from sledmj.io.anchor import load_anchor

        sol = load_anchor(anchor)
    else:
        if Path(solution).suffix.lower() == ".mat":  # type: ignore[arg-type]
            raise SolutionFileError(f"{solution}: a .mat file is one of the authors' solutions: give it with --anchor-solution")
        from sledmj.io.solution import load_solution

        sol = load_solution(solution)  # type: ignore[arg-type]
    sol.model.validate(str(anchor if anchor is not None else solution))
    return sol


def load_solution_source(args: argparse.Namespace) -> "Solution":
    return load_solution_file(anchor=args.anchor_solution, solution=args.solution)


# -- recordings ----------------------------------------------------------------------------------

def add_recording_arguments(p: argparse.ArgumentParser) -> None:
    """``--data`` and the metadata options of a recording sledmj does not know."""
    from sledmj.data.registry import add_metadata_arguments

    p.add_argument("--data", help="data folder for bare published file names (else $SLEDMJ_DATA, else the user cache)")
    add_metadata_arguments(p)


def recording_paths(recordings: Sequence[str], *, all_published: bool, data: str | None) -> list[Path]:
    """The files to read: the given ones, plus both published ones with ``--all`` or none given."""
    from sledmj.data.locate import data_dir, published_paths

    paths = [Path(r) for r in recordings]
    paths = [p if p.exists() or p.parent != Path(".") else data_dir(data) / p.name for p in paths]
    if all_published or not paths:
        paths += [p for p in published_paths(data) if p not in paths]
    return paths


def load_recording_arg(path: str | Path, args: argparse.Namespace) -> "Recording":
    """Load ``path`` (a bare published name is looked up in ``--data``) with the metadata options."""
    from sledmj.data.recording import load_recording
    from sledmj.data.registry import parse_limbs_option, resolve_metadata

    path = recording_paths([str(path)], all_published=False, data=args.data)[0]
    if not path.is_file():
        from sledmj.errors import RecordingError

        raise RecordingError(f"{path}: no such recording file" if not path.exists() else f"{path}: not a file")
    meta = resolve_metadata(
        path, rate_hz=args.rate_hz, mass_kg=args.mass_kg, l0_m=args.l0_m, limb_mapping=parse_limbs_option(args.limbs)
    )
    return load_recording(path, metadata=meta)


def cannot_write(path: str | Path, exc: OSError) -> SledmjError:
    """The error for an output file or folder that cannot be written (raise it)."""
    reason = exc.strerror or str(exc)
    if isinstance(exc, FileExistsError) and Path(path).is_file():  # a folder was to be made where a file is
        return SledmjError(f"{path}: cannot write there (it is a file, not a folder)")
    blocker = next((p for p in Path(path).parents if p.is_file()), None)
    if blocker is not None:  # mkdir's "File exists" / "Not a directory": a file stands where a folder must be
        return SledmjError(f"{path}: cannot write ({blocker} is a file, not a folder)")
    if exc.filename is not None and str(exc.filename) != str(path):
        reason = f"{reason}: {exc.filename}"  # the folder or file the system refused, if not ``path`` itself
    return SledmjError(f"{path}: cannot write ({reason})")


# -- running -------------------------------------------------------------------------------------

def _os_message(exc: OSError) -> str:
    if exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    return str(exc)


def run(build_parser: Callable[[], argparse.ArgumentParser], argv: Sequence[str] | None = None,
        runner: Runner | None = None) -> int:
    """Parse ``argv`` and call the runner (``runner``, else the parsed ``runner`` default); the
    exit status of the table above."""
    try:
        args = build_parser().parse_args(argv)
        go = runner or getattr(args, "runner", None)
        if go is None:
            raise UsageError("no command given")
        return int(go(args) or 0)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Failed as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except (SledmjError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {_os_message(exc)}", file=sys.stderr)
        return 2


def save_figure(fig, path: str | Path, *, dpi: int = 200) -> Path:
    """Write a matplotlib figure to ``path`` atomically, in the format its suffix names (PNG if none);
    an unwritable path is the usual one-line error."""
    from sledmj.atomic import atomic_write

    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt))
    except OSError as exc:
        raise cannot_write(path, exc) from None
