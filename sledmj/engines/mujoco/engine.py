"""The MuJoCo engine: event-driven (forward) simulation of ``models/quad_load.xml``.

The physics advances in blocks of native steps (one persistent :class:`mujoco.rollout.Rollout`,
one call per block, no Python in the step loop), which return the state after every step. A
compiled scan (:func:`sledmj.engines.mujoco.events.scan_rows`) finds the block's first event;
for a touchdown, liftoff or apex the run restarts from the row *before* the event's step with a
sub-step to the event's instant (the linear crossing of its gating function, refined by one
secant step) and changes the model there, in place; the rest of the block is discarded. So no
switch waits for a step boundary, and the events move smoothly with the timestep and the
parameters. A block ends one step after the next event predicted from the current state
(:func:`~sledmj.engines.mujoco.events.steps_to_event`), at most ``block_steps``.

* touchdown: the leg's hinge stiffness is set to 0 (the model has no torque about a stance
  foot), its slide becomes the leg spring, and the foot is given zero velocity by resetting its
  leg's rates -- the model's touchdown reset of a massless leg -- and put a hair
  (:data:`TOUCHDOWN_DEPTH`) into the ground, so that its contact acts from the next step;
* liftoff: the hinge stiffness becomes that swing's ``k_post * m_foot``, the foot's contact is
  switched off (gating), the slide is held at rest length again (the rigid swing leg: a stiff,
  critically damped spring, or the MJCF's stop with ``leg_stop="limit"``) and its extension reset;
* re-emergence ahead of the hip: the foot's contact is switched on (at the row: the foot is
  above the ground, so the instant changes nothing).

The model's options are honoured: the load friction law (in the compiled model) and the swing
option: with ``swing="authors"`` (the default) each foot is given ``m_foot`` times the tugline's
acceleration of the torso, per step through the rollout's control input, so that the feet swing
as if the tugline did not pull the hip (the authors' swing equation); ``"consistent"`` is the
plain physics.

The torso's mass is ``1 - 4 m_foot``, so that the whole body has the model's mass. What remains
of the foot mass (the swinging feet's reaction on the torso) moves events about linearly in
``m_foot``. Why the settings are what they are, with their measurements: ``docs/mujoco-model.md``.

Output samples are the first states at or past each multiple of ``sample_interval`` (plus every
event, twice, and every stride end); the tugline tension comes from the model state
(:func:`sledmj.model.kinematics.tug_tension`) and a stance leg's ground reaction is its spring
force along the leg (exact for a massless foot, O(m_foot) here).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import asdict
from typing import ClassVar, Sequence

import mujoco
import numpy as np
from mujoco import rollout

from sledmj.engines.base import Capabilities, Values, require, values_dict
from sledmj.engines.mujoco.run import _XFRC, _Run
from sledmj.engines.mujoco.spec import ModelIndex, PhysicsSettings, compile_model, mjcf_path
from sledmj.errors import ParameterError, SledmjError
from sledmj.model import Model, Schedule, State, Trajectory
from sledmj.model.schedule import legs_in_stance_at_start

#: Named settings (keywords of :class:`MujocoEngine`, :meth:`MujocoEngine.preset`). ``"fast"``: dt 2e-3
#: with the contact's time constant 2 steps (4e-3), 20 PGS sweeps (the friction of feet at the edge
#: of the cone converges) and a stance leg armed for liftoff only past 1e-3 l of compression (a light
#: foot's rebound in the softer contact is no liftoff). Measured speed and the cases it fails:
#: docs/mujoco-model.md sections 3.1 and 4.
PRESETS: dict[str, dict] = {"fast": dict(timestep=2e-3, contact_steps=2.0, iterations=20, liftoff_arm=1e-3)}

#: Parameters the compiled model does not depend on (the swing stiffnesses are set at each run's start).
_RUNTIME_PARAMETERS = ("k_pre_", "k_swing_")


#: Compiled models kept for :meth:`MujocoEngine.simulate` (least recently used dropped first).
MODEL_CACHE_SIZE = 8
#: key -> (MjModel, MjData, ModelIndex); an entry is taken out while a run uses it.
_MODELS: "OrderedDict[tuple, tuple[mujoco.MjModel, mujoco.MjData, ModelIndex]]" = OrderedDict()


def _model_key(model: Model, settings: PhysicsSettings) -> tuple:
    """What a compiled engine model depends on: every parameter but the runtime ones (bit for bit:
    ``float.hex``), the options, the settings and the MJCF file's version."""
    path = mjcf_path()
    values = tuple((n, float(v).hex()) for n, v in model.params.valuesdict().items() if not n.startswith(_RUNTIME_PARAMETERS))
    return values, model.options, settings, str(path), path.stat().st_mtime_ns


