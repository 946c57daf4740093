"""The shared command-line layer: error wrapper, exit statuses, --json everywhere, the tool list, folders."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from sledmj import config
from sledmj.cli import TOOLS, common, tool_main
from sledmj.errors import ConfigError, SledmjError, SolutionFileError


def _parser_with(runner) -> common.Parser:
    p = common.parser("python -m sledmj.test", "A test command.")
    p.add_argument("--n", type=int, default=0)
    p.set_defaults(runner=runner)
    return p


def _raiser(exc: BaseException):
    def runner(args: argparse.Namespace) -> int:
        raise exc

    return runner


@pytest.mark.parametrize("exc, code", [
    (SledmjError("a typed error"), 2),
    (SolutionFileError("x.json: malformed"), 2),
    (FileNotFoundError(2, "No such file or directory", "missing.csv"), 2),
    (KeyboardInterrupt(), 130),
    (common.Failed("the simulation failed: event not located"), 1),
])
def test_the_wrapper_turns_errors_into_one_line_and_a_status(exc, code, capsys):
    assert common.run(lambda: _parser_with(_raiser(exc)), []) == code
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err
    if isinstance(exc, FileNotFoundError):
        assert "missing.csv" in err


def test_usage_errors_are_one_line_with_status_2(capsys):
    assert common.run(lambda: _parser_with(lambda a: 0), ["--n", "two"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: argument --n: invalid int value") and "--help" in err
    assert common.run(lambda: _parser_with(lambda a: 0), ["--bogus"]) == 2


def test_a_runner_that_returns_none_exits_0():
    assert common.run(lambda: _parser_with(lambda a: None), []) == 0


def test_json_is_one_object_indented_with_nan_as_null(capsys):
    common.print_json({"a": math.nan, "b": [math.inf, 1.5], "c": {"d": -math.inf}})
    text = capsys.readouterr().out
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": {"d": None}}
    assert text.startswith('{\n  "a": null')
    with pytest.raises(TypeError):
        common.print_json([1, 2])
    assert common.one_or_many([{"x": 1}], "items") == {"x": 1}
    assert common.one_or_many([{"x": 1}, {"x": 2}], "items") == {"items": [{"x": 1}, {"x": 2}]}


def _parsers(p: argparse.ArgumentParser, name: str):
    """``p`` and every subcommand parser under it."""
    subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield name, p
    for action in subs:
        for sub, sp in action.choices.items():
            yield from _parsers(sp, f"{name} {sub}")


@pytest.mark.parametrize("tool", list(TOOLS))
def test_every_command_has_json_and_the_shared_parser(tool):
    import importlib

    module = importlib.import_module(f"sledmj.cli.{TOOLS[tool][0]}")
    top = module.build_parser()
    assert isinstance(top, common.Parser), tool
    found = list(_parsers(top, tool))
    assert found
    for name, p in found:
        assert any("--json" in a.option_strings for a in p._actions), f"{name} has no --json"
    assert tool_main(tool) is module.main


def test_python_m_sledmj_lists_every_tool():
    out = subprocess.run([sys.executable, "-m", "sledmj"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    lines = out.stdout.splitlines()
    for tool in TOOLS:
        assert sum(1 for ln in lines if ln.split()[:1] == [tool]) == 1, tool
    bad = subprocess.run([sys.executable, "-m", "sledmj", "nope"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and bad.stderr.startswith("error: unknown tool 'nope'")


def test_a_mat_file_given_to_solution_is_an_error_line(tmp_path, capsys):
    from sledmj.cli.simulate import main as simulate_main

    mat = tmp_path / "P3_x.mat"
    mat.write_bytes(b"MATLAB 5.0 MAT-file\x00\xff\xfe\x80binary")
    assert simulate_main(["--solution", str(mat), "--out", str(tmp_path / "o.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "--anchor-solution" in err
    with pytest.raises(SolutionFileError, match="--anchor-solution"):
        common.load_solution_file(solution=mat)
    # a binary file under another name: a clear error from the loader, not a UnicodeDecodeError
    from sledmj.io.solution import load_solution

    odd = tmp_path / "odd.json"
    odd.write_bytes(b"\xff\xfe\x80\x81")
    with pytest.raises(SolutionFileError, match="not a JSON solution"):
        load_solution(odd)


def test_a_failed_simulation_exits_1(tmp_path, capsys, monkeypatch):
    from sledmj.cli import simulate
    from sledmj.validation import pinned_gallop
    from sledmj.io.solution import Solution

    case = pinned_gallop("individual_1_RotR")
    path = Solution(case.model, case.state0, 1, name="gallop").save(tmp_path / "g.json")

    real = simulate.run_solution

    def failing(*a, **k):  # the engine's status of a run that stopped early
        return dataclasses.replace(real(*a, **k), success=False, message="event not located")

    monkeypatch.setattr(simulate, "run_solution", failing)
    code = simulate.main(["--solution", str(path), "--mode", "forward", "--out", str(tmp_path / "o.npz"), "--json"])
    out, err = capsys.readouterr()
    assert code == 1 and json.loads(out)["success"] is False
    assert err.count("\n") == 1 and err.startswith("error: gallop: the simulation failed")
    assert (tmp_path / "o.npz").is_file()  # what was simulated is still written


def test_render_exits_1_when_the_simulation_failed(tmp_path, capsys, monkeypatch):
    import sledmj.render as rpkg
    from sledmj.cli.render import main as render_main
    from sledmj.io.solution import Solution
    from sledmj.render.output import Rendered
    from sledmj.validation import pinned_gallop

    case = pinned_gallop("individual_1_RotR")
    path = Solution(case.model, case.state0, 1, name="gallop").save(tmp_path / "g.json")
    monkeypatch.setattr(rpkg, "select_gl_backend", lambda: "egl")
    monkeypatch.setattr(rpkg, "render", lambda sol, out, **kw: Rendered(Path(out), 3, False, "event not located"))
    assert render_main(["--solution", str(path), "--out", str(tmp_path / "r.png"), "--json"]) == 1
    out, err = capsys.readouterr()
    assert json.loads(out) == {"solution": "gallop", "out": str(tmp_path / "r.png"), "frames": 3, "video": False,
                               "gl_backend": "egl", "success": False, "message": "event not located"}
    assert err.count("\n") == 1 and err.startswith("error: gallop: the simulation failed")


def test_folders_from_flags_environment_and_defaults(tmp_path, monkeypatch):
    for kind, var in config.ENV.items():
        monkeypatch.delenv(var, raising=False)
    root = config.checkout_root()
    assert root is not None and config.data_root() == root  # the tests run from the checkout
    assert config.cases_dir() == root / "fitting" / "cases"
    assert config.templates_dir() == root / "fitting" / "templates"
    assert config.results_dir() == root / "fitting" / "results"
    assert config.reference_dir() == root.parent / "shared" / "reference"
    assert config.cases_dir(tmp_path) == tmp_path and config.source("cases", tmp_path) == "--cases-dir"
    monkeypatch.setenv("SLEDMJ_TEMPLATES", str(tmp_path))
    assert config.templates_dir() == tmp_path and config.source("templates") == "$SLEDMJ_TEMPLATES"
    assert config.resolve_templates("fitting/templates/individual_1.json") == tmp_path / "individual_1.json"
    monkeypatch.setenv("SLEDMJ_CASES", str(tmp_path / "nope"))
    with pytest.raises(ConfigError, match=r"nope: no such cases folder \(given by \$SLEDMJ_CASES\)"):
        config.cases_dir()
    assert config.results_dir(tmp_path / "new") == tmp_path / "new"  # an output folder: created when written


def test_a_missing_cases_folder_is_an_error_never_fewer_cases(tmp_path, monkeypatch, capsys):
    from sledmj.cli.fit import main as fit_main
    from sledmj.fit.cases import list_cases

    with pytest.raises(SledmjError, match="no such cases folder"):
        list_cases(tmp_path / "nope")
    monkeypatch.setenv("SLEDMJ_CASES", str(tmp_path / "gone"))
    assert fit_main(["--all", "--results-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path / "gone") in err and "$SLEDMJ_CASES" in err
