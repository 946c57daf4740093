"""Two-parameter maps: a gallop's branch in one parameter, and from its points branches in another.

:func:`run_map` continues a gallop in the *outer* parameter (both senses), then from every
``every``-th point of that branch continues in the *inner* parameter (both senses), with the
outer parameter held at that point's value. The points of all these pinned branches trace the
region of the plane where the gallop exists as a periodic orbit reachable from the start (with
the stride time pinned, ``docs/continuation.md`` section 3), each with its spectral radius. Every
branch is an ordinary resumable branch folder under ``out`` (``outer/up``, ``inner_003/down``, ...),
so a stopped map resumes where it stopped.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from sledmj.continuation.arclength import Settings
from sledmj.continuation.branch import run_branch
from sledmj.continuation.gallop import continuation_parameter
from sledmj.io.solution import load_solution


def _both(solution, param, lam_range, out: Path, settings, pin, log) -> list[dict[str, Any]]:
    return [run_branch(solution, param, lam_range, out / name, settings=settings, pin=pin, direction=sense, log=log)
            for name, sense in (("up", 1.0), ("down", -1.0))]


def run_map(solution, outer: str, outer_range: tuple[float, float], inner: str, inner_range: tuple[float, float],
            out: str | Path, *, every: int = 4, settings: Settings = Settings(), pin: str = "t_stride",
            log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """The map of ``solution``'s gallop in the plane (``inner``, ``outer``); returns its document."""
    out = Path(out)
    outer_branches = _both(solution, outer, outer_range, out / "outer", settings, pin, log)
    points: list[dict[str, Any]] = []
    inner_branches = []
    k = 0
    for b, name in zip(outer_branches, ("up", "down")):
        folder = out / "outer" / name
        for j, p in enumerate(b["points"]):
            if j % every or p["spectral_radius"] is None:
                continue
            base = load_solution(folder / p["solution"])
            try:
                docs = _both(base, inner, inner_range, out / f"inner_{k:03d}", settings, pin, log)
            except ValueError as exc:  # the base point's inner value lies outside the inner range
                log(f"inner branch {k}: {exc}")
                continue
            inner_branches.append({"outer_value": p["value"], "branches": [d["reason"] for d in docs]})
            for d in docs:
                for q in d["points"]:
                    points.append({outer: p["value"], inner: q["value"], "spectral_radius": q["spectral_radius"],
                                   "stable": q["stable"], "gait": q["gait"]})
            k += 1
    for b, name in zip(outer_branches, ("up", "down")):
        for q in b["points"]:
            model = load_solution(out / "outer" / name / q["solution"]).model
            points.append({outer: q["value"], inner: continuation_parameter(inner, model).lam0,
                           "spectral_radius": q["spectral_radius"], "stable": q["stable"], "gait": q["gait"]})
    start = {outer: continuation_parameter(outer, solution.model).lam0,
             inner: continuation_parameter(inner, solution.model).lam0}
    return {"source": solution.name, "outer": outer, "inner": inner, "gait": outer_branches[0]["gait"], "start": start,
            "points": points, "outer_reasons": [b["reason"] for b in outer_branches],
            "inner_branches": inner_branches}
