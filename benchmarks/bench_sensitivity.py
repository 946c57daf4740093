"""Time of a plain prescribed stride and of the same stride with its full Jacobian.

Both are measured in the same run, on the authors' 11 anchor solutions (``../shared/reference``),
per stride (a two-stride file counts as two), median over solutions and repeats, in CPU time of
this process (``time.process_time``: the machine may be shared).

    python benchmarks/bench_sensitivity.py [--repeats 20]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from sledmj.engines.analytic import AnalyticEngine
from sledmj.engines.analytic.dynamics import pack_constants
from sledmj.engines.analytic.sensitivity import stride_jacobians

#: CPU time of this process: on a shared machine, less disturbed by other processes than wall time
_clock = time.process_time

ANCHORS = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "anchor-solutions"


def _read(path):
    try:
        from sledmj.io.anchor import read_anchor
    except ImportError:
        from sledmj.anchor import read_anchor
    return read_anchor(path).solution


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    files = sorted(ANCHORS.glob("*.mat"))
    if not files:
        raise SystemExit(f"no anchor solutions in {ANCHORS}")
    engine = AnalyticEngine(dense=False)
    plain, full = [], []
    for f in files:
        sol = _read(f)
        n = sol.n_strides
        c = pack_constants(sol.model)
        ksw = sol.model.swing_stiffness(n)
        table = sol.schedule.as_array()[:n]
        y0 = np.array(sol.state0.vector)
        engine.run(c, ksw, y0, n, table)  # compile / warm
        stride_jacobians(sol.model, sol.state0, n, sol.schedule)
        for _ in range(args.repeats):
            t0 = _clock()
            engine.run(c, ksw, y0, n, table)
            plain.append((_clock() - t0) / n)
            t0 = _clock()
            stride_jacobians(sol.model, sol.state0, n, sol.schedule)
            full.append((_clock() - t0) / n)
    p, j = np.median(plain) * 1e3, np.median(full) * 1e3
    print(f"plain prescribed stride (AnalyticEngine.run, dense=False): {p:.3f} ms")
    print(f"stride with its full Jacobian (stride_jacobians):          {j:.3f} ms")
    print(f"ratio: {j / p:.1f}x  ({len(files)} solutions x {args.repeats} repeats, per stride, median)")


if __name__ == "__main__":
    main()
