"""Build the MuJoCo model of a :class:`sledmj.model.Model` from ``models/quad_load.xml``.

The MJCF file holds the structure and the Table-I defaults (STYLE.md: physical parameters live in
the MJCF); this module edits the parsed :class:`mujoco.MjSpec` element by element from the named
parameters and the engine's numerical settings, then compiles it. No XML text is templated.

It also owns the one mapping between MuJoCo's ``qpos``/``qvel`` and the model's 16-entry state
(:class:`ModelIndex`), and the model formulas shared by the engine and the renderer.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import mujoco
import numpy as np

from sledmj.errors import ParameterError, SledmjError
from sledmj.model import LEGS, STATE_INDEX, Model, State
from sledmj.model.layout import N_STATE
from sledmj.model.legs import IS_HIND

#: Environment variable that points at another copy of ``quad_load.xml``.
MJCF_ENV = "SLEDMJ_MJCF"
#: Where a non-editable install puts its copy, under the install prefix (``data-files`` of
#: ``pyproject.toml``).
INSTALLED_MJCF = Path("share") / "sledmj" / "models" / "quad_load.xml"
#: Lowest allowed leg length fraction of the leg spring's travel (the stop is at rest length).
LEG_TRAVEL = 0.8

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
_SOLVERS = {"pgs": mujoco.mjtSolver.mjSOL_PGS, "cg": mujoco.mjtSolver.mjSOL_CG, "newton": mujoco.mjtSolver.mjSOL_NEWTON}


class MjcfNotFoundError(SledmjError, FileNotFoundError):
    """``quad_load.xml`` is in none of the places :func:`mjcf_path` looks; the message lists them."""


def mjcf_candidates(module_file: Path | str = __file__) -> list[Path]:
    """Where :func:`mjcf_path` looks, in order: ``$SLEDMJ_MJCF``; ``models/`` of the source tree;
    ``share/sledmj/models/`` under each directory above the installed package (the install
    prefix of a venv, ``--prefix`` or ``--user`` install); under ``sysconfig``'s data paths."""
    env = os.environ.get(MJCF_ENV)
    out = [Path(env)] if env else []
    out += _install_candidates(str(module_file))
    seen: set[Path] = set()
    return [p for p in out if not (p in seen or seen.add(p))]


@lru_cache(maxsize=8)
def _install_candidates(module_file: str) -> tuple[Path, ...]:
    """The candidates that do not depend on the environment (resolved once: ``sysconfig`` and
    ``Path.resolve`` cost ~1 ms, a tenth of a MuJoCo stride, on every model build)."""
    import sysconfig

    path = Path(module_file).resolve()
    out = [path.parents[3] / "models" / "quad_load.xml"]
    package = path.parents[2]  # .../site-packages/sledmj
    out += [up / INSTALLED_MJCF for up in list(package.parents)[:5]]
    for scheme in (None, f"{os.name}_user"):
        try:
            data = sysconfig.get_path("data", scheme) if scheme else sysconfig.get_path("data")
        except KeyError:
            continue
        out.append(Path(data) / INSTALLED_MJCF)
    return tuple(out)


def mjcf_path() -> Path:
    """Where ``quad_load.xml`` is: the first of :func:`mjcf_candidates` that exists."""
    candidates = mjcf_candidates()
    for path in candidates:
        if path.is_file():
            return path
    raise MjcfNotFoundError(
        "models/quad_load.xml not found (looked in: " + ", ".join(map(str, candidates)) + "); "
        f"reinstall sledmj (pip install . or pip install -e . from its source tree) or set {MJCF_ENV}=/path/to/quad_load.xml"
    )


