"""Where a window's fit starts: the committed gait or transition fit that matches its gaits.

The committed results (``fitting/results/<case>.json``) are fits of mean templates. For a
two-stride window with gaits ``A, B`` of a recording:

1. a committed transition case ``A->B`` of the same recording (its ``templates`` file names the
   recording's CSV file): its two-stride solution, as it is;
2. else the committed gait case of ``A`` (a steady single stride), doubled: stride 1 repeats
   stride 0 (schedule row, and ``k_swing_<leg>_1 = k_swing_<leg>_0``), and ``k_pre`` untied, so
   the sequence is consistent at the start and the fit moves the second stride to ``B``;
3. else the gait case of ``B`` doubled, else any gait case of the recording, doubled.

A window of ``n > 2`` strides starts from the same two-stride start with its last stride
repeated (:func:`extend`). Every model parameter keeps the start's bounds, widened to hold its
value; all vary except ``l_b``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from sledmj.io.solution import Solution, load_solution
from sledmj.model import LEGS, Model, Parameters, Schedule, default_parameters
from sledmj.model.parameters import k_pre_name, k_swing_name


@dataclass(frozen=True)
class StartCatalog:
    """The committed cases of one recording: ``{gait: path}`` and ``{"A->B": path}``."""

    gaits: dict[str, Path]
    transitions: dict[str, Path]

    def choose(self, gaits: tuple[str, ...]) -> tuple[str, Path]:
        """``(how, path)`` of the start of a window with recorded ``gaits`` (module docstring)."""
        if len(gaits) >= 2 and gaits[0] != gaits[1]:
            name = f"{gaits[0]}->{gaits[1]}"
            if name in self.transitions:
                return f"transition {name}", self.transitions[name]
        for g in (gaits[0], gaits[-1]):
            if g in self.gaits:
                return f"gait {g} doubled", self.gaits[g]
        if self.gaits:
            g, p = next(iter(sorted(self.gaits.items())))
            return f"gait {g} doubled (no fit of {'/'.join(sorted(set(gaits)))})", p
        raise LookupError(f"no committed gait or transition fit to start a window with gaits {gaits}")


def catalog(recording_file: str, results_dir: str | Path, cases_dir: str | Path | None = None) -> StartCatalog:
    """The committed analytic results of the cases whose templates come from ``recording_file``."""
    from sledmj.data.templates import load_templates
    from sledmj.fit.cases import list_cases, load_case

    gaits: dict[str, Path] = {}
    transitions: dict[str, Path] = {}
    files: dict[Path, str] = {}
    for name in list_cases(cases_dir):
        case = load_case(name, cases_dir)
        if case.engine != "analytic" or case.mode != "prescribed" or case.occurrence is not None:
            continue
        path = Path(results_dir) / f"{case.name}.json"
        if not path.is_file():
            continue
        if case.templates not in files:
            try:
                files[case.templates] = load_templates(case.templates).file
            except Exception:  # an unreadable templates file: that case cannot be matched
                files[case.templates] = ""
        if files[case.templates] != recording_file:
            continue
        if case.kind == "gait":
            gaits.setdefault(case.gait, path)
        else:
            transitions.setdefault(case.transition, path)
    return StartCatalog(gaits, transitions)


def _released(params: Parameters) -> Parameters:
    """All parameters vary except ``l_b``; bounds widened to hold each value."""
    out = params
    for n, p in params.items():
        out = out.set(n, vary=n != "l_b", min=min(p.min, p.value), max=max(p.max, p.value))
    return out


def two_stride(sol: Solution) -> Solution:
    """A two-stride start from a one- or two-stride solution (see the module docstring)."""
    if sol.schedule is None:
        raise ValueError(f"{sol.name}: a start needs a prescribed-mode schedule")
    if sol.n_strides >= 2:
        params = sol.model.params
        table = sol.schedule.as_array()[:2]
        model = Model(_released(Parameters(p for n, p in params.items() if not _beyond(n, 2))), sol.model.options)
        return Solution(model, sol.state0, 2, Schedule.from_array(table), name=sol.name)
    return extend(sol, 2)


def _beyond(name: str, n: int) -> bool:
    if not name.startswith("k_swing_"):
        return False
    return int(name.rsplit("_", 1)[1]) >= n


def extend(sol: Solution, n: int) -> Solution:
    """``sol`` with strides appended until it has ``n``: each new one repeats the last (schedule
    row; the new ``k_swing_<leg>_m`` = the last one)."""
    if sol.schedule is None:
        raise ValueError(f"{sol.name}: a start needs a prescribed-mode schedule")
    have = sol.n_strides
    params = sol.model.params
    values = params.valuesdict()
    template = default_parameters(n)
    plist = []
    for name in template:
        if name in params and not _beyond(name, n):
            plist.append(params[name])
        else:
            leg, m = name[len("k_swing_"):].rsplit("_", 1)
            src = params[k_swing_name(leg, have - 1)]
            plist.append(replace(src, name=name, doc=template[name].doc))
    out = Parameters(plist)
    # a steady gait ties k_pre to k_swing_0: untie with the same value
    for leg in LEGS:
        out = out.set(k_pre_name(leg), value=values.get(k_pre_name(leg), values[k_swing_name(leg, 0)]))
    table = sol.schedule.as_array()[:have]
    table = np.vstack([table] + [table[-1:]] * (n - have))
    return Solution(Model(_released(out), sol.model.options), sol.state0, n, Schedule.from_array(table), name=sol.name)


def shift(sol: Solution, b: int) -> Solution:
    """``sol`` (two or more strides) with ``b`` copies of its first stride in front: its stride 0
    becomes stride ``b``; the copies' swings keep ``k_pre`` (``k_swing_<leg>_m = k_pre_<leg>`` for
    ``m < b``), so the boundary of ``sol``'s strides 0 and 1 moves to strides ``b`` and ``b + 1``."""
    if b == 0:
        return sol
    n = sol.n_strides + b
    params = sol.model.params
    values = params.valuesdict()
    plist = []
    for name, p in default_parameters(n).items():
        if not name.startswith("k_swing_"):
            plist.append(params[name])
            continue
        leg, m = name[len("k_swing_"):].rsplit("_", 1)
        m = int(m)
        src = params[k_pre_name(leg)] if m < b else params[k_swing_name(leg, m - b)]
        plist.append(replace(src, name=name, doc=p.doc, value=values[src.name]))
    table = sol.schedule.as_array()
    table = np.vstack([table[:1]] * b + [table])
    return Solution(Model(_released(Parameters(plist)), sol.model.options), sol.state0, n, Schedule.from_array(table),
                    name=sol.name)


