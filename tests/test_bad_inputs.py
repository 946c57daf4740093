"""Every command over a corpus of bad inputs: a non-zero exit, one ``error:`` line, no traceback,
and every input file unchanged (checksums before and after).

The corpus (built once per module in a temporary folder): recordings that are missing, empty,
binary, of another format or truncated; solutions that are binary, not JSON, missing a field or
a parameter, or unphysical; fit case files that are not TOML, name an unknown key or a missing
template; count and time flags that are zero, negative or NaN; outputs that cannot be written
or that are one of the command's inputs. The commands run in-process through their
``main(argv)`` (fast); a handful run as ``python -m sledmj.<tool>`` subprocesses, where a
traceback would show on stderr.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import synthetic

from sledmj.cli import tool_main

ROOT = Path(__file__).resolve().parents[1]
RESULT = ROOT / "fitting" / "results" / "ind1-rotl.json"  # a committed one-stride solution (gait)
TRANSITION = ROOT / "fitting" / "results" / "ind1-tranr-rotl.json"  # a committed two-stride one (schedule)




def _solution(**change) -> dict:
    d = json.loads(RESULT.read_text())
    for key, value in change.items():
        d[key] = value
    return d


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    c = tmp_path_factory.mktemp("corpus")
    _, good = synthetic.write_standard(c, "good.csv")  # a recording every command reads (with its sidecar)
    assert good.with_suffix(".toml").is_file()
    (c / "empty.csv").write_text("")
    (c / "binary.csv").write_bytes(bytes(range(256)) * 8)
    (c / "wrong.csv").write_text(json.dumps({"not": "a recording"}))
    lines = good.read_text().splitlines()
    (c / "truncated.csv").write_text("\n".join(lines[:200]) + "\n" + lines[200][:9] + "\n")
    for name in ("empty", "binary", "wrong", "truncated"):
        shutil.copy(good.with_suffix(".toml"), c / f"{name}.toml")
    shutil.copy(RESULT, c / "sol.json")
    shutil.copy(TRANSITION, c / "transition.json")
    (c / "binary.json").write_bytes(bytes(range(256)) * 4)
    (c / "notjson.json").write_text("{ this is not json")
    (c / "empty.json").write_text("")
    (c / "noparams.json").write_text(json.dumps({k: v for k, v in _solution().items() if k != "parameters"}))
    (c / "nostate.json").write_text(json.dumps({k: v for k, v in _solution().items() if k != "state0"}))
    d = _solution()
    del d["parameters"]["k"]
    (c / "no_k.json").write_text(json.dumps(d))
    d = _solution()
    d["parameters"]["M_L"].update(value=-0.1, min=-1.0)  # widened bounds: only physics refuses it
    (c / "negative_mass.json").write_text(json.dumps(d))
    d = _solution()
    d["parameters"]["k_swing_BL_0"].update(value=-5.0, min=-10.0)
    (c / "negative_swing.json").write_text(json.dumps(d))
    (c / "fake.mat").write_text("MATLAB 5.0 MAT-file, but not really")
    (c / "bad.toml").write_text("[case\nname = ")
    (c / "unknown_key.toml").write_text('[case]\nname = "x"\ntemplates = "fitting/templates/individual_1.json"\n'
                                        'gait = "RotL"\nbogus = 1\n')
    (c / "no_template.toml").write_text('[case]\nname = "y"\ntemplates = "fitting/templates/nope.json"\ngait = "RotL"\n')
    (c / "unphysical.toml").write_text('[case]\nname = "z"\ntemplates = "fitting/templates/individual_1.json"\n'
                                       'gait = "RotL"\n[parameters]\nM_L = { min = -1.0 }\n')
    (c / "folder").mkdir()
    (c / "blocker").write_text("a file where a folder should be\n")
    return c


def _checksums(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


S, C = "{sol}", "{c}"  # placeholders: the committed solution copy, the corpus folder
BAD_SOLUTIONS = ["missing.json", "binary.json", "notjson.json", "empty.json", "noparams.json", "nostate.json",
                 "no_k.json", "negative_mass.json", "negative_swing.json", "good.csv"]
BAD_RECORDINGS = ["missing.csv", "empty.csv", "binary.csv", "wrong.csv", "truncated.csv"]

RUNS: list[tuple[str, list[str]]] = [
    # simulate: bad solution files, counts, outputs
    *[("simulate", ["--solution", f"{C}/{f}", "--out", f"{C}/out/o.npz"]) for f in BAD_SOLUTIONS],
    ("simulate", ["--solution", f"{C}/fake.mat", "--out", f"{C}/out/o.npz"]),
    ("simulate", ["--anchor-solution", f"{C}/fake.mat", "--out", f"{C}/out/o.npz"]),
    ("simulate", ["--solution", S, "--strides", "0", "--out", f"{C}/out/o.npz"]),
    ("simulate", ["--solution", S, "--strides", "-1", "--out", f"{C}/out/o.npz"]),
    ("simulate", ["--solution", S, "--strides", "nan", "--out", f"{C}/out/o.npz"]),
    ("simulate", ["--solution", S, "--repeat", "-3", "--out", f"{C}/out/o.npz"]),
    ("simulate", ["--solution", S, "--out", S]),
    ("simulate", ["--solution", S, "--out", f"{C}/blocker/o.npz"]),
    ("simulate", ["--solution", f"{C}/transition.json", "--engine", "mujoco", "--out", f"{C}/out/o.npz"]),
    ("simulate", ["--solution", S, "--mode", "prescribed", "--engine", "mujoco", "--out", f"{C}/out/o.npz"]),
    # render: counts, sizes, suffixes, outputs, unphysical solutions
    ("render", ["--solution", S, "--frames", "0", "--out", f"{C}/out/r.png"]),
    ("render", ["--solution", S, "--frames", "-2", "--out", f"{C}/out/r.png"]),
    ("render", ["--solution", S, "--width", "0", "--out", f"{C}/out/r.png"]),
    ("render", ["--solution", S, "--height", "nan", "--out", f"{C}/out/r.png"]),
    ("render", ["--solution", S, "--fps", "0", "--video", "--out", f"{C}/out/r.mp4"]),
    ("render", ["--solution", S, "--out", f"{C}/out/r.xyz"]),
    ("render", ["--solution", S, "--video", "--out", f"{C}/out/r.png"]),
    ("render", ["--solution", S, "--out", f"{C}/blocker/r.png"]),
    ("render", ["--solution", S, "--video", "--out", f"{C}/blocker/r.mp4"]),
    ("render", ["--solution", S, "--out", S]),
    ("render", ["--solution", f"{C}/negative_mass.json", "--out", f"{C}/out/r.png"]),
    ("render", ["--solution", f"{C}/no_k.json", "--out", f"{C}/out/r.png"]),
    # stats and templates: bad recordings, metadata, outputs
    *[("stats", [f"{C}/{f}"]) for f in BAD_RECORDINGS],
    *[("templates", [f"{C}/{f}"]) for f in BAD_RECORDINGS],
    ("stats", [f"{C}/good.csv", "--rate-hz", "1000"]),
    ("stats", [f"{C}/good.csv", "--rate-hz", "nan"]),
    ("stats", [f"{C}/good.csv", "--mass-kg", "-30"]),
    ("stats", [f"{C}/good.csv", "--plot", f"{C}/blocker"]),
    ("templates", [f"{C}/good.csv", "--rate-hz", "1000"]),
    ("templates", [f"{C}/good.csv", "--grid-points", "0"]),
    ("templates", [f"{C}/good.csv", "--out", f"{C}/good.csv"]),
    ("templates", [f"{C}/good.csv", "--out", f"{C}/good.toml"]),
    ("templates", [f"{C}/good.csv", "--out", f"{C}/blocker/t.json"]),
    # validate: missing folders, bad numbers, outputs over inputs
    ("validate", ["--templates", f"{C}/missing-folder"]),
    ("validate", ["--templates", f"{C}/folder"]),
    ("validate", ["--reference", f"{C}/missing-folder"]),
    ("validate", ["--reference", f"{C}/folder"]),
    ("validate", ["--no-reference", "--timestep", "0"]),
    ("validate", ["--no-reference", "--foot-mass", "nan"]),
    ("validate", ["--no-reference", "--templates", f"{C}/folder", "--pinned", "--results-dir", C,
                  "--table", f"{C}/sol.json"]),
    # data
    ("data", []),
    ("data", ["where", "--data", f"{C}/folder"]),
    ("data", ["nonsense"]),
    # fit: case files and folders
    ("fit", [f"{C}/bad.toml"]),
    ("fit", [f"{C}/unknown_key.toml"]),
    ("fit", [f"{C}/no_template.toml"]),
    ("fit", [f"{C}/missing.toml"]),
    ("fit", [f"{C}/unphysical.toml"]),
    ("fit", ["--cases-dir", f"{C}/missing-folder"]),
    ("fit", ["--no-fit"]),
    ("fit", ["ind1-rotl", "--start", str(TRANSITION)]),  # a two-stride start for a one-stride case
    ("fit", ["ind1-rotl", "--start", f"{C}/missing.json"]),
    ("fit", ["ind1-rotl", "--start", f"{C}/notjson.json"]),
    # stability and continuation: bad solutions and numbers
    *[("stability", ["--solution", f"{C}/{f}"]) for f in ("missing.json", "binary.json", "no_k.json", "negative_mass.json")],
    ("stability", ["--solution", S, "--step", "0"]),
    ("stability", ["--solution", S, "--step", "nan"]),
    *[("continuation", ["--solution", f"{C}/{f}", "--param", "mu", "--range", "0", "1", "--out", f"{C}/out/branch"])
      for f in ("missing.json", "notjson.json", "negative_swing.json")],
    ("continuation", ["--solution", S, "--param", "nonsense", "--range", "0", "1", "--out", f"{C}/out/branch"]),
    ("continuation", ["--solution", S, "--param", "mu", "--range", "nan", "1", "--out", f"{C}/out/branch"]),
    # imu: bad recordings and outputs (no torch needed for these)
    *[("imu", ["align", f"{C}/{f}"]) for f in BAD_RECORDINGS],
    ("imu", ["delay", f"{C}/good.csv", "--segments", "0"]),
    ("imu", ["predict", f"{C}/good.csv", "--out", f"{C}/good.csv"]),
]


def _argv(argv: list[str], corpus: Path) -> list[str]:
    return [a.replace(S, str(corpus / "sol.json")).replace(C, str(corpus)) for a in argv]


def _ids() -> list[str]:
    return [f"{i:02d}-{tool} {' '.join(a.replace(C + '/', '').replace(S, 'sol.json') for a in argv)}"[:80]
            for i, (tool, argv) in enumerate(RUNS)]


@pytest.mark.parametrize("tool, argv", RUNS, ids=_ids())
def test_a_bad_input_is_one_error_line_and_changes_nothing(tool, argv, corpus, capsys, monkeypatch):
    monkeypatch.chdir(corpus)  # nothing a command writes by default lands in the checkout
    monkeypatch.setenv("SLEDMJ_DATA", str(corpus / "folder"))
    before = _checksums(corpus)
    code = tool_main(tool)(_argv(argv, corpus))
    out, err = capsys.readouterr()
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert code != 0, f"exit 0 for a bad input:\n{err}"
    assert "Traceback" not in err and "Traceback" not in out
    assert len(errors) == 1, err
    assert _checksums(corpus) == before


SUBPROCESS = [
    ("simulate", ["--solution", "{c}/no_k.json", "--out", "{c}/out/o.npz", "--json"]),
    ("render", ["--solution", "{sol}", "--frames", "0", "--out", "{c}/out/r.png"]),
    ("templates", ["{c}/good.csv", "--out", "{c}/good.csv"]),
    ("stats", ["{c}/truncated.csv", "--json"]),
    ("fit", ["{c}/unknown_key.toml", "--json"]),
]


@pytest.mark.parametrize("tool, argv", SUBPROCESS, ids=[t for t, _ in SUBPROCESS])
def test_by_subprocess_no_traceback_and_nothing_on_stdout(tool, argv, corpus):
    before = _checksums(corpus)
    run = subprocess.run([sys.executable, "-m", f"sledmj.{tool}", *_argv(argv, corpus)], capture_output=True,
                         text=True, timeout=120, cwd=corpus)
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr and run.stdout == ""
    assert [ln for ln in run.stderr.splitlines() if ln.startswith("error: ")] == run.stderr.strip().splitlines()[-1:]
    assert _checksums(corpus) == before


def test_a_failed_simulation_prints_strict_json(corpus, capsys, monkeypatch):
    """A simulation that does not finish: exit 1, one error line, and JSON with null, never NaN."""
    import numpy as np

    from sledmj.cli import simulate
    from sledmj.io import run as io_run

    real = io_run.run_solution

    def failing(*a, **k):
        from dataclasses import replace

        traj = real(*a, **k)
        return replace(traj, success=False, message="stopped here", residuals=np.full_like(traj.residuals, np.nan))

    monkeypatch.setattr(simulate, "run_solution", failing)
    code = simulate.main(["--solution", str(corpus / "sol.json"), "--out", str(corpus / "out" / "f.npz"), "--json"])
    out, err = capsys.readouterr()
    assert code == 1 and len([ln for ln in err.splitlines() if ln.startswith("error: ")]) == 1
    info = json.loads(out)  # strict: NaN would not parse with the default parse_constant below
    json.loads(out, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert info["success"] is False and info["residual_norm"] is None and info["periodicity_norm"] is None
