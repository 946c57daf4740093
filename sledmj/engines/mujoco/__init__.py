"""The MuJoCo engine: the quadruped-load model as ``models/quad_load.xml``, forward mode.

* :mod:`~sledmj.engines.mujoco.spec`     -- MJCF -> MjSpec -> MjModel from a :class:`~sledmj.model.Model`
* :mod:`~sledmj.engines.mujoco.events`   -- contact gating, touchdown/liftoff/apex inside a step
* :mod:`~sledmj.engines.mujoco.measures` -- model formulas on states (foot heights, tension, residuals)
* :mod:`~sledmj.engines.mujoco.engine`   -- :class:`MujocoEngine` (forward mode only) and its :class:`MujocoRunner`
* :mod:`~sledmj.engines.mujoco.run`      -- one run: native blocks, events located inside the step, the switches
* :mod:`~sledmj.engines.mujoco.kernels`  -- the run's compiled per-block helpers (signals, checks, samples, forces)
* :mod:`~sledmj.engines.mujoco.output`   -- the run's :class:`~sledmj.model.Trajectory`
"""

from sledmj.engines.mujoco.engine import PRESETS, MujocoEngine, MujocoRunner, StanceAtStartError, check_start, legs_in_stance_at_start
from sledmj.engines.mujoco.spec import ModelIndex, PhysicsSettings, build_spec, compile_model, mjcf_path

__all__ = ["PRESETS", "MujocoEngine", "MujocoRunner", "StanceAtStartError", "check_start", "legs_in_stance_at_start", "ModelIndex", "PhysicsSettings", "build_spec", "compile_model", "mjcf_path"]
