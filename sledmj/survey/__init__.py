"""The survey of whole recordings: windowed fits of the recorded strides, with uncertainty, on Dask.

* :mod:`sledmj.survey.windows` -- runs of consecutive recorded strides and their targets;
* :mod:`sledmj.survey.start` -- each window's start from the committed fits;
* :mod:`sledmj.survey.chain` -- a long window's start grown from a shorter window's fit (``--start grow``);
* :mod:`sledmj.survey.task` -- one window's fit, a pure function (:func:`fit_window`);
* :mod:`sledmj.survey.uncertainty` -- Gauss-Newton/Laplace intervals and the identifiability rule;
* :mod:`sledmj.survey.run` -- the tasks on ``dask.distributed``, one atomic result file each;
* :mod:`sledmj.survey.stats` -- the pre-stated test of the study's mechanism (``docs/survey.md``);
* :mod:`sledmj.survey.profile` -- profile likelihoods of the pair contrasts;
* :mod:`sledmj.survey.survey` -- all of it for one recording (what ``python -m sledmj.survey`` runs);
* :mod:`sledmj.survey.report` -- the summary and figures (with :mod:`sledmj.reports.survey_figures`).
"""

from sledmj.survey.run import SurveyRun, run_survey, window_seed
from sledmj.survey.stats import summarise
from sledmj.survey.survey import SurveyOutput, survey
from sledmj.survey.task import SurveySettings, fit_window
from sledmj.survey.windows import Window, WindowSet, parse_select, windows

__all__ = ["SurveyOutput", "SurveyRun", "SurveySettings", "Window", "WindowSet", "fit_window", "parse_select",
           "run_survey", "summarise", "survey", "window_seed", "windows"]
