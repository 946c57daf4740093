"""Re-simulate a solution: ``python -m sledmj.simulate``.

::

    python -m sledmj.simulate (--anchor-solution FILE.mat | --solution FILE.json)
        [--mode prescribed|forward] [--engine analytic|mujoco] [--strides N]
        --out FILE.npz [--repeat N] [--json] [--plot DIR]

The ``.npz`` holds ``t`` (N), ``state`` (N x 16; ``x`` and ``x_load`` measured from each
stride's starting ``x``, as in the authors' runs), ``state_names``, ``tug_force`` (N),
``leg_force`` (N x 4, legs ``BL, FL, BR, FR``), ``grf`` (N x 4 x 2, ground reaction on the body),
``stride`` (N, from 0), ``events`` (strides x 9, ``BL_TD ... FR_LO, t_stride``, each from its own
stride's start), ``event_names`` and ``residuals`` (strides x 27). ``--json`` prints
``{"solution", "engine", "mode", "strides", "success", "residual_norm", "out"}``, with
``--repeat N`` also ``"seconds_per_stride"`` (median) and ``"rhs_evaluations_per_stride"``.
Exit status 1 when the simulation failed (the trajectory up to the failure is still written).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence

import numpy as np

from sledmj.cli import common
from sledmj.io.run import default_mode, run_solution, save_npz


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.simulate", "Re-simulate a solution.")
    common.add_solution_source(p)
    p.add_argument("--mode", choices=("prescribed", "forward"), default=None,
                   help="prescribed event times (default when the solution has a schedule) or event-driven")
    p.add_argument("--engine", choices=("analytic", "mujoco"), default="analytic")
    p.add_argument("--strides", type=int, default=None, help="number of strides (default: the solution's)")
    p.add_argument("--out", required=True, metavar="FILE.npz")
    p.add_argument("--repeat", type=int, default=0, metavar="N", help="time N repetitions")
    common.add_json(p, "a summary")
    p.add_argument("--plot", metavar="DIR", default=None,
                   help="also write the stride figure (body, forces, tension, swing rates, stick figures) to DIR")
    p.set_defaults(runner=run)
    return p


def _plot(sol, traj, mode: str, engine: str, anchor: str | None, out_dir: str) -> None:
    from sledmj.figures.stride import stride_figure
    from sledmj.figures.style import save

    target = None
    if anchor:
        from sledmj.fit.scores import Target
        from sledmj.io.anchor import read_anchor

        target = Target.from_anchor(read_anchor(anchor))
    save(stride_figure(sol.model, traj, target, title=f"{sol.name}: {mode} on {engine}"), out_dir, f"stride_{sol.name}")


def run(args: argparse.Namespace) -> int:
    sol = common.load_solution_source(args)
    mode = args.mode or default_mode(sol)
    traj = run_solution(sol, engine=args.engine, mode=mode, strides=args.strides)
    save_npz(traj, args.out)
    if args.plot:
        _plot(sol, traj, mode, args.engine, args.anchor_solution, args.plot)
    summary = {"solution": sol.name, "engine": args.engine, "mode": mode, "strides": traj.n_strides,
               "success": traj.success, "residual_norm": traj.residual_norm(), "out": str(args.out)}
    if args.repeat > 0:
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            run_solution(sol, engine=args.engine, mode=mode, strides=args.strides)
            times.append(time.perf_counter() - t0)
        summary["seconds_per_stride"] = float(np.median(times)) / traj.n_strides
        summary["rhs_evaluations_per_stride"] = int(traj.rhs_evaluations / traj.n_strides)
    if args.json:
        common.print_json(summary)
    else:
        print(f"{sol.name}: {traj.n_strides} stride(s), {mode} on {args.engine}, |R| = {summary['residual_norm']:.3e} -> {args.out}")
    if not traj.success:
        raise common.Failed(f"{sol.name}: the simulation failed: {traj.message}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
