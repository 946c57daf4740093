"""Checkpoint and resume: an interrupted fit, resumed, ends exactly where an uninterrupted one does."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from sledmj.fit.checkpoint import Checkpoint, CheckpointError
from sledmj.fit.fitter import Fitter, OptimizerSettings

from fit_problems import quick_problem

SETTINGS = OptimizerSettings(penalties=(1e2,), restarts=2, max_evaluations=900, max_run_evaluations=250,
                             min_improvement=0.0, project=False, seed=3)


def test_interrupted_fit_resumes_to_the_same_result(tmp_path):
    problem = quick_problem()
    x0 = problem.x0()
    ref = Fitter(problem, SETTINGS, progress=False).run(x0)
    assert ref.stop == "completed" and len(ref.runs) == 3

    inside_second = ref.runs[0]["evaluations"] + 5  # simulations when the first run has ended, and a few more

    def interrupt(evals: int, cost: float) -> None:
        if evals > inside_second:
            raise KeyboardInterrupt

    ckpt = Checkpoint(tmp_path / "fit.checkpoint.json")
    problem = quick_problem()
    cut = Fitter(problem, SETTINGS, progress=False, checkpoint=ckpt, callback=interrupt).run(x0)
    assert cut.stop == "interrupted"
    assert ckpt.path.is_file()
    assert cut.evaluation.cost <= problem.cost(x0, residual_weight=1e2)  # the best point so far is kept
    saved = ckpt.load()
    assert saved.run == 1 and len(saved.runs_done) == 1

    problem = quick_problem()
    resumed = Fitter(problem, SETTINGS, progress=False, checkpoint=ckpt).run(x0)
    assert resumed.stop == "completed"
    np.testing.assert_array_equal(resumed.x, ref.x)
    # the resumed problem simulates its run's start once more: the uninterrupted fit had it kept
    # from the run before (FitProblem keeps its last simulation)
    assert ref.evaluations <= resumed.evaluations <= ref.evaluations + 1
    assert not ckpt.path.exists()  # cleared when the fit completes


def test_checkpoint_of_another_fit_is_refused(tmp_path):
    problem = quick_problem()
    ckpt = Checkpoint(tmp_path / "c.json")

    def stop_early(evals: int, cost: float) -> None:
        if evals > 50:
            raise KeyboardInterrupt

    Fitter(problem, SETTINGS, progress=False, checkpoint=ckpt, callback=stop_early).run(problem.x0())
    other = replace(SETTINGS, seed=4)
    with pytest.raises(CheckpointError, match="another fit"):
        Fitter(quick_problem(), other, progress=False, checkpoint=ckpt).run(problem.x0())
    ckpt.path.write_text("{not json", encoding="utf-8")
    with pytest.raises(CheckpointError, match="unreadable"):
        ckpt.load()
