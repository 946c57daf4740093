"""Fitting the quadruped-load model to the sled dogs' templates with NLopt (docs/model.md section 7).

``python -m sledmj.fit [CASE ...] [--all] [--engine analytic|mujoco] [--report DIR] [--json]``
(:mod:`sledmj.cli.fit`). The pieces, one concept each:

* :mod:`sledmj.fit.cases` -- the TOML case files of ``fitting/cases`` (:func:`load_case`);
* :mod:`sledmj.fit.cost` -- the cost, ``sum w (1 - R2) + w_r |R|^2``, and its names, from
  :mod:`sledmj.fit.terms` (weights, template terms, the cost vector's layout),
  :mod:`sledmj.fit.admissibility` (the forward mode's rules) and :mod:`sledmj.fit.problem`
  (decision vector -> engine runner -> cost vector, :class:`FitProblem`);
* :mod:`sledmj.fit.fitter` -- NLopt local runs in whitened coordinates, penalty stages, restarts
  and the projection onto ``R = 0`` (:class:`Fitter`, :class:`OptimizerSettings`);
* :mod:`sledmj.fit.checkpoint` -- resuming an interrupted fit;
* :mod:`sledmj.fit.coldstart` -- the cold start from Table-I defaults and the load-side pre-fit;
* :mod:`sledmj.fit.hop` -- Delta k_swing basin hopping of transition fits;
* :mod:`sledmj.fit.sensitivity` -- Delta k_swing scans of transition fits;
* :mod:`sledmj.fit.crossengine` -- a fit re-simulated forward on both engines;
* :mod:`sledmj.fit.pipeline` -- one case end to end: target, start, fit, result file (:func:`fit_case`);
* :mod:`sledmj.fit.report` -- the Markdown report with its figures (:mod:`sledmj.figures.fit`).
"""

from sledmj.fit.cases import CaseError, FitCase, list_cases, load_case
from sledmj.fit.cost import CostWeights, Evaluation, FitProblem
from sledmj.fit.fitter import Fitter, FitResult, OptimizerSettings, project

__all__ = ["CaseError", "CostWeights", "Evaluation", "FitCase", "FitProblem", "FitResult", "Fitter",
           "OptimizerSettings", "fit_case", "list_cases", "load_case", "project"]


def fit_case(*args, **kwargs):
    """:func:`sledmj.fit.pipeline.fit_case` (imported lazily: it pulls in both engines)."""
    from sledmj.fit.pipeline import fit_case as _fit_case

    return _fit_case(*args, **kwargs)
