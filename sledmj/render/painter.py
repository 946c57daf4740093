"""Drawing model states with MuJoCo's offscreen renderer: the ``side`` camera of ``models/quad_load.xml``.

The camera is side-on, follows the torso and is rolled by the slope angle so that the true
horizontal is level and the ground shows its slope. The tugline is the drawn tendon; feet carry
the limb colours of the footfall figures (:data:`sledmj.figures.style.LIMB_COLORS`), left legs
are drawn nearer the camera.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from sledmj.render.backend import RenderError, select_gl_backend

if TYPE_CHECKING:  # pragma: no cover
    from sledmj.model import Model, Trajectory

#: Colour of the torso (a neutral dark grey, distinct from every limb colour).
TORSO_RGBA = (0.30, 0.32, 0.36, 1.0)
LIMB_RGBA = (0.62, 0.62, 0.65, 1.0)
#: Sideways offset of the left (toward the camera) and right legs, for the drawing only.
LEG_SPREAD = 0.12

_FALLBACK_LIMB_COLORS = {"LH": "#0072B2", "LF": "#56B4E9", "RF": "#E69F00", "RH": "#D55E00"}


def limb_rgba() -> dict[str, tuple[float, float, float, float]]:
    """RGBA of each leg's foot (model leg names), from the figures' limb palette."""
    from sledmj.model import LEG_TO_LIMB

    try:
        from sledmj.figures.style import LIMB_COLORS
    except ImportError:  # the figures package is optional here
        LIMB_COLORS = _FALLBACK_LIMB_COLORS
    out = {}
    for leg, limb in LEG_TO_LIMB.items():
        h = LIMB_COLORS[limb].lstrip("#")
        out[leg] = (*(int(h[i: i + 2], 16) / 255.0 for i in (0, 2, 4)), 1.0)
    return out


def render_model(model: "Model", settings=None):
    """The MuJoCo model used for drawing: the engine's, recoloured, legs spread sideways."""
    from sledmj.engines.mujoco import PhysicsSettings, build_spec
    from sledmj.model import LEGS

    spec = build_spec(model, settings or PhysicsSettings())
    colors = limb_rgba()
    spec.geom("torso").rgba = list(TORSO_RGBA)
    spec.geom("head").rgba = list(TORSO_RGBA)
    for leg in LEGS:
        body = spec.body(f"{leg}_leg")
        left = leg[1] == "L"
        body.pos = [body.pos[0], -LEG_SPREAD if left else LEG_SPREAD, 0.0]
        spec.geom(f"{leg}_paw").rgba = list(colors[leg])
        spec.geom(f"{leg}_limb").rgba = list(LIMB_RGBA)
    spec.tendon("tugline").width = 0.012
    return spec.compile()


class Painter:
    """Draws model states into RGB frames (``width`` x ``height``) with the ``side`` camera."""

    def __init__(self, model: "Model", width: int = 640, height: int = 360):
        backend = select_gl_backend()
        try:
            import mujoco

            from sledmj.engines.mujoco import ModelIndex
        except (ImportError, RuntimeError) as exc:  # MuJoCo's rendering reads MUJOCO_GL at import
            raise RenderError(f"could not import MuJoCo with MUJOCO_GL={backend} ({exc})") from None

        self.model = model
        self.m = render_model(model)
        self.m.vis.global_.offwidth = max(self.m.vis.global_.offwidth, width)
        self.m.vis.global_.offheight = max(self.m.vis.global_.offheight, height)
        self.d = mujoco.MjData(self.m)
        self.idx = ModelIndex(self.m)
        k_h, k_f = model.leg_stiffness()
        self.k_leg = np.array([k_h, k_f, k_h, k_f])
        try:
            self.renderer = mujoco.Renderer(self.m, height, width)
        except Exception as exc:  # GL errors come in several types
            raise RenderError(f"could not open a {width}x{height} offscreen renderer ({exc}); "
                              f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}") from None
        self.scene_option = mujoco.MjvOption()
        self.scene_option.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = True

    def pose(self, state: np.ndarray, leg_force: np.ndarray | None = None) -> None:
        """Set the drawing model to a model state; stance legs shortened by their force."""
        import mujoco

        qpos, qvel = self.idx.from_state(state)
        if leg_force is not None:
            qpos[self.idx.q_spring] = -np.asarray(leg_force) / self.k_leg
        self.d.qpos[:], self.d.qvel[:] = qpos, qvel
        mujoco.mj_forward(self.m, self.d)

    def frame(self, state: np.ndarray, leg_force: np.ndarray | None = None, *, segmentation: bool = False) -> np.ndarray:
        """One RGB frame (height x width x 3, uint8), or (with ``segmentation``) object ids (h x w x 2)."""
        self.pose(state, leg_force)
        if segmentation:
            self.renderer.enable_segmentation_rendering()
        self.renderer.update_scene(self.d, camera="side", scene_option=self.scene_option)
        img = self.renderer.render().copy()
        if segmentation:
            self.renderer.disable_segmentation_rendering()
        return img

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> "Painter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def frames_at(painter: Painter, traj: "Trajectory", times: Sequence[float]) -> list[np.ndarray]:
    """Frames of ``traj`` at ``times`` (states and leg forces interpolated linearly)."""
    states = traj.sample(np.asarray(times, dtype=float))
    forces = np.column_stack([np.interp(times, traj.t, traj.leg_force[:, j]) for j in range(4)])
    return [painter.frame(s, f) for s, f in zip(states, forces)]
