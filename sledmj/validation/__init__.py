"""Cross-validation of the MuJoCo engine against the analytic engine (``python -m sledmj.validate``).

* :mod:`sledmj.validation.cases` -- :class:`Case`, the pinned gallops, where the cases come from;
* :mod:`sledmj.validation.admissibility` -- whether an orbit can serve as a forward-mode case;
* :mod:`sledmj.validation.compare` -- :class:`Comparison` of a MuJoCo run against the analytic one;
* :mod:`sledmj.validation.report` -- :func:`validate` (the whole study), the convergence study.
"""

from sledmj.validation.admissibility import foot_friction_needed, inadmissible
from sledmj.validation.cases import PINNED_GALLOPS, Case, Unsolved, pinned_gallop, solved_gallops, transition_cases
from sledmj.validation.compare import EVENT_TARGET, FORCE_R2_TARGET, Comparison, compare, run_case, swing_option_gap
from sledmj.validation.report import FOOT_MASSES, TIMESTEPS, Report, convergence, convergence_markdown, validate

__all__ = ["EVENT_TARGET", "FORCE_R2_TARGET", "FOOT_MASSES", "PINNED_GALLOPS", "TIMESTEPS", "Case", "Comparison", "Report",
           "Unsolved", "compare", "convergence", "convergence_markdown", "foot_friction_needed", "inadmissible",
           "pinned_gallop", "run_case", "solved_gallops", "swing_option_gap", "transition_cases", "validate"]
