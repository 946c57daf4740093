"""Whether a periodic orbit can serve as a forward-mode cross-validation case.

The analytic foot is pinned; a MuJoCo foot slips once a stance leg leans beyond its friction
cone, and a forward (event-driven) run only reproduces an orbit whose feet do not cross the
ground before their touchdowns.
"""

from __future__ import annotations

import numpy as np

from sledmj.io.run import extend_model
from sledmj.model import Model, State
from sledmj.model.kinematics import leg_angle_to_vertical

def foot_friction_needed(model: Model, state0: State, strides: int = 2) -> float:
    """The largest ``|tan psi|`` of a stance leg in the analytic forward run: the foot-ground
    friction coefficient that holds every foot (the model's leg force is along the leg)."""
    from sledmj.engines.analytic import AnalyticEngine

    tr = AnalyticEngine().simulate(extend_model(model, strides), state0, strides)
    psi = np.column_stack([leg_angle_to_vertical(tr.states, i) for i in range(4)])
    ratio = np.where(tr.stance, np.abs(np.tan(psi)), 0.0)
    return float(ratio.max()) if ratio.size else 0.0


def inadmissible(sol, friction: float | None = None) -> str:
    """Why a solved periodic orbit cannot serve as a forward-mode case ("" if it can).

    * the analytic forward (event-driven) run must take the events of the solved schedule (no
      foot crosses the ground before its touchdown, no stance degenerates);
    * over two strides, every stance leg's ``|tan psi|`` must stay within the MuJoCo feet's
      friction coefficient (``friction``, default :class:`PhysicsSettings`'s): the analytic foot
      is pinned, a real one slips beyond it.
    """
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.engines.mujoco import PhysicsSettings

    fwd = AnalyticEngine().simulate(sol.model, sol.state0, 1)
    if not (fwd.success and np.allclose(fwd.events, sol.schedule.as_array(), atol=1e-6 * sol.schedule.durations[0])):
        return "the forward run takes other events"
    mu = PhysicsSettings.friction if friction is None else float(friction)
    need = foot_friction_needed(sol.model, sol.state0)
    if need > mu:
        return f"its stance legs need a foot friction coefficient of {need:.2f} (|tan psi|), above the MuJoCo feet's {mu:g}"
    return ""