@dataclass(frozen=True)
class PhysicsSettings:
    """Numerical settings of the MuJoCo twin (the physics is the :class:`Model`'s).

    foot_mass: mass of each foot [m]; the model's massless leg is the limit ``foot_mass -> 0``.
    timestep: integration step [sqrt(l0/g)].
    integrator, cone, solver, iterations, ls_iterations, tolerance, impratio: ``mjOption`` fields.
    contact_steps: time constant of foot contacts and leg stops, in timesteps; below 2 (MuJoCo's
        ``refsafe`` floor) the refsafe flag is switched off. The default 1.25 at dt 1.6e-3 is the
        time constant 2e-3, as 2 steps at the earlier default dt 1e-3 (docs/mujoco-model.md section 3).
    contact_dampratio: their damping ratio (2: a foot stopped at its touchdown instant does not
        bounce, and sinks a quarter as deep as at 4, since the reference stiffness goes as 1/ratio^2).
    solimp: impedance (d0, dwidth, width) of contacts and leg stops.
    friction: foot-ground sliding friction coefficient (above every stance leg's tan(psi)).
    foot_radius: collision radius of the feet; the ground sits at ``z = -foot_radius``.
    reset_feet: at touchdown, give the foot zero velocity by resetting its leg's rates (the
        model's touchdown reset; the foot's momentum is dropped instead of kicking the torso),
        and at liftoff stop the leg spring's extension (the model's rigid swing leg).
    compensate_mass: torso mass ``1 - 4 m_foot``, so that the whole body has the model's mass 1.
    leg_stop: how a swinging leg is held at rest length: ``"spring"`` (the engine switches the
        leg's slide to a stiff, critically damped spring for the swing, :attr:`stop_steps` steps
        to its time constant, and to the leg spring at touchdown: no constraint rows in swing) or
        ``"limit"`` (the MJCF's hard stop at rest length, a constraint row per swinging leg).
    stop_steps: the swing spring's period over 2 pi, in timesteps (``"spring"`` stop).
    liftoff_arm: a stance leg may lift off only once its spring has been compressed by more than
        this fraction of ``l`` in that stance (docs/mujoco-model.md section 3).
    """

    foot_mass: float = 1e-4
    timestep: float = 1.6e-3
    integrator: str = "euler"
    cone: str = "elliptic"
    solver: str = "pgs"
    iterations: int = 20
    ls_iterations: int = 50
    tolerance: float = 1e-8
    impratio: float = 100.0
    contact_steps: float = 1.25
    contact_dampratio: float = 2.0
    solimp: tuple[float, float, float] = (0.99, 0.999, 0.001)
    friction: float = 2.0
    foot_radius: float = 2e-3
    reset_feet: bool = True
    compensate_mass: bool = True
    leg_stop: str = "spring"
    stop_steps: float = 1.0
    liftoff_arm: float = 1e-5

    def __post_init__(self) -> None:
        if not (0 < self.foot_mass <= 0.1):
            raise ParameterError(f"foot_mass must be in (0, 0.1], got {self.foot_mass}")
        if not (0 < self.timestep <= 5e-3):
            raise ParameterError(f"timestep must be in (0, 5e-3], got {self.timestep}")
        for name, table in (("integrator", _INTEGRATORS), ("cone", _CONES), ("solver", _SOLVERS)):
            if getattr(self, name) not in table:
                raise ParameterError(f"{name} must be one of {', '.join(table)}, got {getattr(self, name)!r}")
        if not self.contact_steps >= 1:
            raise ParameterError(f"contact_steps must be >= 1 (below 2 MuJoCo's refsafe clamp is switched off), got {self.contact_steps}")
        if self.leg_stop not in ("spring", "limit"):
            raise ParameterError(f"leg_stop must be 'spring' or 'limit', got {self.leg_stop!r}")
        if not self.stop_steps >= 0.5:
            raise ParameterError(f"stop_steps must be >= 0.5 (a stiffer swing spring is unstable), got {self.stop_steps}")
        if not 0 < self.liftoff_arm < 0.5:
            raise ParameterError(f"liftoff_arm must be in (0, 0.5) (a fraction of the leg length), got {self.liftoff_arm}")
        if self.iterations < 1 or self.ls_iterations < 1:
            raise ParameterError("iterations and ls_iterations must be >= 1")


@lru_cache(maxsize=4)
def _parsed(path: str, mtime_ns: int, visual: bool = True) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(path)
    if not visual:  # the geoms that only draw: no contact, no mass (deleted once per file version)
        for g in list(spec.geoms):
            if g.contype == 0 and g.conaffinity == 0 and g.mass == 0 and not g.name.endswith("_foot"):
                spec.delete(g)
    return spec