def take_model(model: Model, settings: PhysicsSettings) -> tuple[tuple, tuple[mujoco.MjModel, mujoco.MjData, ModelIndex]]:
    """``(key, (m, d, index))``: the compiled model of ``model`` with its MjData and index, from the
    cache (taken out of it: give it back with :func:`give_model` when the run is over) or compiled.

    A run sets everything it changes in the model (contacts, swing stiffnesses, leg slides) at its
    start (:meth:`_Run.start`), so a reused model gives the trajectory of a fresh one, number for
    number (as :class:`MujocoRunner`'s reuse); the compile (~1 ms a stride) is saved."""
    key = _model_key(model, settings)
    entry = _MODELS.pop(key, None)
    if entry is None:
        m = compile_model(model, settings, visual=False)
        entry = (m, mujoco.MjData(m), ModelIndex(m))
    return key, entry


def give_model(key: tuple, entry: tuple) -> None:
    """Put a model taken by :func:`take_model` back (after a run that ended normally)."""
    _MODELS[key] = entry
    _MODELS.move_to_end(key)
    while len(_MODELS) > MODEL_CACHE_SIZE:
        _MODELS.popitem(last=False)


class StanceAtStartError(SledmjError, ValueError):
    """A leg is in stance at the start; the MuJoCo engine (forward mode) starts every leg in swing."""


def check_start(schedule: Schedule | None, name: str = "") -> None:
    """Raise :class:`StanceAtStartError` naming the legs if ``schedule`` starts with a leg in stance.

    The forward mode (here and in the analytic engine) starts every leg in swing at rest length,
    from an apex; a stance that spans the start apex would need its leg's compression and ground
    contact set up at the start, which this engine does not do.
    """
    legs = legs_in_stance_at_start(schedule)
    if legs:
        which = ("leg " if len(legs) == 1 else "legs ") + ", ".join(legs)
        raise StanceAtStartError(
            f"{name + ': ' if name else ''}{which} in stance at the start (its liftoff comes before its touchdown in the "
            "first stride); the MuJoCo engine starts every leg in swing: start the solution at an apex with every foot "
            "in the air, or simulate it with the analytic engine (prescribed mode)")


