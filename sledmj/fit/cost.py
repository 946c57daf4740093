"""The fitting cost: a decision vector -> simulated strides -> template misfit plus consistency.

The cost of docs/model.md section 7, ``w_t |t_sim - t_exp|^2 + w_f |F_sim - F_exp|^2 + w_d |T_sim -
T_exp|^2 + w_r |R|^2``, with each template term divided by its target's total sum of squares,
so that it *is* ``1 - R2`` of the matching score (sledmj's scorer, :mod:`sledmj.fit.scores`):

* timing: the concatenated, offset timing vectors (``1 - R2_T``);
* force: the tugline tension on the template's uniform normalised grid (``1 - R2_F``);
* duration: the grids ``linspace(0, T, n)`` of each stride (``1 - R2_D``, which is
  ``4 (dT / T)^2`` for one stride);
* consistency ``R``: for a single stride the 25 active periodicity residuals
  (:data:`sledmj.model.layout.ACTIVE_RESIDUALS`; load height and rate are identically 0 and
  left out); for a sequence of strides that change gait (a transition) the 9 event-consistency
  residuals of each stride (:data:`sledmj.model.layout.EVENT_CONSISTENCY`: feet on the ground
  at their touchdowns and liftoffs, ``dz = 0`` at each stride's final apex); the 18
  start-minus-end entries of a transition's strides measure the change of gait and are not
  constrained.

Two optional terms (weight 0 by default; the transition cases use them): ``order`` squares how
far each pair of consecutive touchdowns falls short of the template's order (by a margin of
:data:`ORDER_MARGIN`): R2_T alone hardly sees a swapped hind pair, which is all that separates
TranR from RotL; ``admissibility`` squares the violations of the event-driven mode's rules
(:func:`admissibility_violations`), so that the fitted sequence is what the forward mode and
MuJoCo reproduce.

So with unit weights ``cost = (1 - R2_T) + (1 - R2_F) + (1 - R2_D) + w_r |R|^2``: the weights
say directly how much of which score a unit of cost buys. :meth:`FitProblem.residuals` returns
the vector whose squared norm is the cost (its slices: :class:`CostLayout`), for Gauss-Newton
steps and finite-difference gradients; :meth:`FitProblem.cost` the scalar.

``ties`` make a parameter follow another, ``dep = src`` or ``dep = src + offset`` (``{"k_pre_BL":
"k_swing_BL_0", ...}``: a steady gait, one swing stiffness per leg; ``{"k_swing_BL_0": ("k_pre_BL",
-23.8)}``: an imposed Delta k_swing); a tied parameter does not vary itself.

Two modes:

* ``prescribed`` (an engine that supports it: the analytic one): the decision vector holds
  parameters, the apex state and every stride's event times (:func:`sledmj.model.decision.pack`);
* ``forward`` (either engine): parameters and the apex state only; the events emerge from the
  event-driven simulation.

Either way each evaluation runs through the engine's prepared runner (``engine.prepare``; the
analytic one takes ~0.5 ms a stride and builds no objects).

The pieces: :mod:`sledmj.fit.terms` (weights, template terms, the vector's layout),
:mod:`sledmj.fit.admissibility`, :mod:`sledmj.fit.problem` (:class:`FitProblem`); this module
gathers their names.
"""

from sledmj.fit.admissibility import ADMISSIBILITY_SAMPLES, admissibility_violations
from sledmj.fit.problem import EVENT_RESIDUALS, FitProblem, Kind, Mode, consistency_residuals
from sledmj.fit.terms import FAILED_ENTRY, ORDER_MARGIN, CostLayout, CostWeights, Evaluation, TemplateTerms

__all__ = ["ADMISSIBILITY_SAMPLES", "EVENT_RESIDUALS", "FAILED_ENTRY", "ORDER_MARGIN", "CostLayout", "CostWeights",
           "Evaluation", "FitProblem", "Kind", "Mode", "TemplateTerms", "admissibility_violations",
           "consistency_residuals"]
