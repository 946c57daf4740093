"""Forward-difference Jacobians whose perturbed simulations run as one batch.

An engine whose runner has ``simulate_batch(values, states0, strides, nthread=...)`` (the MuJoCo
engine: the blocks of every perturbed model in one native ``mujoco.rollout`` call over several
threads, :func:`sledmj.engines.mujoco.engine.simulate_batch`) simulates all the columns of a
finite-difference Jacobian at once. :func:`batched_fd_jacobian` does that, then evaluates each
column through the problem's own residual function with its runner answering from the batch
(:class:`Prefetched`), so the post-processing (events, tension, consistency, failures) is the
problem's, unchanged, and the columns equal those of the one-by-one differences
(``tests/test_mujoco_fd_jacobian.py``). The steps are those of :func:`sledmj.solvers.steps.fd_jacobian`
(relative ``step``, backwards at an upper bound).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

#: Threads of a batch call (the shared machine has two cores).
BATCH_THREADS = 2


def _key(values: Any, y0: np.ndarray, strides: int) -> tuple:
    items = tuple(sorted((k, float(v)) for k, v in dict(values or {}).items()))
    return items, np.asarray(y0, dtype=float).tobytes(), int(strides)


class Prefetched:
    """A runner that answers :meth:`simulate` from trajectories computed beforehand (by their
    values, start state and stride count), and passes anything else to the runner it wraps."""

    def __init__(self, runner: Any, done: dict[tuple, Any]):
        self._runner, self._done = runner, done
        #: how many calls were answered from the batch, and how many by the runner itself
        self.hits = self.misses = 0

    def simulate(self, values, state0, strides: int = 1, table=None):
        tr = self._done.pop(_key(values, state0, strides), None) if table is None else None
        if tr is None:
            self.misses += 1
            return self._runner.simulate(values, state0, strides, table)
        self.hits += 1
        return tr

    def __getattr__(self, name: str):
        return getattr(self._runner, name)


def fd_points(x: np.ndarray, upper: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """``(h, X)``: the steps and the perturbed points (one row per column) of forward differences
    at ``x`` (relative step, backwards where a forward step would cross ``upper``), as
    :func:`sledmj.solvers.steps.fd_jacobian` takes them."""
    h = step * np.maximum(1.0, np.abs(x))
    h = np.where(x + h > upper, -h, h)
    X = np.repeat(x[None, :], x.size, axis=0)
    X[np.arange(x.size), np.arange(x.size)] += h
    return h, X


def batched_fd_jacobian(problem: Any, f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, r0: np.ndarray | None,
                        step: float, nthread: int = BATCH_THREADS) -> tuple[np.ndarray, np.ndarray] | None:
    """``(r0, J)``: forward differences of ``f`` (the problem's residuals or consistency) at
    ``x``, the perturbed simulations in one batch call of the problem's runner; None where the
    runner has no ``simulate_batch``, the problem is not in the forward mode, or the batch
    raises (an unphysical perturbed model: the caller then differences one by one, which
    handles it per point)."""
    runner = problem.runner
    batch = getattr(runner, "simulate_batch", None)
    if batch is None or problem.mode != "forward" or x.size == 0:
        return None
    h, X = fd_points(x, problem.upper, step)
    points = list(X) if r0 is not None else [x, *X]
    arrays = [problem._arrays(p) for p in points]
    if any(table is not None for _, _, table in arrays):
        return None
    n = problem.n_strides
    try:
        trajs = batch([v for v, _, _ in arrays], [y0 for _, y0, _ in arrays], n, nthread=nthread)
    except (ValueError, ZeroDivisionError, FloatingPointError):
        return None
    done = {_key(v, y0, n): tr for (v, y0, _), tr in zip(arrays, trajs)}
    problem.runner = pre = Prefetched(runner, done)
    try:
        r0 = f(x) if r0 is None else r0
        J = np.empty((r0.size, x.size))
        for j in range(x.size):
            J[:, j] = (np.asarray(f(X[j]), dtype=float) - r0) / h[j]
    finally:
        problem.runner = runner
    problem.batched_simulations = getattr(problem, "batched_simulations", 0) + pre.hits
    return r0, J
