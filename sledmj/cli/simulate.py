"""Re-simulate a solution: ``python -m sledmj.simulate``.

::

    python -m sledmj.simulate (--anchor-solution FILE.mat | --solution FILE.json)
        [--mode prescribed|forward] [--engine analytic|mujoco] [--strides N]
        --out FILE.npz [--repeat N] [--json] [--plot DIR]

The ``.npz`` holds ``t`` (N), ``state`` (N x 16; ``x`` and ``x_load`` measured from each
stride's starting ``x``, as in the authors' runs), ``state_names``, ``tug_force`` (N),
``leg_force`` (N x 4, legs ``BL, FL, BR, FR``), ``grf`` (N x 4 x 2, ground reaction on the body),
``stride`` (N, from 0), ``events`` (strides x 9, ``BL_TD ... FR_LO, t_stride``, each from its own
stride's start), ``event_names`` and ``residuals`` (strides x 27). With ``--repeat N --json`` it
also prints ``{"seconds_per_stride": median, "rhs_evaluations_per_stride": n}``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from sledmj.atomic import atomic_write
from sledmj.engines import get_engine
from sledmj.errors import SledmjError
from sledmj.model import Trajectory
from sledmj.io.solution import Solution


def load_any(anchor: str | None, solution: str | None) -> Solution:
    """The solution in an authors' ``.mat`` file or a sledmj JSON file."""
    if anchor is not None:
        from sledmj.io.anchor import load_anchor

        return load_anchor(anchor)
    from sledmj.io.solution import load_solution

    return load_solution(solution)  # type: ignore[arg-type]


def run(solution: Solution, *, engine: str = "analytic", mode: str = "prescribed", strides: int | None = None) -> Trajectory:
    """Simulate ``solution`` on ``engine`` in ``mode`` (prescribed needs the solution's schedule)."""
    n = strides or solution.n_strides
    eng = get_engine(engine)
    if mode == "prescribed":
        if solution.schedule is None:
            raise SledmjError(f"solution {solution.name!r} has no schedule: use --mode forward")
        return eng.simulate(solution.model, solution.state0, n, solution.schedule)
    if mode == "forward":
        if engine == "mujoco":  # every MuJoCo leg starts in swing: refuse a stance spanning the start, by name
            from sledmj.engines.mujoco import check_start

            check_start(solution.schedule, solution.name)
        return eng.simulate(solution.model, solution.state0, n)
    raise SledmjError(f"unknown mode {mode!r}: choose 'prescribed' or 'forward'")


def save_npz(traj: Trajectory, path: str | Path) -> Path:
    """Write the output contract above, atomically."""
    arrays = traj.to_npz_dict()

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)

    return atomic_write(path, write)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sledmj.simulate", description="Re-simulate a solution.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--anchor-solution", metavar="FILE.mat", help="one of the authors' solution files")
    src.add_argument("--solution", metavar="FILE.json", help="a sledmj solution (e.g. fitting/results/<case>.json)")
    p.add_argument("--mode", choices=("prescribed", "forward"), default=None,
                   help="prescribed event times (default when the solution has a schedule) or event-driven")
    p.add_argument("--engine", choices=("analytic", "mujoco"), default="analytic")
    p.add_argument("--strides", type=int, default=None, help="number of strides (default: the solution's)")
    p.add_argument("--out", required=True, metavar="FILE.npz")
    p.add_argument("--repeat", type=int, default=0, metavar="N", help="time N repetitions")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--plot", metavar="DIR", default=None,
                   help="also write the stride figure (body, forces, tension, swing rates, stick figures) to DIR")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        sol = load_any(args.anchor_solution, args.solution)
        mode = args.mode or ("prescribed" if sol.schedule is not None else "forward")
        traj = run(sol, engine=args.engine, mode=mode, strides=args.strides)
        if not traj.success:
            print(f"simulate: {sol.name}: {traj.message}", file=sys.stderr)
        save_npz(traj, args.out)
        if args.plot:
            from sledmj.figures.stride import stride_figure
            from sledmj.figures.style import save

            target = None
            if args.anchor_solution:
                from sledmj.io.anchor import read_anchor
                from sledmj.fit.scores import Target

                target = Target.from_anchor(read_anchor(args.anchor_solution))
            save(stride_figure(sol.model, traj, target, title=f"{sol.name}: {mode} on {args.engine}"), args.plot,
                 f"stride_{sol.name}")
        summary = {
            "solution": sol.name, "engine": args.engine, "mode": mode, "strides": traj.n_strides,
            "success": traj.success, "residual_norm": traj.residual_norm(), "out": str(args.out),
        }
        if args.repeat > 0:
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                run(sol, engine=args.engine, mode=mode, strides=args.strides)
                times.append(time.perf_counter() - t0)
            summary["seconds_per_stride"] = float(np.median(times)) / traj.n_strides
            summary["rhs_evaluations_per_stride"] = int(traj.rhs_evaluations / traj.n_strides)
    except (SledmjError, OSError) as exc:
        print(f"simulate: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{sol.name}: {traj.n_strides} stride(s), {mode} on {args.engine}, |R| = {summary['residual_norm']:.3e} -> {args.out}")
    return 0 if traj.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