#: Start policies: ``"gait"`` (every window from the steady fit of its boundary's first gait,
#: Delta k_swing = 0 at the start: the same start for changes and controls, so a Delta k the data
#: do not move cannot make a difference between them), ``"matching"`` (a two-stride window
#: whose gaits match a committed transition fit starts from that fit) and ``"own"`` (as
#: ``"gait"``, with stride 0 in its own recorded gait's touchdown order where it differs: :func:`own_order`;
#: docs/survey.md 5.9).
POLICIES = ("gait", "matching", "own")


#: The leg pairs whose touchdown order names a gallop (model legs ``BL, FL, BR, FR``): hind, fore.
PAIRS = (("BL", "BR"), ("FL", "FR"))


def own_order(sol: Solution, own: Solution) -> Solution:
    """``sol`` (a window's ``gait`` start) with its stride 0 in the touchdown order of ``own``, the
    steady fit of stride 0's own recorded gait (docs/survey.md 5.9): in stride 0's schedule row,
    the touchdown times of each leg pair (:data:`PAIRS`) whose order differs between ``sol``'s
    stride 0 and ``own``'s are exchanged. Nothing else changes: every parameter, the initial
    state, stride 0's liftoffs and duration and the later strides are ``sol``'s, so the tested
    boundary's ``Delta k_swing`` is 0 at the start as under ``gait``."""
    from sledmj.model.layout import TD
    from sledmj.model.legs import LEGS as ORDER

    if sol.schedule is None or own.schedule is None:
        raise ValueError(f"{sol.name}: a start needs a prescribed-mode schedule")
    mine, theirs = sol.schedule.wrapped()[0], own.schedule.wrapped()[0]
    table = sol.schedule.as_array().copy()
    for a, b in PAIRS:
        i, j = TD[ORDER.index(a)], TD[ORDER.index(b)]
        if (mine[i] < mine[j]) != (theirs[i] < theirs[j]):
            table[0, i], table[0, j] = table[0, j], table[0, i]
    return Solution(sol.model, sol.state0, sol.n_strides, Schedule.from_array(table), name=sol.name)