def load_spec(path: Path | None = None, *, visual: bool = True) -> mujoco.MjSpec:
    """A fresh copy of the parsed MJCF (parsed once per file version); ``visual=False``: without
    the geoms that only draw (torso, head, limbs, paws, load; no contact, no mass)."""
    path = Path(path or mjcf_path())
    return _parsed(str(path), path.stat().st_mtime_ns, visual).copy()


def build_spec(model: Model, settings: PhysicsSettings = PhysicsSettings(), *, path: Path | None = None,
               visual: bool = True) -> mujoco.MjSpec:
    """The parsed MJCF with every parameter of ``model`` and every setting applied."""
    p = model.params
    spec = load_spec(path, visual=visual)
    l = p.value("l")
    l_b = model.l_b()
    k_h, k_f = model.leg_stiffness()
    th_s = p.value("theta_s")
    h_l = p.value("H_L")
    dt = settings.timestep

    opt = spec.option
    opt.gravity = [math.sin(th_s), 0.0, -math.cos(th_s)]
    opt.timestep = dt
    opt.integrator = _INTEGRATORS[settings.integrator]
    opt.cone = _CONES[settings.cone]
    opt.solver = _SOLVERS[settings.solver]
    opt.iterations = settings.iterations
    opt.ls_iterations = settings.ls_iterations
    opt.tolerance = settings.tolerance
    opt.impratio = settings.impratio
    # below 2 steps MuJoCo's refsafe would clamp the contacts' time constant to 2 steps
    refsafe = int(mujoco.mjtDisableBit.mjDSBL_REFSAFE)
    opt.disableflags = opt.disableflags | refsafe if settings.contact_steps < 2 else opt.disableflags & ~refsafe

    solref = [settings.contact_steps * dt, settings.contact_dampratio]
    solimp = [*settings.solimp, 0.5, 2.0]

    torso = spec.body("torso")
    torso.mass = 1.0 - 4 * settings.foot_mass if settings.compensate_mass else 1.0
    j = p.value("J")
    torso.inertia = [j, j, j]
    if visual:
        spec.geom("torso").fromto = [-l_b, 0, 0, 1 - l_b, 0, 0]
        spec.geom("head").pos = [1 - l_b + 0.08, 0, 0.06]
    cam = spec.camera("side")
    c, s = math.cos(th_s), math.sin(th_s)
    cam.alt.xyaxes = [c, 0.0, s, -s, 0.0, c]

    for leg, hind in zip(LEGS, IS_HIND):
        spec.body(f"{leg}_leg").pos = [-l_b if hind else 1 - l_b, 0, 0]
        if visual:
            spec.geom(f"{leg}_limb").fromto = [0, 0, 0, 0, 0, -l]
        spec.body(f"{leg}_foot").pos = [0, 0, -l]
        spring = spec.joint(f"{leg}_spring")
        spring.stiffness = [k_h if hind else k_f, 0.0, 0.0]
        spring.range = [-LEG_TRAVEL * l, 0.0]
        if settings.leg_stop == "spring":
            spring.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        spring.solref_limit = solref
        spring.solimp_limit = solimp
        swing = spec.joint(f"{leg}_swing")
        swing.stiffness = [p.value(f"k_pre_{leg}") * settings.foot_mass, 0.0, 0.0]
        foot = spec.geom(f"{leg}_foot")
        foot.mass = settings.foot_mass
        foot.size = [settings.foot_radius, 0, 0]
        foot.solref = solref
        foot.solimp = solimp
        foot.friction = [settings.friction, 0.0, 0.0]
    spec.geom("ground").pos = [0, 0, -settings.foot_radius]
    spec.geom("ground").solref = solref
    spec.geom("ground").solimp = solimp

    load = spec.body("load")
    load.mass = p.value("M_L")
    load.pos = [load.pos[0], 0.0, h_l]
    if visual:
        spec.geom("load_strut").fromto = [0, 0, 0, 0, 0, -h_l]
    tug = spec.tendon("tugline")
    tug.stiffness = [p.value("k_t"), 0.0, 0.0]
    tug.springlength = [0.0, p.value("l_t")]
    spec.actuator("load_friction").biasprm[0] = -model.load_friction()
    return spec


