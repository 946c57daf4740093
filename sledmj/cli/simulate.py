"""Re-simulate a solution: ``python -m sledmj.simulate``.

::

    python -m sledmj.simulate (--anchor-solution FILE.mat | --solution FILE.json)
        [--mode prescribed|forward] [--engine analytic|mujoco] [--strides N]
        [--rtol R --atol A] [--jacobian J.npz] --out FILE.npz [--repeat N] [--json] [--plot DIR]

``--rtol``/``--atol`` set the analytic engine's tolerances (default 1e-10), so that anyone can make
their own finite-difference check. ``--jacobian J.npz`` (analytic engine) writes the exact
derivatives of the run (``docs/derivatives.md``): ``dy_end_dy0`` (16 x 16), ``dy_end_dp`` (16 x P)
with ``param_names``, ``dres_dy0``/``dres_dp`` for the 27 residuals of every stride, in
prescribed mode ``dy_end_dtau`` and ``dres_dtau`` (columns ``event_names``: the 9 schedule entries
of every stride), in forward mode ``events`` with ``devents_dy0`` and ``devents_dp``; rows follow
``state_names``; ``status``/``message`` say where the run is not differentiable.

The ``.npz`` holds ``t`` (N), ``state`` (N x 16; ``x`` and ``x_load`` measured from each
stride's starting ``x``, as in the authors' runs), ``state_names``, ``tug_force`` (N),
``leg_force`` (N x 4, legs ``BL, FL, BR, FR``), ``grf`` (N x 4 x 2, ground reaction on the body),
``stride`` (N, from 0), ``events`` (strides x 9, ``BL_TD ... FR_LO, t_stride``, each from its own
stride's start), ``event_names`` and ``residuals`` (strides x 27). ``--json`` prints
``{"solution", "engine", "mode", "strides", "success", "event_consistency_norm",
"periodicity_norm", "residual_norm", "residuals", "out"}``, with ``--repeat N`` also
``"seconds_per_stride"`` (median) and ``"rhs_evaluations_per_stride"``. The residuals
(docs/model.md section 6) are reported in two named parts: ``event_consistency_norm``, the norm
of every stride's 9 event residuals (each foot on the ground at its prescribed touchdown and
liftoff, ``dz = 0`` at the final apex), an error of the solution; and ``periodicity_norm``, the
norm of every stride's start-minus-end residuals (tension, load, tugline distance, torso and leg
states), which is zero for a periodic stride but, for a transition, measures the change of gait
from one stride to the next, not an error. ``residual_norm`` is the norm of all of them
(``"residuals"`` says so in words). Exit status 1 when the simulation failed (the trajectory up
to the failure is still written).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from sledmj.cli import common
from sledmj.io.run import default_mode, run_solution, save_npz
from sledmj.model.layout import ACTIVE_RESIDUALS, EVENT_CONSISTENCY, N_RESIDUALS


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.simulate", "Re-simulate a solution.")
    common.add_solution_source(p)
    p.add_argument("--mode", choices=("prescribed", "forward"), default=None,
                   help="prescribed event times (default when the solution has a schedule) or event-driven")
    p.add_argument("--engine", choices=("analytic", "mujoco"), default="analytic")
    p.add_argument("--strides", type=common.positive_int, default=None, help="number of strides (default: the solution's)")
    p.add_argument("--out", required=True, metavar="FILE.npz")
    p.add_argument("--repeat", type=common.non_negative_int, default=0, metavar="N", help="time N repetitions")
    p.add_argument("--rtol", type=float, default=None, help="analytic engine: relative tolerance (default 1e-10)")
    p.add_argument("--atol", type=float, default=None, help="analytic engine: absolute tolerance (default 1e-10)")
    p.add_argument("--jacobian", metavar="J.npz", default=None,
                   help="also write the exact derivatives of the run (analytic engine)")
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


def residual_summary(traj, *, transition: bool) -> dict[str, Any]:
    """The residuals of a trajectory in two named parts (module docstring) and their meaning."""
    r = np.asarray(traj.residuals, dtype=float).reshape(-1, N_RESIDUALS)
    periodic = [k for k in ACTIVE_RESIDUALS if k not in EVENT_CONSISTENCY]
    meaning = ("event_consistency_norm: feet on the ground at their prescribed events and dz = 0 at each apex "
               "(an error of the solution); periodicity_norm: each stride's start minus end ")
    meaning += ("(for a transition the change of gait between strides, not an error)" if transition
                else "(zero for a periodic stride)")
    return {"event_consistency_norm": float(np.linalg.norm(r[:, EVENT_CONSISTENCY])),
            "periodicity_norm": float(np.linalg.norm(r[:, periodic])),
            "residual_norm": traj.residual_norm(),
            "residuals": meaning + "; residual_norm: all 27 residuals of every stride together"}


def _is_transition(sol) -> bool:
    kind = sol.meta.get("kind")
    return kind == "transition" if kind in ("gait", "transition") else sol.n_strides > 1


def _tolerances(args: argparse.Namespace) -> dict[str, float]:
    tol = {k: v for k, v in (("rtol", args.rtol), ("atol", args.atol)) if v is not None}
    for k, v in tol.items():
        if not (np.isfinite(v) and 0 < v < 1):
            raise common.UsageError(f"--{k} must be in (0, 1), got {v}")
    if tol and args.engine != "analytic":
        raise common.UsageError(f"--rtol/--atol set the analytic engine's tolerances; the {args.engine} engine has none")
    return tol


def _write_jacobian(sol, args: argparse.Namespace, mode: str, tol: dict[str, float]) -> dict[str, Any]:
    from sledmj.engines import get_engine, require
    from sledmj.io.run import save_arrays, solution_jacobians

    require(get_engine(args.engine), derivatives=True)
    jac = solution_jacobians(sol, mode=mode, strides=args.strides, rtol=tol.get("rtol", 1e-10),
                             atol=tol.get("atol", 1e-10))
    try:
        save_arrays(jac.to_npz_dict(), args.jacobian)
    except OSError as exc:
        raise common.cannot_write(args.jacobian, exc) from None
    return {"jacobian": str(args.jacobian), "jacobian_status": int(jac.status), "jacobian_message": jac.message}


def run(args: argparse.Namespace) -> int:
    inputs = [("the solution", args.solution), ("the solution", args.anchor_solution)]
    common.refuse_overwrite(args.out, inputs)
    if args.jacobian:
        common.refuse_overwrite(args.jacobian, inputs + [("the --out file", args.out)], flag="--jacobian")
    tol = _tolerances(args)
    sol = common.load_solution_source(args)
    mode = args.mode or default_mode(sol)
    traj = run_solution(sol, engine=args.engine, mode=mode, strides=args.strides, settings=tol)
    try:
        save_npz(traj, args.out)
    except OSError as exc:
        raise common.cannot_write(args.out, exc) from None
    if args.plot:
        _plot(sol, traj, mode, args.engine, args.anchor_solution, args.plot)
    summary = {"solution": sol.name, "engine": args.engine, "mode": mode, "strides": traj.n_strides,
               "success": traj.success, **residual_summary(traj, transition=_is_transition(sol)), "out": str(args.out)}
    if args.jacobian:
        summary.update(_write_jacobian(sol, args, mode, tol))
    if args.repeat > 0:
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            run_solution(sol, engine=args.engine, mode=mode, strides=args.strides, settings=tol)
            times.append(time.perf_counter() - t0)
        summary["seconds_per_stride"] = float(np.median(times)) / traj.n_strides
        summary["rhs_evaluations_per_stride"] = int(traj.rhs_evaluations / traj.n_strides)
    if args.json:
        common.print_json(summary)
    else:
        kind = "change of gait" if _is_transition(sol) else "periodicity"
        print(f"{sol.name}: {traj.n_strides} stride(s), {mode} on {args.engine}, event consistency "
              f"{summary['event_consistency_norm']:.3e}, {kind} {summary['periodicity_norm']:.3e} -> {args.out}")
    if not traj.success:
        raise common.Failed(f"{sol.name}: the simulation failed: {traj.message}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
