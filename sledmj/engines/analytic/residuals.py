"""The 27 per-stride residuals of MODEL.md section 6, from a stride's start and end states."""

from __future__ import annotations

import numpy as np

from sledmj.engines.analytic import dynamics as dyn

#: Residual order of the 8 foot heights, as indices into the schedule's event order
#: (BL_TD, BL_LO, FL_TD, FL_LO, BR_TD, BR_LO, FR_TD, FR_LO).
FOOT_ORDER = np.array([0, 2, 1, 3, 4, 6, 5, 7])
_PERIODIC = np.array([1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13])  # dx, z, dz, th, dth, alphas and rates


def stride_residuals(y_start: np.ndarray, y_end: np.ndarray, foot_heights: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(27) residuals of one stride: foot heights at events, apex, load, tugline and periodicity."""
    r = np.zeros(27)
    r[0:8] = np.asarray(foot_heights)[FOOT_ORDER]
    r[8] = y_end[3]
    r[9] = dyn.tug_tension(y_end, c)[0] - dyn.tug_tension(y_start, c)[0]
    r[10] = y_start[15] - y_end[15]
    r[11] = 0.0  # load height is a parameter here: always 0
    r[12] = 0.0
    r[13] = np.hypot(y_start[0] - y_start[14], y_start[2]) - np.hypot(y_end[0] - y_end[14], y_end[2])
    r[14:27] = y_start[_PERIODIC] - y_end[_PERIODIC]
    return r
