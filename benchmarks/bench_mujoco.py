"""Milliseconds per stride of the MuJoCo engine, and what each setting buys (cost and accuracy).

    python benchmarks/bench_mujoco.py [--repeat 7] [--case individual_2_RotL] [--quick]

For each configuration: time of one forward stride (the whole ``simulate`` call: model build,
native rollouts, event location, output), as wall-clock and as CPU time of this process (the
better measure on a shared machine: it does not count time the process waits for a core), each
the minimum over repeats taken round-robin over the configurations; the physics share (the same
number of steps as bare rollouts, CPU time); steps per stride; and the largest touchdown /
liftoff error and stride-time error against the analytic engine (consistent swing).
"""

from __future__ import annotations

import argparse
import platform
import time

import mujoco
import numpy as np
from mujoco import rollout

from sledmj.engines.analytic import AnalyticEngine
from sledmj.engines.mujoco import MujocoEngine
from sledmj.validation import compare, pinned_gallop

DEFAULT = {}
VARIANTS: list[tuple[str, dict]] = [
    ("default (Euler, dt 5e-4, Newton, elliptic)", DEFAULT),
    ("timestep 1e-3", {"timestep": 1e-3}),
    ("timestep 2.5e-4", {"timestep": 2.5e-4}),
    ("timestep 1e-4", {"timestep": 1e-4}),
    ("integrator implicitfast", {"integrator": "implicitfast"}),
    ("integrator rk4", {"integrator": "rk4"}),
    ("solver PGS", {"solver": "pgs"}),
    ("solver CG", {"solver": "cg"}),
    ("cone pyramidal", {"cone": "pyramidal"}),
    ("Newton ls_iterations 8", {"ls_iterations": 8}),
    ("no foot resets at events", {"reset_feet": False}),
    ("block 10 steps", {"block_steps": 10}),
    ("block 160 steps", {"block_steps": 160}),
    ("samples every 2e-3", {"sample_interval": 2e-3}),
    ("foot mass 1e-3", {"foot_mass": 1e-3}),
]
QUICK = {"default (Euler, dt 5e-4, Newton, elliptic)", "timestep 2.5e-4", "solver PGS", "block 10 steps"}


def time_once(engine: MujocoEngine, model, state0):
    w0, c0 = time.perf_counter(), time.process_time()
    tr = engine.simulate(model, state0, 1)
    return time.perf_counter() - w0, time.process_time() - c0, tr


def time_physics(engine: MujocoEngine, model, state0, steps: int, repeat: int) -> float:
    """Bare native stepping of ``steps`` steps (rollout in blocks as the engine does, no events)."""
    m = engine.compile(model)
    d = mujoco.MjData(m)
    from sledmj.engines.mujoco import ModelIndex

    idx = ModelIndex(m)
    d.qpos[:], d.qvel[:] = idx.from_state(state0)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, s0, spec)
    block = engine.block_steps
    out = np.empty((1, block, s0.size))
    sens = np.empty((1, block, 0))
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        cur = s0
        for _ in range(steps // block):
            rollout.rollout([m], [d], cur[None], nstep=block, state=out, sensordata=sens, skip_checks=True)
            cur = out[0, -1]
        best = min(best, time.process_time() - t0)
    return best


def python_loop_us_per_step(engine: MujocoEngine, model, state0, steps: int = 2000) -> float:
    """One mj_step per Python call with a state read each step: what a Python step loop costs."""
    m = engine.compile(model)
    d = mujoco.MjData(m)
    from sledmj.engines.mujoco import ModelIndex

    idx = ModelIndex(m)
    d.qpos[:], d.qvel[:] = idx.from_state(state0)
    t0 = time.process_time()
    for _ in range(steps):
        mujoco.mj_step(m, d)
        _ = d.qpos.copy()
    return (time.process_time() - t0) / steps * 1e6


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--case", default="individual_2_RotL")
    p.add_argument("--quick", action="store_true", help="only a few configurations")
    args = p.parse_args(argv)

    case = pinned_gallop(args.case)
    model, state0 = case.model_for(1), case.state0
    ref = AnalyticEngine().simulate(model, state0, 1)
    print(f"case {case.name}: analytic stride time {ref.events[0, 8]:.4f}; mujoco {mujoco.__version__}, "
          f"{platform.processor() or platform.machine()}, min of {args.repeat}")
    head = (f"{'configuration':44s} {'wall ms':>8s} {'CPU ms':>7s} {'physics':>8s} {'steps':>6s} {'us/step':>7s}"
            f" {'events':>9s} {'T err':>9s}")
    print(head)
    print("-" * len(head))
    configs = []
    for label, kw in VARIANTS:
        if args.quick and label not in QUICK:
            continue
        try:
            engine = MujocoEngine(**kw)
        except ValueError as exc:
            print(f"{label:44s} refused: {exc}")
            continue
        engine.simulate(model, state0, 1)  # warm up
        configs.append([label, engine, np.inf, np.inf, None])
    for _ in range(args.repeat):  # round-robin, so that load spikes hit every configuration alike
        for c in configs:
            wall, cpu, tr = time_once(c[1], model, state0)
            c[2], c[3], c[4] = min(c[2], wall), min(c[3], cpu), tr
    for label, engine, wall, cpu, tr in configs:
        steps = tr.rhs_evaluations
        phys = time_physics(engine, model, state0, steps, max(3, args.repeat // 2))
        if tr.success:
            c = compare(ref, tr, model)
            acc = f"{c.event_error_max:9.1e} {c.duration_error_max:9.1e}"
        else:
            acc = f"  FAILED: {tr.message[:60]}"
        print(f"{label:44s} {wall * 1e3:8.1f} {cpu * 1e3:7.1f} {phys * 1e3:8.1f} {steps:6d} {phys / steps * 1e6:7.2f} {acc}")
    e = MujocoEngine()
    print(f"\na Python mj_step loop (one call and one state read per step) costs "
          f"{python_loop_us_per_step(e, model, state0):.2f} us/step at the defaults")
    print("times: min over repeats; physics: CPU ms of the bare steps; events: largest touchdown/liftoff error,"
          " T err: stride-time error, both in fractions of the stride")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