def compile_model(model: Model, settings: PhysicsSettings = PhysicsSettings(), *, visual: bool = True) -> mujoco.MjModel:
    """The compiled MuJoCo model of ``model`` under ``settings``; ``visual=False`` leaves out the
    geoms that only draw (no contact, no mass: torso, head, limbs, paws, load): the same dynamics,
    number for number, at ~6 % less a step (collision detection visits 5 geoms instead of 17)."""
    return build_spec(model, settings, visual=visual).compile()


class ModelIndex:
    """Addresses of the named joints, geoms and sites in a compiled model; state <-> qpos/qvel."""

    def __init__(self, m: mujoco.MjModel):
        def jq(name: str) -> int:
            return int(m.jnt_qposadr[m.joint(name).id])

        def jv(name: str) -> int:
            return int(m.jnt_dofadr[m.joint(name).id])

        self.nq, self.nv = m.nq, m.nv
        self.q_x, self.q_z, self.q_pitch, self.q_load = jq("x"), jq("z"), jq("pitch"), jq("x_load")
        self.v_x, self.v_z, self.v_pitch, self.v_load = jv("x"), jv("z"), jv("pitch"), jv("x_load")
        self.q_swing = np.array([jq(f"{leg}_swing") for leg in LEGS])
        self.v_swing = np.array([jv(f"{leg}_swing") for leg in LEGS])
        self.q_spring = np.array([jq(f"{leg}_spring") for leg in LEGS])
        self.v_spring = np.array([jv(f"{leg}_spring") for leg in LEGS])
        self.j_swing = np.array([m.joint(f"{leg}_swing").id for leg in LEGS])
        self.j_spring = np.array([m.joint(f"{leg}_spring").id for leg in LEGS])
        self.g_foot = np.array([m.geom(f"{leg}_foot").id for leg in LEGS])
        self.g_ground = m.geom("ground").id
        self.s_foot = np.array([m.site(f"{leg}_foot").id for leg in LEGS])
        self.b_torso = m.body("torso").id
        self.b_feet = np.array([m.body(f"{leg}_foot").id for leg in LEGS])
        self.tendon = m.tendon("tugline").id
        # a foot's contype when its contact is on: the ground's conaffinity (the ground never
        # changes; a foot's own contype is what the last run on a reused model left, 0 if off)
        self.foot_contype = int(m.geom_conaffinity[self.g_ground])

    @cached_property
    def _columns(self) -> tuple[np.ndarray, np.ndarray]:
        """(qpos or qvel selector, address) per state entry, in :data:`STATE_NAMES` order."""
        src = np.zeros(N_STATE, dtype=int)  # 0 = qpos, 1 = qvel
        adr = np.zeros(N_STATE, dtype=int)
        pairs = [("x", self.q_x, self.v_x), ("z", self.q_z, self.v_z), ("pitch", self.q_pitch, self.v_pitch),
                 ("x_load", self.q_load, self.v_load)]
        pairs += [(f"alpha_{leg}", self.q_swing[i], self.v_swing[i]) for i, leg in enumerate(LEGS)]
        for name, qa, va in pairs:
            d = "d" + name
            src[STATE_INDEX[name]], adr[STATE_INDEX[name]] = 0, qa
            src[STATE_INDEX[d]], adr[STATE_INDEX[d]] = 1, va
        return src, adr

    @cached_property
    def state_columns(self) -> np.ndarray:
        """(16) column of each model-state entry in ``[qpos | qvel]`` (add 1 for a FULLPHYSICS row)."""
        src, adr = self._columns
        return np.where(src == 0, adr, self.nq + adr)

    def to_state(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Model states ((N x) 16) from ``qpos`` ((N x) nq) and ``qvel`` ((N x) nv)."""
        both = np.concatenate([np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)], axis=-1)
        return both[..., self.state_columns]

    def from_state(self, state: State | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(qpos, qvel) of a model state with every leg at rest length and not extending."""
        v = state.vector if isinstance(state, State) else np.asarray(state, dtype=float)
        src, adr = self._columns
        qpos, qvel = np.zeros(self.nq), np.zeros(self.nv)
        qpos[adr[src == 0]] = v[src == 0]
        qvel[adr[src == 1]] = v[src == 1]
        return qpos, qvel
