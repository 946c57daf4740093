"""Figures (matplotlib, PNG and PDF): pure plotting, nothing here reads data or writes reports.

Every helper takes ``ax=None``, draws into it (a new Agg-canvas figure when None) and returns
it; the ``*_figure`` functions compose whole figures. Nothing here calls ``show()`` or touches
pyplot's global state: figures are :class:`matplotlib.figure.Figure` objects on the Agg canvas.

* :mod:`sledmj.figures.style` -- :data:`LIMB_COLORS` (used by every sledmj figure and render);
* :mod:`sledmj.figures.footfall` -- Hildebrand stretch with force; template footfalls;
* :mod:`sledmj.figures.network` -- gait usage and transition network;
* :mod:`sledmj.figures.frequency` -- stride frequency over time;
* :mod:`sledmj.figures.stride`, :mod:`sledmj.figures.fit`, :mod:`sledmj.figures.imu`,
  :mod:`sledmj.figures.convergence` -- simulated strides, fits, IMU stance, MuJoCo convergence.

The pipeline that draws every figure of a recording is :mod:`sledmj.reports.recording`.
"""

from __future__ import annotations

from sledmj.figures.style import GAIT_COLORS, LIMB_COLORS, save

__all__ = ["GAIT_COLORS", "LIMB_COLORS", "save"]