class MujocoEngine:
    """The quadruped-load model as a MuJoCo model, in the forward (event-driven) mode.

    Keyword settings (model units):

    foot_mass: mass of each foot; the analytic model is the limit ``foot_mass -> 0``; 1e-4 puts
        the events within 0.06-0.09 % of a stride of the analytic engine at dt 1e-4, about
        linear in the foot mass (``docs/mujoco-model.md``).
    timestep: MuJoCo step; 1.6e-3 (with the contacts' time constant 2e-3, ``contact_steps`` 1.25,
        and 20 PGS sweeps) keeps every committed result within 0.19 % of a stride of the analytic
        engine, the sensitive two-stride gallops within 0.44 % and the authors' Octave run within
        8.1e-4 (``python benchmarks/bench_mujoco.py --convergence``, ``python -m sledmj.validate``).
    sample_interval: spacing of the regular output samples (events, twice, and stride ends are
        always samples).
    block_steps: the most steps of one native rollout call.
    adaptive_blocks: end each block one step after the next predicted event (else every block
        has ``block_steps`` steps): fewer steps computed and thrown away after an event.
    max_stride_time: a stride that has not ended after this long fails.
    Any other keyword is a :class:`PhysicsSettings` field (integrator, solver, contact, resets).
    :meth:`preset` gives the named settings of :data:`PRESETS` (``"fast"``: dt 2e-3, ~15 % less CPU
    a stride than the defaults, within 0.27 % of a stride on the validation cases; not the default, see there).

    :meth:`simulate` keeps the last :data:`MODEL_CACHE_SIZE` compiled models (with their MjData),
    keyed by everything but the runtime parameters (:func:`take_model`): the same trajectory as a
    fresh compile, number for number, without its ~1 ms a stride.

    Only the forward mode exists (:attr:`capabilities`): with a ``schedule``, :meth:`simulate`
    raises :class:`~sledmj.errors.UnsupportedError` (a physics engine cannot put a foot on the
    ground at a prescribed instant wherever it is; use the analytic engine for the prescribed mode).
    """

    name: ClassVar[str] = "mujoco"
    capabilities: ClassVar[Capabilities] = Capabilities(modes=("forward",), derivatives=False, dense_output=False,
                                                        tolerance=False, stance_at_start=False)

    def __init__(self, *, foot_mass: float = 1e-4, timestep: float = 1.6e-3, sample_interval: float = 1e-2,
                 block_steps: int = 100, adaptive_blocks: bool = True, max_stride_time: float = 5.0, **physics):
        self.settings = PhysicsSettings(foot_mass=foot_mass, timestep=timestep, **physics)
        if not sample_interval > 0:
            raise ValueError(f"sample_interval must be positive, got {sample_interval}")
        if block_steps < 1:
            raise ValueError(f"block_steps must be >= 1, got {block_steps}")
        self.sample_interval = float(sample_interval)
        self.block_steps = int(block_steps)
        self.adaptive_blocks = bool(adaptive_blocks)
        self.max_stride_time = float(max_stride_time)

    @classmethod
    def preset(cls, name: str, **overrides) -> "MujocoEngine":
        """The engine with the named settings of :data:`PRESETS` (``overrides`` win)."""
        if name not in PRESETS:
            raise ParameterError(f"unknown MuJoCo preset {name!r} (have: {', '.join(PRESETS)})")
        return cls(**{**PRESETS[name], **overrides})

    def __repr__(self) -> str:
        s = ", ".join(f"{k}={v!r}" for k, v in asdict(self.settings).items())
        return f"MujocoEngine({s}, sample_interval={self.sample_interval!r}, block_steps={self.block_steps}, adaptive_blocks={self.adaptive_blocks})"

    def compile(self, model: Model) -> mujoco.MjModel:
        """The compiled MuJoCo model of ``model`` under this engine's settings, without the geoms
        that only draw (:func:`compile_model`; the renderer builds its own)."""
        return compile_model(model, self.settings, visual=False)

    def simulate(self, model: Model, state0: State, strides: int = 1, schedule: Schedule | None = None) -> Trajectory:
        """Simulate ``strides`` strides from the apex state ``state0`` (forward mode).

        Legs start at rest length with the given angles and rates, all swinging. Returns a
        :class:`Trajectory` with ``engine="mujoco"``, ``mode="forward"``; a stride that cannot be
        completed gives ``success=False`` and a message, with that stride's missing events NaN.

        Every leg starts in swing: for a solution whose schedule has a stance spanning the start
        apex, :func:`check_start` raises :class:`StanceAtStartError` naming the leg. A
        ``schedule`` (the prescribed mode) raises :class:`~sledmj.errors.UnsupportedError`. An
        unphysical model is refused by name (:meth:`Model.validate`, as the analytic engine does).
        """
        require(self, mode="forward" if schedule is None else "prescribed")
        model.validate()
        if strides < 1:
            raise ValueError(f"strides must be >= 1, got {strides}")
        if model.n_strides < strides:
            model.swing_stiffness(strides)  # raises a ParameterError naming the missing stiffness
        key, (m, d, index) = take_model(model, self.settings)
        tr = self._simulate(model, state0, strides, m, d, index)
        give_model(key, (m, d, index))
        return tr

    def prepare(self, model: Model) -> "MujocoRunner":
        """A :class:`MujocoRunner` for ``model``'s layout (see :class:`sledmj.engines.base.Runner`)."""
        return MujocoRunner(self, model)

    def _simulate(self, model: Model, state0: State | np.ndarray, strides: int, m: mujoco.MjModel | None,
                  data: mujoco.MjData | None = None, index: ModelIndex | None = None) -> Trajectory:
        if strides < 1:
            raise ValueError(f"strides must be >= 1, got {strides}")
        if model.n_strides < strides:
            model.swing_stiffness(strides)  # raises a ParameterError naming the missing stiffness
        if not isinstance(state0, State):
            state0 = State(state0)
        run = _Run(model, self.compile(model) if m is None else m, self.settings, strides, self.sample_interval,
                   self.block_steps, self.max_stride_time, self.adaptive_blocks, data=data, index=index)
        return run.execute(state0)


