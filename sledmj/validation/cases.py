"""The cases of the MuJoCo cross-validation: starting points both engines share.

* :class:`Case`: a model (any number of strides) and an apex state; a single-stride model is
  continued periodically (:meth:`Case.model_for`);
* :data:`PINNED_GALLOPS` / :func:`pinned_gallop`: periodic gallops solved once and pinned, so
  that tests and quick runs need no solver;
* :func:`solved_gallops`: the periodic gallop of every single-stride template, solved from the
  built guess, then the authors' P3 anchor, then the committed fit; the first admissible orbit
  (:func:`sledmj.validation.admissibility.inadmissible`) is kept, and a template with none is an
  :class:`Unsolved` (a failing case, never left out);
* :func:`transition_cases`: the authors' two-stride transitions (``P4_*.mat``).

Folders default to :mod:`sledmj.config` (templates, results, reference).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sledmj import config
from sledmj.io.run import extend_model, widen
from sledmj.model import Model, ModelOptions, State, default_parameters
from sledmj.validation.admissibility import inadmissible
from sledmj.validation.compare import Comparison

CONSISTENT = ModelOptions(swing="consistent")

#: Periodic gallops found by ``sledmj.solvers.periodic.solve_periodic`` (consistent swing, the solver's
#: default free parameters) for the recorded templates (:func:`solved_gallops`); pinned here so
#: that tests and quick runs need no solver. Residual norm < 1e-9 when solved; values rounded to
#: 10 digits. ``individual_2_TranR`` is solved from the committed fit (its parameters, ``J`` at
#: its bound 40): from the built guess the orbit is not admissible, and from the authors' anchor
#: its feet would need a friction coefficient of 4.
PINNED_GALLOPS: dict[str, dict[str, dict[str, float]]] = {
    "individual_2_RotL": {
        "params": {
            "k": 21.0132048553, "k_r": 0.6217944035, "J": 0.4296439868, "l": 1.0443253048, "l_b": 0.5,
            "M_L": 0.1, "k_t": 10.0, "l_t": 2.0, "mu": 0.1003346721, "theta_s": 0.1, "H_L": 0.7,
            "k_pre_BL": 10.3230222117, "k_pre_FL": 23.3529342433, "k_pre_BR": 21.565733873,
            "k_pre_FR": 14.2415610806, "k_swing_BL_0": 14.0306706635, "k_swing_FL_0": 13.6543251506,
            "k_swing_BR_0": 12.6714395288, "k_swing_FR_0": 18.9413527772,
        },
        "state0": {
            "x": 0.0, "dx": 1.4743062361, "z": 1.0693844385, "dz": 0.0, "pitch": -0.0057347611,
            "dpitch": 0.4547670377, "alpha_BL": 0.1725392455, "dalpha_BL": 0.7056157328,
            "alpha_FL": -0.2645860424, "dalpha_FL": 1.3038531286, "alpha_BR": 0.3515126547,
            "dalpha_BR": -1.125619707, "alpha_FR": -0.3835405483, "dalpha_FR": -0.9228910471,
            "x_load": -1.8407245747, "dx_load": 2.0343909266,
        },
    },
    "individual_1_RotR": {
        "params": {
            "k": 11.7864573235, "k_r": 0.7908905665, "J": 1.0995735895, "l": 1.0990160676, "l_b": 0.5,
            "M_L": 0.1, "k_t": 10.0, "l_t": 2.0, "mu": 0.1003346721, "theta_s": 0.1, "H_L": 0.7,
            "k_pre_BL": 20.4687535027, "k_pre_FL": 20.6420293583, "k_pre_BR": 19.064926687,
            "k_pre_FR": 22.3578149761, "k_swing_BL_0": 21.6338854515, "k_swing_FL_0": 22.7341837428,
            "k_swing_BR_0": 25.6337899863, "k_swing_FR_0": 22.9524663643,
        },
        "state0": {
            "x": 0.0, "dx": 2.6716517653, "z": 1.0279880851, "dz": 0.0, "pitch": 0.0049137768,
            "dpitch": 0.1223722008, "alpha_BL": 0.6418451455, "dalpha_BL": -1.1942770643,
            "alpha_FL": -0.4962000282, "dalpha_FL": -1.8425676742, "alpha_BR": 0.5066489657,
            "dalpha_BR": 1.8400227174, "alpha_FR": -0.3458635317, "dalpha_FR": 2.4645673879,
            "x_load": -1.9748171626, "dx_load": 2.8498939742,
        },
    },
    "individual_2_TranR": {
        "params": {
            "k": 3.2667159347, "k_r": 0.8847253864, "J": 39.9999999998, "l": 1.1195677053, "l_b": 0.5,
            "M_L": 0.1816578567, "k_t": 2.4613771922, "l_t": 1.8343375438, "mu": 0.1345893437,
            "theta_s": 0.1337854, "H_L": 0.7326895706, "k_pre_BL": 15.1939806471, "k_pre_FL": 14.9475371873,
            "k_pre_BR": 15.4199220551, "k_pre_FR": 15.6908117522, "k_swing_BL_0": 15.1939806471,
            "k_swing_FL_0": 14.9475371873, "k_swing_BR_0": 15.4199220551, "k_swing_FR_0": 15.6908117522,
        },
        "state0": {
            "x": 0.0, "dx": 4.699965416, "z": 0.5931257723, "dz": 0.0, "pitch": 0.0744753836,
            "dpitch": 0.0044510965, "alpha_BL": 1.2073426437, "dalpha_BL": -1.4858649856,
            "alpha_FL": -0.8029301116, "dalpha_FL": 3.2762042284, "alpha_BR": 1.1189734325,
            "dalpha_BR": 2.5352546727, "alpha_FR": -1.2129765054, "dalpha_FR": -0.7636021351,
            "x_load": -1.8666337744, "dx_load": 4.8587460506,
        },
    },
}


@dataclass(frozen=True)
class Case:
    """A starting point shared by both engines: a model (any number of strides) and an apex state.

    A single-stride model is continued periodically by :meth:`model_for`: the swing that starts
    in stride n >= 1 has stride 0's stiffness.
    """

    name: str
    model: Model
    state0: State
    strides: int = 1
    #: where the case came from (for a solved gallop: the start the solver converged from)
    source: str = ""

    def model_for(self, strides: int) -> Model:
        return extend_model(self.model, strides)

    def with_strides(self, strides: int) -> "Case":
        return Case(f"{self.name.split(' x')[0]} x{strides}", self.model_for(strides), self.state0, strides, self.source)


@dataclass(frozen=True)
class Unsolved:
    """A single-stride template for which no admissible periodic gallop was found (a failing case)."""

    name: str
    message: str

    def comparison(self, strides: int) -> "Comparison":
        nan = math.nan
        return Comparison(f"{self.name} x{strides}", strides, nan, nan, nan, nan, nan, nan, False,
                          f"no admissible periodic gallop: {self.message}")


def pinned_gallop(name: str) -> Case:
    """One of :data:`PINNED_GALLOPS` as a one-stride :class:`Case` (consistent swing)."""
    try:
        d = PINNED_GALLOPS[name]
    except KeyError:
        raise KeyError(f"no pinned gallop {name!r} (have: {', '.join(PINNED_GALLOPS)})") from None
    params = default_parameters(1)
    params = widen(params, d["params"])
    return Case(name, Model(params, CONSISTENT), State.from_mapping(d["state0"]), 1)


# -- where the cases come from ------------------------------------------------------------------

def _anchor_starts(reference_dir: Path, individual: str, gait: str) -> list[tuple[str, Any]]:
    """The authors' single-stride anchors (P3_*.mat) of ``individual`` whose timing is ``gait``.

    Matched by the gallop of the stored schedule, not by the file name (two Individual-1 files
    are named the other way round, docs/model.md section 2)."""
    from sledmj.io.anchor import load_anchor
    from sledmj.solvers.periodic import gait_of_timing

    out = []
    for path in sorted((Path(reference_dir) / "anchor-solutions").glob("P3_*.mat")):
        if path.stem[3:].rsplit("_", 1)[0].lower() != individual.lower():
            continue
        sol = load_anchor(path)
        if gait_of_timing(sol.schedule.normalised_timing()[0]) == gait:
            out.append((f"the authors' {path.stem}", sol))
    return out


def _fit_starts(results_dir: Path, templates_path: Path, gait: str) -> list[tuple[str, Any]]:
    """Committed single-stride analytic fits (``fitting/results/*.json``) of this template's ``gait``."""
    import tomllib

    from sledmj.io.solution import load_solution

    out = []
    for path in sorted(Path(results_dir).glob("*.json")):
        try:
            d = json.loads(path.read_text())
            if d.get("n_strides") != 1 or d.get("engine") != "analytic" or d.get("gaits") != [gait]:
                continue
            case_file = config.data_root() / d["case_file"]
            templates = tomllib.loads(case_file.read_text())["case"]["templates"]
        except (OSError, KeyError, TypeError, ValueError):
            continue
        if Path(templates).stem == Path(templates_path).stem:
            out.append((f"the fit {config.relative_to_root(path)}", load_solution(path)))
    return out


#: How the validation's gallops are solved (see :func:`solved_gallops`).
SOLVE = {"jacobian": "fd"}


def solved_gallops(templates_dir: Path | None = None, *, reference_dir: Path | None = None,
                   results_dir: Path | None = None, friction: float | None = None, log=None,
                   with_reference: bool = True) -> list[Case | Unsolved]:
    """An admissible periodic gallop (consistent swing) for every single-stride template.

    For each template, :func:`sledmj.solvers.periodic.solve_periodic` is started in turn from

    1. its physics-built guess (Table-I parameters), continued from the authors' swing option
       if the consistent one does not converge from there;
    2. the authors' P3 anchor solution of that individual and gallop (its parameters and
       state; ``reference_dir``, when present; not with ``with_reference=False``);
    3. the committed analytic fit of that template (``results_dir``);

    and the first converged orbit that is admissible (:func:`inadmissible`: the analytic
    forward run reproduces its schedule, and its feet hold with the MuJoCo feet's friction) is
    kept. A template with none is returned as :class:`Unsolved` (a failing case).
    """
    from sledmj.data.templates import load_templates
    from sledmj.solvers.periodic import solve_periodic

    templates_dir = config.templates_dir() if templates_dir is None else templates_dir
    reference_dir = config.reference_dir() if reference_dir is None else reference_dir
    results_dir = config.results_dir() if results_dir is None else results_dir
    out: list[Case | Unsolved] = []
    for path in sorted(Path(templates_dir).glob("*.json")):
        templates = load_templates(path)
        for gait, tpl in templates.gaits.items():
            name = f"{path.stem}_{gait}"
            force = float(np.mean(tpl.force_mean))
            timing, duration = tpl.timing_mean, tpl.duration_mean

            # The validated gallops are the orbits the finite-difference solve lands on (SOLVE): the
            # exact-Jacobian default reaches other orbits of the same templates from the same starts,
            # and of those Individual 1 TranR's second stride does not reach an apex on MuJoCo (the
            # orbit is unstable, spectral radius ~2.5, so two strides amplify the engines' difference).
            def built():
                res = solve_periodic(Model(default_parameters(1), CONSISTENT), timing, duration, force_mean=force, name=name,
                                     **SOLVE)
                if not res.success:  # continuation in the swing option: from the authors' orbit
                    base = solve_periodic(Model(default_parameters(1)), timing, duration, force_mean=force, name=name,
                                          **SOLVE)
                    if base.success:
                        b = base.solution
                        res = solve_periodic(Model(b.model.params, CONSISTENT), timing, duration,
                                             guess=(b.state0, b.schedule), name=name, **SOLVE)
                return res

            def from_solution(sol):
                return lambda: solve_periodic(Model(sol.model.params, CONSISTENT), timing, duration,
                                              guess=(sol.state0, sol.schedule), name=name, **SOLVE)

            starts = [("the built guess", built)]
            if with_reference:
                starts += [(who, from_solution(sol)) for who, sol in _anchor_starts(reference_dir, path.stem, gait)]
            starts += [(who, from_solution(sol)) for who, sol in _fit_starts(results_dir, path, gait)]
            tried = []
            found = None
            for who, solve in starts:
                res = solve()
                why = res.message if not res.success else inadmissible(res.solution, friction)
                if why:
                    tried.append(f"from {who}: {why}")
                else:
                    found = Case(name, Model(res.solution.model.params, CONSISTENT), res.solution.state0, 1, who)
                    break
            if found is not None:
                out.append(found)
            else:
                out.append(Unsolved(name, "; ".join(tried)))
            if log:
                for line in tried:
                    log(f"  {name}: no admissible orbit {line}")
                log(f"  {name}: " + (f"periodic gallop from {found.source}" if found else "FAILED: no admissible periodic gallop"))
    return out


def transition_cases(reference_dir: Path | None = None) -> list[Case]:
    """The authors' two-stride transition solutions (P4_*.mat), run forward with the consistent swing."""
    from sledmj.io.anchor import load_anchor

    reference_dir = config.reference_dir() if reference_dir is None else reference_dir
    out = []
    for path in sorted((Path(reference_dir) / "anchor-solutions").glob("P4_*.mat")):
        sol = load_anchor(path)
        out.append(Case(path.stem, Model(sol.model.params, CONSISTENT), sol.state0, sol.n_strides))
    return out
