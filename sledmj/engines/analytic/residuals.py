"""The 27 per-stride residuals of docs/model.md section 6 for the analytic engine: the one definition
is :func:`sledmj.model.kinematics.stride_residuals`, here fed from the constant array ``c``."""

from __future__ import annotations

import numpy as np

from sledmj.engines.analytic import dynamics as dyn
from sledmj.model import kinematics
from sledmj.model.layout import FOOT_EVENT, PERIODIC_STATE

#: Residual order of the 8 foot heights, as indices into the schedule's event order
#: (BL_TD, BL_LO, FL_TD, FL_LO, BR_TD, BR_LO, FR_TD, FR_LO); :data:`sledmj.model.layout.FOOT_EVENT`.
FOOT_ORDER = FOOT_EVENT


def stride_residuals(y_start: np.ndarray, y_end: np.ndarray, foot_heights: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(27) residuals of one stride: foot heights at events, apex, load, tugline and periodicity."""
    return kinematics.stride_residuals(y_start, y_end, foot_heights, dyn.geometry_from_constants(c))
#: State entries of the periodic residuals (14-26); :data:`sledmj.model.layout.PERIODIC_STATE`.
_PERIODIC = PERIODIC_STATE