class MujocoRunner:
    """The MuJoCo engine prepared for one model layout: values and a state vector in, a trajectory out.

    The compiled model is kept and reused while the parameters it is built from stay the same
    (a run sets the swing stiffnesses and contact switches it changes at its start, so a reused
    model gives the same trajectory as a fresh one).
    """

    def __init__(self, engine: MujocoEngine, model: Model):
        self.engine, self.model = engine, model
        self._names = list(model.params)
        self._geometry = [n for n in self._names if not n.startswith(_RUNTIME_PARAMETERS)]
        self._key: tuple[float, ...] | None = None
        self._compiled: mujoco.MjModel | None = None
        self._data: mujoco.MjData | None = None  # with the compiled model: its MjData and index, reused
        self._index: ModelIndex | None = None

    def simulate(self, values: Values | None, state0: np.ndarray, strides: int = 1,
                 table: np.ndarray | None = None) -> Trajectory:
        """See :class:`sledmj.engines.base.Runner`; a ``table`` raises :class:`~sledmj.errors.UnsupportedError`."""
        require(self.engine, mode="forward" if table is None else "prescribed")
        v = values_dict(self.model, values)
        model = Model(self.model.params.with_values({k: v[k] for k in self._names}), self.model.options)
        key = tuple(float(v[k]) for k in self._geometry)
        if key != self._key or self._compiled is None:
            self._compiled, self._key = self.engine.compile(model), key
            self._data, self._index = mujoco.MjData(self._compiled), ModelIndex(self._compiled)
        return self.engine._simulate(model, State(np.asarray(state0, dtype=float)), strides, self._compiled,
                                     self._data, self._index)

    def simulate_batch(self, values: "Sequence[Values | None]", states0: "Sequence[np.ndarray]", strides: int = 1,
                       nthread: int = 2) -> list[Trajectory]:
        """:meth:`simulate` of each ``(values[i], states0[i])``, the blocks of all of them in one
        native rollout call over their models and ``nthread`` threads (:func:`simulate_batch`):
        the perturbed strides of a finite-difference Jacobian at once. Trajectories as
        :meth:`simulate` gives them, one by one."""
        import copy

        eng = self.engine
        if strides < 1:
            raise ValueError(f"strides must be >= 1, got {strides}")
        runs, s0s, compiled = [], [], {}
        for vals, s0 in zip(values, states0):
            v = values_dict(self.model, vals)
            model = Model(self.model.params.with_values({k: v[k] for k in self._names}), self.model.options)
            if model.n_strides < strides:
                model.swing_stiffness(strides)  # raises a ParameterError naming the missing stiffness
            key = tuple(float(v[k]) for k in self._geometry)
            m = compiled.get(key)
            m = eng.compile(model) if m is None else copy.deepcopy(m)
            compiled.setdefault(key, m)
            runs.append(_Run(model, m, eng.settings, strides, eng.sample_interval, eng.block_steps,
                             eng.max_stride_time, eng.adaptive_blocks))
            s0s.append(State(np.asarray(s0, dtype=float)))
        return simulate_batch(runs, s0s, nthread=nthread)


def simulate_batch(runs: "list[_Run]", states0: "list[State]", nthread: int = 2) -> list[Trajectory]:
    """Run several simulations in lockstep, each block of all of them in one ``mujoco.rollout``
    call over their models and ``nthread`` threads (the perturbed models of a finite-difference
    Jacobian). Each run takes the first of the block's steps that it would take alone (its own
    block length) and cuts them at its own first event; every block and sub-step starts the
    constraint solver cold (:attr:`_Run.warm0`), so each trajectory equals the run alone, number
    for number."""
    for run, s0 in zip(runs, states0):
        run.begin(s0)
    if not runs:
        return []
    m0 = runs[0].m
    datas = [mujoco.MjData(m0) for _ in range(max(1, nthread))]
    pool = rollout.Rollout(nthread=nthread if nthread > 1 else 0)
    try:
        while True:
            active = [r for r in runs if not r.finished]
            if not active:
                break
            lengths = [r.next_length() for r in active]  # each run takes its own block, as alone
            n = max(lengths)
            init = np.stack([r.cur for r in active])
            warm = np.zeros((len(active), m0.nv))
            out = np.empty((len(active), n, runs[0].nstate))
            sens = np.empty((len(active), n, m0.nsensordata))
            if active[0].authors_swing:
                for r in active:
                    r.feed_forward(r.cur, n)
                ctrl = np.stack([r.ctrl[0, :n] for r in active])
                pool.rollout([r.m for r in active], datas, init, ctrl, control_spec=_XFRC, nstep=n,
                             initial_warmstart=warm, state=out, sensordata=sens, skip_checks=True)
            else:
                pool.rollout([r.m for r in active], datas, init, nstep=n, initial_warmstart=warm, state=out,
                             sensordata=sens, skip_checks=True)
            for i, r in enumerate(active):
                r.advance(out[i, :lengths[i]])
    finally:
        pool.close()
    return [r.trajectory() for r in runs]
