"""A fit never loses or overwrites a result (issue 17): partial results, the "better" rule, locks,
announced resumes, ``--max-time`` edge values, the floors line, and a default run that leaves a
checkout clean."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sledmj.fit.output import ResultLock, ResultLockedError, better, partial_path, rank

ROOT = Path(__file__).resolve().parents[1]
TEMPLATES = ROOT / "fitting/templates/individual_1.json"

CASE = """
[case]
name = "{name}"
templates = "{templates}"
gait = "RotL"

[weights]
timing = 4.5
force = 2.0

[prefit]
evaluations = {prefit}

[optimizer]
penalties = [1e2, 1e4]
restarts = {restarts}
max_evaluations = {evals}
max_run_evaluations = {run_evals}
seed = 2
{optimizer_extra}

[targets]
R2_T = 0.5
R2_F = 0.5
residual_norm = 1e-6
"""


#: Optimiser settings of a fit that runs until it is stopped: NLopt with no tolerances to end a run and
#: no skipped restarts (the default exact-Jacobian Levenberg-Marquardt fit of this case ends in ~2 s,
#: before a Ctrl-C sent a second after its first checkpoint arrives).
ENDLESS = 'method = "nlopt"\nmin_improvement = 0\nftol_rel = 0\nxtol_rel = 0'


def _cases(tmp_path: Path, name: str = "tiny-rotl", *, evals: int = 1500, restarts: int = 0, prefit: int = 100,
           run_evals: int = 600, optimizer_extra: str = "") -> Path:
    cases = tmp_path / "cases"
    cases.mkdir(exist_ok=True)
    (cases / f"{name}.toml").write_text(CASE.format(name=name, templates=TEMPLATES, evals=evals, restarts=restarts,
                                                    prefit=prefit, run_evals=run_evals,
                                                    optimizer_extra=optimizer_extra))
    return cases


def _fit(cases: Path, results: Path, *args: str, name: str = "tiny-rotl", timeout: float = 300):
    env = {k: v for k, v in os.environ.items() if k != "SLEDMJ_RESULTS"}
    env["PYTHONPATH"] = str(ROOT)
    return subprocess.run([sys.executable, "-m", "sledmj.fit", name, "--cases-dir", str(cases),
                           "--results-dir", str(results), *args], capture_output=True, text=True, env=env, cwd=ROOT,
                          timeout=timeout)


def _existing(results: Path, name: str, *, R2_w: float, residual: float) -> Path:
    """A result file of case ``name`` (the committed ind1-rotl result, renamed) with the given scores."""
    d = json.loads((ROOT / "fitting/results/ind1-rotl.json").read_text())
    d["case"] = d["name"] = name
    d["scores"]["R2_w"], d["scores"]["residual_norm"] = R2_w, residual
    results.mkdir(parents=True, exist_ok=True)
    path = results / f"{name}.json"
    path.write_text(json.dumps(d, indent=2))
    return path


def test_the_better_rule():
    tol = 1e-6
    on = {"R2_w": 0.90, "residual_norm": 1e-8}
    assert better({"R2_w": 0.95, "residual_norm": 1e-9}, on, tol)       # both on the orbit: higher R2_w
    assert not better({"R2_w": 0.90, "residual_norm": 1e-9}, on, tol)   # a tie keeps the old one
    assert not better({"R2_w": 0.99, "residual_norm": 1e-3}, on, tol)   # off the orbit loses to on it
    assert better(on, {"R2_w": 0.99, "residual_norm": 1e-3}, tol)
    assert better({"R2_w": 0.5, "residual_norm": 1e-2}, {"R2_w": 0.4, "residual_norm": 1e-3}, tol)  # both off: R2_w
    assert rank({"R2_w": None, "residual_norm": float("nan")}, tol) == (False, float("-inf"))


def test_stopped_fit_keeps_a_better_result_and_writes_a_partial(tmp_path):
    cases, results = _cases(tmp_path), tmp_path / "results"
    good = _existing(results, "tiny-rotl", R2_w=0.999, residual=1e-9)
    before = good.read_bytes()
    out = _fit(cases, results, "--max-time", "0", "--json", "--quiet")
    assert out.returncode in (0, 1), out.stderr
    row = json.loads(out.stdout)
    assert row["stop"] == "max_time"
    partial = partial_path(good)
    assert row["written"] == [str(partial)] and row["result_path"] == str(partial)
    assert good.read_bytes() == before  # the better result is untouched
    assert json.loads(partial.read_text())["stop"] == "max_time"
    assert json.loads(partial.read_text())["partial"] is True
    assert "stopped early" in out.stderr and "partial.json" in out.stderr and "is kept" in out.stderr
    assert set(row["targets"]) == {"R2_T", "R2_F", "residual_norm"} and set(row["targets_met"]) == set(row["targets"])
    assert "Traceback" not in out.stderr


def test_stopped_fit_replaces_a_worse_result_but_never_creates_one(tmp_path):
    cases, results = _cases(tmp_path), tmp_path / "results"
    # nothing there: only the partial result
    out = _fit(cases, results, "--max-time", "0", "--quiet")
    assert out.returncode in (0, 1), out.stderr
    assert (results / "tiny-rotl.partial.json").is_file() and not (results / "tiny-rotl.json").exists()
    assert "is not written" in out.stderr
    last = out.stdout.strip().splitlines()[-1]  # the last line says which floors were met
    assert last.startswith("tiny-rotl: targets (the paper's floors) met ") and "partial result" in last
    assert "R2_T" in last and "R2_F" in last and "|R|" in last
    # a worse result there (off the orbit): replaced, and said so
    bad = _existing(results, "tiny-rotl", R2_w=-5.0, residual=1.0)
    out = _fit(cases, results, "--max-time", "0", "--quiet", "--json")
    row = json.loads(out.stdout)
    assert row["stop"] == "max_time" and sorted(row["written"]) == sorted([str(bad), str(partial_path(bad))])
    assert row["result_path"] == str(bad)
    assert json.loads(bad.read_text())["scores"]["residual_norm"] < 1e-6
    assert "replaces" in out.stderr


def test_max_time_nan_and_negative_are_refused(tmp_path):
    cases, results = _cases(tmp_path), tmp_path / "results"
    for bad in ("nan", "-1", "-inf"):
        out = _fit(cases, results, f"--max-time={bad}", "--quiet")
        assert out.returncode == 2, (bad, out.stderr)
        assert out.stderr.startswith("error: --max-time") and "Traceback" not in out.stderr
    assert not results.exists()  # refused before anything was written


def test_resume_is_announced_and_fresh_ignores_it(tmp_path):
    cases, results = _cases(tmp_path), tmp_path / "results"
    out = _fit(cases, results, "--max-time", "0", "--quiet")
    ckpt = results / "tiny-rotl.ckpt.json"
    assert ckpt.is_file(), out.stderr
    out = _fit(cases, results, "--max-time", "0")
    assert out.returncode in (0, 1), out.stderr
    assert "resuming from the checkpoint" in out.stderr and str(ckpt) in out.stderr
    assert "run 1 of 2" in out.stderr and "--fresh starts over" in out.stderr
    assert "s of the time limit" in out.stderr  # the bar counts the time budget, which ends
    out = _fit(cases, results, "--max-time", "0", "--quiet", "--fresh")
    assert "--fresh: ignoring the checkpoint" in out.stderr and "resuming" not in out.stderr


def test_a_second_fit_of_the_same_result_is_refused_and_ctrl_c_writes_a_partial(tmp_path):
    cases = _cases(tmp_path, "slow-rotl", evals=200000, restarts=20, run_evals=20000, optimizer_extra=ENDLESS)
    results = tmp_path / "results"
    env = {k: v for k, v in os.environ.items() if k != "SLEDMJ_RESULTS"}
    env["PYTHONPATH"] = str(ROOT)
    first = subprocess.Popen([sys.executable, "-m", "sledmj.fit", "slow-rotl", "--cases-dir", str(cases),
                              "--results-dir", str(results), "--quiet"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    try:
        lock, ckpt = results / "slow-rotl.lock", results / "slow-rotl.ckpt.json"
        deadline = time.monotonic() + 120
        while not lock.is_file() and time.monotonic() < deadline and first.poll() is None:
            time.sleep(0.1)
        assert lock.is_file(), first.stderr.read() if first.poll() is not None else "no lock"
        second = _fit(cases, results, "--max-time", "0", "--quiet", name="slow-rotl")
        assert second.returncode == 2, second.stderr
        assert "another fit is writing this result" in second.stderr and f"pid {first.pid}" in second.stderr
        assert "Traceback" not in second.stderr
        # Ctrl-C on the first, once its optimiser runs: it writes a partial result and exits 130
        while not ckpt.is_file() and time.monotonic() < deadline and first.poll() is None:
            time.sleep(0.1)
        assert ckpt.is_file()
        time.sleep(1.0)
        first.send_signal(signal.SIGINT)
        _, err = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert first.returncode == 130, err
    partial = results / "slow-rotl.partial.json"
    assert partial.is_file() and json.loads(partial.read_text())["stop"] == "interrupted", err
    assert not (results / "slow-rotl.json").exists() and not lock.exists()
    assert "interrupted (Ctrl-C)" in err and ckpt.is_file()


def test_a_stale_lock_is_taken_over_saying_so(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    result = tmp_path / "x.json"
    ResultLock(result).path.write_text(json.dumps({"pid": dead.pid, "started": "earlier"}))
    notes: list[str] = []
    with ResultLock(result, note=notes.append) as lock:
        assert json.loads(lock.path.read_text())["pid"] == os.getpid()
        assert notes and f"left by pid {dead.pid} (no longer running)" in notes[0]
        # a second holder, in another process, is refused while this one holds it
        code = ("import sys; from sledmj.fit.output import ResultLock, ResultLockedError\n"
                f"try:\n    ResultLock({str(result)!r}).acquire()\nexcept ResultLockedError as e:\n"
                "    print(e); sys.exit(3)\n")
        other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                               env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=60)
        assert other.returncode == 3 and f"pid {os.getpid()}" in other.stdout
    assert not lock.path.exists()  # released and removed
    with pytest.raises(ResultLockedError):
        with ResultLock(result):
            ResultLock(result).acquire()  # the same result twice in one process is refused too


def test_default_output_is_git_ignored():
    from sledmj import config

    env_set = os.environ.pop("SLEDMJ_RESULTS", None)
    try:
        assert config.runs_dir() == ROOT / "fitting" / "runs"
        assert config.results_dir() == ROOT / "fitting" / "results"  # the committed results, read
    finally:
        if env_set is not None:
            os.environ["SLEDMJ_RESULTS"] = env_set
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs git and a checkout")
    paths = ["fitting/runs/ind1-rotl.json", "fitting/runs/ind1-rotl.ckpt.json", "fitting/runs/ind1-rotl.lock",
             "fitting/runs/ind1-rotl.partial.json", "fitting/results/ind1-rotl.partial.json",
             "fitting/results/ind1-rotl.lock", "fitting/results/ind1-rotl.ckpt.json"]
    out = subprocess.run(["git", "check-ignore", "--no-index", *paths], capture_output=True, text=True, cwd=ROOT)
    assert sorted(out.stdout.split()) == sorted(paths), out


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_the_main_job_leaves_a_fresh_clone_clean(tmp_path):
    """The README's first command, on a copy of the checkout committed to a fresh repository."""
    clone = tmp_path / "clone"
    skip = shutil.ignore_patterns("fitting/runs", "*.ckpt.json", "*.lock", "*.partial.json")
    for part in ("sledmj", "fitting/cases", "fitting/templates", "fitting/results", "models"):
        shutil.copytree(ROOT / part, clone / part, ignore=skip, copy_function=shutil.copy2)
    for f in ("pyproject.toml", ".gitignore", "README.md"):
        shutil.copy2(ROOT / f, clone / f)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    subprocess.run(git + ["init", "-q"], cwd=clone, check=True)
    subprocess.run(git + ["add", "-A"], cwd=clone, check=True)
    subprocess.run(git + ["commit", "-q", "-m", "clone"], cwd=clone, check=True)
    env = {k: v for k, v in os.environ.items() if k not in ("SLEDMJ_RESULTS", "SLEDMJ_CASES", "SLEDMJ_TEMPLATES")}
    env["PYTHONPATH"] = str(clone)
    # the first command with a zero time limit (the folder choice is the same; it stops after its start)
    out = subprocess.run([sys.executable, "-m", "sledmj.fit", "--max-time", "0", "--quiet", "--json"],
                         capture_output=True, text=True, env=env, cwd=clone, timeout=600)
    assert out.returncode in (0, 1), out.stderr
    status = subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True, cwd=clone, check=True)
    assert status.stdout == "", status.stdout
    row = json.loads(out.stdout)
    assert row["written"] and all(w.startswith("fitting/runs/") for w in row["written"]), row
