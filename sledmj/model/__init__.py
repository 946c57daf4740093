"""Model objects shared by every engine: named parameters, state, schedule, options, trajectory."""

from sledmj.model.legs import EVENT_NAMES, LEG_TO_LIMB, LEGS, LIMB_TO_LEG, LIMBS, SCHEDULE_COLUMNS
from sledmj.model.options import ModelOptions
from sledmj.model.parameters import (
    BODY_PARAMETERS,
    Parameter,
    Parameters,
    default_parameters,
    k_pre_name,
    k_swing_name,
    n_strides_of,
)
from sledmj.model.schedule import Schedule
from sledmj.model.layout import RESIDUAL_NAMES, STATE_INDEX, STATE_NAMES
from sledmj.model.state import State
from sledmj.model.system import Model
from sledmj.model.trajectory import Trajectory

__all__ = [
    "BODY_PARAMETERS", "EVENT_NAMES", "LEGS", "LEG_TO_LIMB", "LIMBS", "LIMB_TO_LEG", "Model",
    "ModelOptions", "Parameter", "Parameters", "RESIDUAL_NAMES", "SCHEDULE_COLUMNS", "STATE_INDEX",
    "STATE_NAMES", "Schedule", "State", "Trajectory", "default_parameters", "k_pre_name",
    "k_swing_name", "n_strides_of",
]
