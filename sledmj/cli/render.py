"""Offscreen renders of a solution's MuJoCo forward run: ``python -m sledmj.render``.

::

    python -m sledmj.render (--anchor-solution FILE.mat | --solution FILE.json) [--strides N]
        [--frames K | --video] --out PATH [--width W --height H] [--fps F] [--json]

``--json`` prints ``{"solution", "out", "frames", "video", "gl_backend", "success", "message"}``.
Exit status 1 when the simulation failed (what was simulated is still drawn), 2 when no
offscreen OpenGL works here (one ``error: ...`` line says what to install).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from sledmj.cli import common


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.render", "Offscreen renders of the MuJoCo model.")
    common.add_solution_source(p)
    p.add_argument("--strides", type=common.positive_int, default=None, help="strides to simulate (default: the solution's)")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--frames", type=common.positive_int, default=6, help="frames in the PNG strip (default 6)")
    what.add_argument("--video", action="store_true", help="write an MP4 (or GIF) of the strides instead")
    p.add_argument("--out", required=True, type=Path, help="output PNG (strip) or MP4/GIF (video)")
    p.add_argument("--width", type=common.positive_int, default=640)
    p.add_argument("--height", type=common.positive_int, default=360)
    p.add_argument("--fps", type=common.positive_int, default=30, help="video frame rate (one frame per 0.02 model time units)")
    common.add_json(p, "the file written and the frames")
    p.set_defaults(runner=run)
    return p


def run(args: argparse.Namespace) -> int:
    from sledmj.render import render, select_gl_backend
    from sledmj.render.output import check_output

    common.refuse_overwrite(args.out, [("the solution", args.solution), ("the solution", args.anchor_solution)])
    check_output(args.out, video=args.video)  # before the solution is simulated
    backend = select_gl_backend()  # before MuJoCo is imported: it reads MUJOCO_GL once
    sol = common.load_solution_source(args)
    done = render(sol, args.out, strides=args.strides, frames=args.frames, video=args.video,
                  width=args.width, height=args.height, fps=args.fps)
    if args.json:
        common.print_json({"solution": sol.name, "out": str(done.path), "frames": done.frames, "video": args.video,
                           "gl_backend": backend, "success": done.success, "message": done.message})
    else:
        print(f"wrote {done.path}")
    if not done.success:
        raise common.Failed(f"{sol.name}: the simulation failed ({done.message}); {done.path} shows what was simulated")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