def _simulates(sol: Solution) -> bool:
    """Whether ``sol``'s prescribed run completes all its strides (one simulation)."""
    from sledmj.engines.analytic import AnalyticEngine

    try:
        tr = AnalyticEngine(dense=False).simulate(sol.model, sol.state0, sol.n_strides, schedule=sol.schedule)
    except (ValueError, ZeroDivisionError, FloatingPointError):
        return False
    return bool(tr.success) and tr.n_strides >= sol.n_strides


def start_for(gaits: tuple[str, ...], cat: StartCatalog, boundary: int = 0, *,
              policy: str = "gait") -> tuple[Solution, str, str]:
    """``(solution, how, path)``: the start of a window with recorded ``gaits`` whose boundary of
    interest lies between its strides ``boundary`` and ``boundary + 1``.

    ``policy="gait"`` (the default, :data:`POLICIES`): the steady gait fit of ``gaits[boundary]``
    repeated over the window. ``policy="matching"``, boundary 0 (a two-stride window): the matching fit of the two gaits
    (:meth:`StartCatalog.choose`), extended to the window's length (:func:`extend`). A later
    boundary: the steady gait fit of ``gaits[boundary]`` repeated over the window (consistent at
    the start: a transition fit cannot be shifted later in the window, since no recorded stride
    before it ends where its first stride starts, and a start whose strides do not join is worse
    for the fitter than a failed simulation); the fit moves the strides after the boundary.
    ``policy="own"``: as ``"gait"``, and where stride 0's recorded gait is not ``gaits[boundary]``
    (``boundary > 0``), stride 0's touchdowns in that gait's order (:func:`own_order`), unless that
    does not give the gait or its prescribed run does not complete (then the ``gait`` start, and
    ``how`` says why); ``how`` names the fit whose order was taken and its file."""
    if len(gaits) < 2:
        raise ValueError("a survey window holds at least two strides (one boundary)")
    if policy not in POLICIES:
        raise ValueError(f"start policy must be one of {POLICIES}, got {policy!r}")
    if boundary == 0 and policy == "matching":
        how, path = cat.choose(tuple(gaits[:2]))
        sol = two_stride(load_solution(path))
    else:
        how, path = cat.choose((gaits[boundary], gaits[boundary]))
        sol = two_stride(load_solution(path))
    if sol.n_strides < len(gaits):
        sol = extend(sol, len(gaits))
    if policy == "own" and boundary > 0 and gaits[0] != gaits[boundary]:
        from sledmj.data.gaits import gait_of_timing

        how0, path0 = cat.choose((gaits[0], gaits[0]))
        cand = own_order(sol, load_solution(path0))
        got = gait_of_timing(cand.schedule.normalised_timing()[0])
        if got != gaits[0]:
            return sol, f"{how} (own: stride 0 reordered is {got}, not {gaits[0]}: gait start kept)", str(path)
        if not _simulates(cand):
            return sol, f"{how} (own: stride 0 in {gaits[0]}'s order does not simulate: gait start kept)", str(path)
        return cand, f"{how}; stride 0 in the touchdown order of {how0.replace(' doubled', '')} ({path0})", str(path)
    return sol, how, str(path)


def solution_from_json(d: dict[str, Any]):
    """A :class:`~sledmj.io.solution.Solution` from its JSON dict (the fields :func:`load_solution` reads)."""
    from sledmj.model import ModelOptions, State

    n = int(d["n_strides"])
    params = Parameters.from_dict(d["parameters"], template=default_parameters(n))
    sched = d.get("schedule")
    schedule = None if sched is None else Schedule.from_array(np.array(sched["rows"], dtype=float))
    return Solution(Model(params, ModelOptions(**d.get("options", {}))), State.from_mapping(d["state0"]), n, schedule,
                    name=d.get("name", ""))
