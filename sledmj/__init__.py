"""sledmj: biomechanics of load-pulling quadrupeds.

The package follows the study's flow, one subpackage or module per stage:

* :mod:`sledmj.data`      -- field recordings (stance labels, tugline force, IMU)
* :mod:`sledmj.data.strides`   -- stride segmentation, timing vectors, gallop classification
* :mod:`sledmj.data.stats`     -- gait usage, transitions, stance/swing and stride-frequency statistics
* :mod:`sledmj.data.templates` -- per-gait and per-transition templates
* :mod:`sledmj.model`     -- named parameters, state, event schedule, trajectory
* :mod:`sledmj.engines`   -- one engine interface, two engines (analytic, MuJoCo)
* :mod:`sledmj.fit`       -- NLopt fitting of templates
* :mod:`sledmj.figures`   -- plots; :mod:`sledmj.render` -- offscreen MuJoCo renders

Submodules are imported on demand, so ``python -m sledmj.<tool>`` runs cleanly.
"""

from sledmj._version import __version__

__all__ = ["__version__"]
