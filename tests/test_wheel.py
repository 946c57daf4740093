"""The wheel runs the main job: build it, install it into a fresh virtual environment, and run a
short default fit from a folder outside the source tree.

Nothing is downloaded: the wheel is built without build isolation from a copy of the project's
files (so the shared checkout gets no ``build/`` or ``.egg-info``), installed with ``--no-deps
--no-index``, and the fresh environment finds the dependencies through a ``.pth`` line naming
this environment's site-packages (a plain path line: the editable install's finder there is not
run, so ``sledmj`` can only come from the wheel).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: What a wheel is built from (pyproject.toml's packages and data-files).
SOURCES = ("pyproject.toml", "README.md", "sledmj", "models", "fitting/cases", "fitting/templates")

pytestmark = pytest.mark.slow  # about 1-2 minutes on 2 cores (build, install, numba's first compile, the fit)


def _run(cmd: list[str], *, cwd: Path, env: dict[str, str] | None = None, timeout: float = 600,
         ok: tuple[int, ...] = (0,)) -> str:
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode in ok, f"{' '.join(map(str, cmd))} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def test_the_wheel_runs_a_short_default_fit_outside_the_source_tree(tmp_path):
    src = tmp_path / "src"
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(ROOT / name, src / name)
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q", "-w", str(dist),
          str(src)], cwd=tmp_path)
    wheel = next(dist.glob("sledmj-*.whl"))

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=tmp_path)
    py = venv / "bin" / "python"
    site = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], cwd=tmp_path).strip())
    (site / "_sledmj_test_deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    _run([str(py), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)], cwd=tmp_path)

    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("SLEDMJ_") and k != "PYTHONPATH"}
    where = _run([str(py), "-c", "import sledmj, sledmj.config as c; print(sledmj.__file__); print(c.cases_dir())"],
                 cwd=work, env=env).splitlines()
    assert Path(where[0]).is_relative_to(venv), f"sledmj imported from {where[0]}, not the wheel"
    assert Path(where[1]).is_relative_to(venv) and (Path(where[1]) / "ind1-rotl.toml").is_file()

    out = _run([str(py), "-m", "sledmj.fit", "--max-time", "5", "--quiet", "--json", "--results-dir", str(work / "out")],
               cwd=work, env=env, timeout=900, ok=(0, 1))  # 1: a 5 s fit may miss the paper's floors
    row = json.loads(out)
    assert row["case"] == "ind1-rotl" and Path(row["result_path"]).is_file()
    assert Path(row["result_path"]).is_relative_to(work / "out")
