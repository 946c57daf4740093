"""Fit cases: one TOML file per case under ``fitting/cases/``, validated on load.

A case names the template to fit (a gait, or a transition ``A->B`` as the mean of its
occurrences or one occurrence), the engine and mode, which parameters vary within which
bounds, the cost weights, the optimiser and its stopping rules, and the floors the result must
reach (the paper's Table II). Every model parameter not listed keeps its Table-I value and
bounds and varies, except ``l_b`` (fixed by default, docs/model.md section 4). Example::

    [case]
    name = "ind1-rotl"
    description = "Individual 1, rotary gallop with left lead: one periodic stride"
    templates = "fitting/templates/individual_1.json"   # relative to the data root (sledmj.config)
    gait = "RotL"                                        # or: transition = "TranR->RotL"
    # occurrence = "mean"                                # transitions: "mean" or an index
    engine = "analytic"                                  # analytic | mujoco
    mode = "prescribed"                                  # prescribed (analytic only) | forward
    steady = true                                        # one swing stiffness per leg (k_pre = k_post)

    [parameters]            # per parameter: value, min, max, vary, scale
    H_L = { min = 0.0, max = 1.2 }
    l_b = { vary = false }

    [weights]               # cost = timing (1-R2_T) + force (1-R2_F) + duration (1-R2_D) + residual |R|^2
    timing = 5.0

    [optimizer]             # fields of sledmj.fit.settings.OptimizerSettings
    algorithm = "LN_BOBYQA"
    penalties = [1e2, 1e4, 1e6]

    [optimizer.mujoco]      # overrides for --engine mujoco (forward-mode fits)
    max_evaluations = 2500

    [screen]                # transitions: basin hopping over imposed Delta k_swing patterns
    delta_starts = [[20, 0, 0, -20], [0, 20, -20, 0]]     # LH, LF, RF, RH (0 = left free)
    evaluations = 20000
    paper_evaluations = 60000   # one more hop from [paper] delta_k_swing (0: none)

    [targets]               # floors: R2_T, R2_F, R2_D, R2_w, residual_norm (a ceiling)
    R2_T = 0.99

    [paper]                 # the paper's values, for the report (R2_* and delta_k_swing)
    R2_T = 0.99

Errors (:class:`CaseError`) name the file and the key.

Folders (:mod:`sledmj.config`): cases from ``--cases-dir`` / ``$SLEDMJ_CASES`` / the checkout's or
the installed ``fitting/cases``; a relative ``templates`` path ``fitting/templates/X`` from
``$SLEDMJ_TEMPLATES`` when set, else from the data root.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from sledmj import config
from sledmj.errors import SledmjError
from sledmj.fit.cost import CostWeights
from sledmj.fit.fitter import OptimizerSettings
from sledmj.model import default_parameters
from sledmj.model.decision import DEFAULT_FREE_STATE
from sledmj.model.system import physical_problem
from sledmj.model.parameters import BODY_PARAMETERS
from sledmj.model.state import STATE_NAMES

#: The data root, which holds ``fitting/`` (result files name their case files relative to it),
#: and the default folders, as :mod:`sledmj.config` resolves them at import.
ROOT = config.data_root()
CASES_DIR = config.folder("cases", check=False)
RESULTS_DIR = config.folder("results", check=False)
#: Where a fit writes by default (:func:`sledmj.config.runs_dir`: the git-ignored ``fitting/runs``;
#: ``RESULTS_DIR`` holds the committed results, regenerated with ``--results-dir fitting/results``).
RUNS_DIR = config.runs_dir()
DEFAULT_CASE = "ind1-rotl"
LIMBS = ("LH", "LF", "RF", "RH")
SCORE_KEYS = ("R2_T", "R2_F", "R2_D", "R2_w")

_TABLES = {"case", "parameters", "state", "weights", "optimizer", "prefit", "screen", "targets", "paper"}
#: Variables of the load-side pre-fit (see :func:`sledmj.fit.pipeline.prefit`).
DEFAULT_PREFIT = ("M_L", "k_t", "l_t", "H_L", "state.x_load", "state.dx_load")
_CASE_KEYS = {"name", "description", "templates", "gait", "transition", "occurrence", "engine", "mode", "engine_settings",
              "steady"}
_PARAM_FIELDS = {"value", "min", "max", "vary", "scale"}


class CaseError(SledmjError, ValueError):
    """A case file is missing or malformed; the message names the file and the key."""


@dataclass(frozen=True)
class ParameterSpec:
    """Overrides of one model parameter (None = keep the Table-I default)."""

    value: float | None = None
    min: float | None = None
    max: float | None = None
    vary: bool | None = None
    scale: float | None = None

    def changes(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("value", "min", "max", "vary", "scale") if getattr(self, k) is not None}


@dataclass(frozen=True)
class FitCase:
    """One validated case file."""

    name: str
    path: Path
    templates: Path
    kind: str  # "gait" | "transition"
    gait: str | None = None
    transition: str | None = None
    occurrence: int | None = None  # transitions: None = the mean of the occurrences
    engine: str = "analytic"
    mode: str = "prescribed"
    description: str = ""
    engine_settings: dict[str, Any] = field(default_factory=dict)
    steady: bool = False
    parameters: dict[str, ParameterSpec] = field(default_factory=dict)
    free_state: tuple[str, ...] = DEFAULT_FREE_STATE
    weights: CostWeights = field(default_factory=CostWeights)
    optimizer: OptimizerSettings = field(default_factory=OptimizerSettings)
    mujoco_optimizer: dict[str, Any] = field(default_factory=dict)
    prefit: tuple[str, ...] = DEFAULT_PREFIT
    prefit_penalty: float = 1e2
    prefit_evaluations: int = 3000
    screen_starts: tuple[tuple[float, float, float, float], ...] = ()
    screen_evaluations: int = 12000
    screen_paper_evaluations: int = 0
    targets: dict[str, float] = field(default_factory=dict)
    paper: dict[str, Any] = field(default_factory=dict)

    @property
    def n_strides(self) -> int:
        return 1 if self.kind == "gait" else 2

    @property
    def template_name(self) -> str:
        return self.gait if self.kind == "gait" else self.transition  # type: ignore[return-value]

    def with_engine(self, engine: str) -> "FitCase":
        """The same case fitted with ``engine`` (MuJoCo fits run in the forward mode)."""
        from dataclasses import replace

        if engine not in ("analytic", "mujoco"):
            raise CaseError(f"unknown engine {engine!r}: choose 'analytic' or 'mujoco'")
        mode = "forward" if engine == "mujoco" else self.mode
        return replace(self, engine=engine, mode=mode)

    def check(self, scores: dict[str, float]) -> dict[str, bool]:
        """Per target key, whether ``scores`` meets it (``residual_norm`` is a ceiling)."""
        out = {}
        for k, v in self.targets.items():
            s = scores.get(k)
            if s is None or not math.isfinite(s):
                out[k] = False
            else:
                out[k] = s <= v if k == "residual_norm" else s >= v - 5e-5  # floors as printed (2 decimals)
        return out


def _err(path: Path, key: str, msg: str) -> CaseError:
    return CaseError(f"{path}: {key}: {msg}")


def _number(path: Path, key: str, v: Any, *, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise _err(path, key, f"expected a finite number, got {v!r}")
    if positive and not v > 0:
        raise _err(path, key, f"must be positive, got {v!r}")
    return float(v)


def case_path(name_or_path: str | Path, cases_dir: str | Path | None = None) -> Path:
    """A case file by name (``ind1-rotl``, in ``cases_dir``, default :func:`sledmj.config.cases_dir`) or path."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.parent != Path("."):
        return p
    return config.cases_dir(cases_dir) / f"{name_or_path}.toml"


def list_cases(cases_dir: str | Path | None = None) -> list[str]:
    """Names of every case file in ``cases_dir`` (default :func:`sledmj.config.cases_dir`), sorted
    (single strides first, then transitions). A folder that does not exist is a :class:`CaseError`."""
    folder = config.cases_dir(cases_dir)
    if not folder.is_dir():
        raise CaseError(f"{folder}: no such cases folder (from {config.source('cases', cases_dir)})")
    names = [p.stem for p in sorted(folder.glob("*.toml"))]
    return sorted(names, key=lambda n: (n.count("-") > 1, n))


def load_case(name_or_path: str | Path, cases_dir: str | Path | None = None) -> FitCase:
    """Read and validate one case file (by name or path)."""
    cases_dir = config.cases_dir(cases_dir)
    path = case_path(name_or_path, cases_dir)
    if not path.is_file():
        known = ", ".join(list_cases(cases_dir)) or "none"
        raise CaseError(f"{path}: no such case file (cases in {cases_dir}: {known})")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise CaseError(f"{path}: not a readable TOML file ({exc})") from None
    return parse_case(doc, path)


def parse_case(doc: dict[str, Any], path: Path) -> FitCase:
    """Validate a parsed case document (``path`` is only used in messages and for relative paths)."""
    unknown = set(doc) - _TABLES
    if unknown:
        raise _err(path, f"[{sorted(unknown)[0]}]", f"unknown table (known: {', '.join(sorted(_TABLES))})")
    c = doc.get("case")
    if not isinstance(c, dict):
        raise _err(path, "[case]", "missing table")
    bad = set(c) - _CASE_KEYS
    if bad:
        raise _err(path, f"[case] {sorted(bad)[0]}", f"unknown key (known: {', '.join(sorted(_CASE_KEYS))})")
    name = c.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise _err(path, "[case] name", "expected a non-empty string")
    tpl = c.get("templates")
    if not isinstance(tpl, str):
        raise _err(path, "[case] templates", "expected the path of a templates JSON file")
    tpath = config.resolve_templates(tpl)
    gait, transition = c.get("gait"), c.get("transition")
    if (gait is None) == (transition is None):
        raise _err(path, "[case] gait/transition", "give exactly one of gait (e.g. 'RotL') or transition (e.g. 'TranR->RotL')")
    from sledmj.data.strides import GAITS

    if gait is not None and gait not in GAITS:
        raise _err(path, "[case] gait", f"unknown gait {gait!r} (known: {', '.join(GAITS)})")
    if transition is not None:
        parts = str(transition).split("->")
        if len(parts) != 2 or any(p not in GAITS for p in parts):
            raise _err(path, "[case] transition", f"expected 'A->B' with A, B among {', '.join(GAITS)}, got {transition!r}")
    occ = c.get("occurrence", "mean")
    if occ == "mean":
        occurrence = None
    elif isinstance(occ, int) and not isinstance(occ, bool) and occ >= 0 and transition is not None:
        occurrence = occ
    else:
        raise _err(path, "[case] occurrence", f"expected 'mean' or a non-negative index (transitions only), got {occ!r}")
    engine = c.get("engine", "analytic")
    if engine not in ("analytic", "mujoco"):
        raise _err(path, "[case] engine", f"expected 'analytic' or 'mujoco', got {engine!r}")
    mode = c.get("mode", "prescribed" if engine == "analytic" else "forward")
    if mode not in ("prescribed", "forward"):
        raise _err(path, "[case] mode", f"expected 'prescribed' or 'forward', got {mode!r}")
    if engine == "mujoco" and mode != "forward":
        raise _err(path, "[case] mode", "the MuJoCo engine has only the forward mode")
    steady = c.get("steady", False)
    if not isinstance(steady, bool):
        raise _err(path, "[case] steady", f"expected true or false, got {steady!r}")
    if steady and gait is None:
        raise _err(path, "[case] steady", "only single-stride (gait) cases can be steady")
    es = c.get("engine_settings", {})
    if not isinstance(es, dict):
        raise _err(path, "[case] engine_settings", "expected a table")
    n_strides = 1 if gait is not None else 2
    known = default_parameters(n_strides)
    params: dict[str, ParameterSpec] = {}
    for pname, spec in (doc.get("parameters") or {}).items():
        key = f"[parameters] {pname}"
        if pname not in known:
            raise _err(path, key, f"unknown parameter (known: {', '.join(known)})")
        if isinstance(spec, (int, float)) and not isinstance(spec, bool):
            spec = {"value": spec}
        if not isinstance(spec, dict):
            raise _err(path, key, "expected a number or a table {value, min, max, vary, scale}")
        badf = set(spec) - _PARAM_FIELDS
        if badf:
            raise _err(path, f"{key}.{sorted(badf)[0]}", f"unknown field (known: {', '.join(sorted(_PARAM_FIELDS))})")
        kw: dict[str, Any] = {}
        for f in ("value", "min", "max", "scale"):
            if f in spec:
                kw[f] = _number(path, f"{key}.{f}", spec[f], positive=f == "scale")
        if "vary" in spec:
            if not isinstance(spec["vary"], bool):
                raise _err(path, f"{key}.vary", f"expected true or false, got {spec['vary']!r}")
            kw["vary"] = spec["vary"]
        ps = ParameterSpec(**kw)
        p = known[pname]
        lo = ps.min if ps.min is not None else p.min
        hi = ps.max if ps.max is not None else p.max
        if lo > hi:
            raise _err(path, key, f"min {lo:g} > max {hi:g}")
        if ps.value is not None and not (lo <= ps.value <= hi):
            raise _err(path, f"{key}.value", f"{ps.value:g} outside [{lo:g}, {hi:g}]")
        for f in ("value", "min", "max"):  # a fit may not explore an unphysical model (docs/model.md section 4)
            v = getattr(ps, f)
            problem = None if v is None or (f != "value" and math.isinf(v)) else physical_problem(pname, v)
            if problem is not None:
                raise _err(path, f"{key}.{f}", f"{v:g} is not physical: {pname} {problem}")
        params[pname] = ps
    st = doc.get("state") or {}
    free_state = DEFAULT_FREE_STATE
    if st:
        if set(st) - {"free"} or not isinstance(st.get("free"), list):
            raise _err(path, "[state]", "expected only free = [state names]")
        for s in st["free"]:
            if s not in STATE_NAMES:
                raise _err(path, f"[state] free: {s!r}", f"unknown state entry (known: {', '.join(STATE_NAMES)})")
        free_state = tuple(st["free"])
    w = doc.get("weights") or {}
    wf = {f.name for f in fields(CostWeights)}
    for k in w:
        if k not in wf:
            raise _err(path, f"[weights] {k}", f"unknown weight (known: {', '.join(sorted(wf))})")
    try:
        weights = CostWeights(**{k: _number(path, f"[weights] {k}", v) for k, v in w.items()})
    except ValueError as exc:
        raise _err(path, "[weights]", str(exc)) from None
    o = dict(doc.get("optimizer") or {})
    mujoco_opt = o.pop("mujoco", {})
    of = {f.name for f in fields(OptimizerSettings)}
    if not isinstance(mujoco_opt, dict) or set(mujoco_opt) - of:
        bad = sorted(set(mujoco_opt) - of) if isinstance(mujoco_opt, dict) else ["(not a table)"]
        raise _err(path, f"[optimizer.mujoco] {bad[0]}", f"unknown setting (known: {', '.join(sorted(of))})")
    if "penalties" in mujoco_opt:
        mujoco_opt["penalties"] = tuple(float(v) for v in mujoco_opt["penalties"])
    for k in o:
        if k not in of:
            raise _err(path, f"[optimizer] {k}", f"unknown setting (known: {', '.join(sorted(of))})")
    if "penalties" in o:
        if not isinstance(o["penalties"], list) or not o["penalties"]:
            raise _err(path, "[optimizer] penalties", "expected a non-empty list of numbers")
        o["penalties"] = tuple(_number(path, "[optimizer] penalties", v, positive=True) for v in o["penalties"])
    for k in ("restarts", "max_evaluations", "max_run_evaluations", "seed"):
        if k in o and (isinstance(o[k], bool) or not isinstance(o[k], int)):
            raise _err(path, f"[optimizer] {k}", f"expected an integer, got {o[k]!r}")
    try:
        optimizer = OptimizerSettings(**o)
    except (TypeError, ValueError) as exc:
        raise _err(path, "[optimizer]", str(exc)) from None
    pf = doc.get("prefit") or {}
    if set(pf) - {"variables", "penalty", "evaluations"}:
        raise _err(path, f"[prefit] {sorted(set(pf) - {'variables', 'penalty', 'evaluations'})[0]}",
                   "unknown key (known: variables, penalty, evaluations)")
    prefit_vars = tuple(pf.get("variables", DEFAULT_PREFIT))
    for v in prefit_vars:
        ok = (v.startswith("state.") and v[6:] in STATE_NAMES) or v in known
        if not ok:
            raise _err(path, f"[prefit] variables: {v!r}", "unknown parameter or state entry ('state.<name>')")
    prefit_penalty = _number(path, "[prefit] penalty", pf.get("penalty", 1e2), positive=True)
    prefit_evals = pf.get("evaluations", 3000)
    if isinstance(prefit_evals, bool) or not isinstance(prefit_evals, int) or prefit_evals < 0:
        raise _err(path, "[prefit] evaluations", f"expected a non-negative integer, got {prefit_evals!r}")
    sc = doc.get("screen") or {}
    if set(sc) - {"delta_starts", "evaluations", "paper_evaluations"}:
        raise _err(path, f"[screen] {sorted(set(sc) - {'delta_starts', 'evaluations', 'paper_evaluations'})[0]}",
                   "unknown key (known: delta_starts, evaluations, paper_evaluations)")
    if sc and transition is None:
        raise _err(path, "[screen]", "basin hopping over Delta k_swing is for transitions")
    starts = []
    for k, row in enumerate(sc.get("delta_starts", [])):
        if not isinstance(row, list) or len(row) != 4:
            raise _err(path, f"[screen] delta_starts[{k}]", "expected [LH, LF, RF, RH]")
        starts.append(tuple(_number(path, f"[screen] delta_starts[{k}]", v) for v in row))
    screen_evals = sc.get("evaluations", 12000)
    if isinstance(screen_evals, bool) or not isinstance(screen_evals, int) or screen_evals < 1:
        raise _err(path, "[screen] evaluations", f"expected a positive integer, got {screen_evals!r}")
    paper_evals = sc.get("paper_evaluations", 0)
    if isinstance(paper_evals, bool) or not isinstance(paper_evals, int) or paper_evals < 0:
        raise _err(path, "[screen] paper_evaluations", f"expected a non-negative integer, got {paper_evals!r}")
    if paper_evals and "delta_k_swing" not in (doc.get("paper") or {}):
        raise _err(path, "[screen] paper_evaluations", "needs [paper] delta_k_swing to start from")
    targets = {}
    for k, v in (doc.get("targets") or {}).items():
        if k not in (*SCORE_KEYS, "residual_norm"):
            raise _err(path, f"[targets] {k}", f"unknown target (known: {', '.join((*SCORE_KEYS, 'residual_norm'))})")
        targets[k] = _number(path, f"[targets] {k}", v)
    paper: dict[str, Any] = {}
    for k, v in (doc.get("paper") or {}).items():
        if k in SCORE_KEYS:
            paper[k] = _number(path, f"[paper] {k}", v)
        elif k == "delta_k_swing":
            if not isinstance(v, dict) or set(v) - set(LIMBS):
                raise _err(path, "[paper] delta_k_swing", f"expected a table with keys among {', '.join(LIMBS)}")
            paper[k] = {limb: _number(path, f"[paper] delta_k_swing.{limb}", x) for limb, x in v.items()}
        elif k == "note":
            paper[k] = str(v)
        else:
            raise _err(path, f"[paper] {k}", "unknown key (known: R2_T, R2_F, R2_D, R2_w, delta_k_swing, note)")
    return FitCase(name=name, path=path, templates=tpath, kind="gait" if gait is not None else "transition",
                   gait=gait, transition=transition, occurrence=occurrence, engine=engine, mode=mode,
                   description=str(c.get("description", "")), engine_settings=dict(es), steady=steady,
                   parameters=params,
                   free_state=free_state, weights=weights, optimizer=optimizer, mujoco_optimizer=mujoco_opt,
                   prefit=prefit_vars if prefit_evals > 0 else (), prefit_penalty=prefit_penalty,
                   prefit_evaluations=prefit_evals, screen_starts=tuple(starts), screen_evaluations=screen_evals,
                   screen_paper_evaluations=paper_evals,
                   targets=targets, paper=paper)


def case_ties(case: FitCase) -> dict[str, str]:
    """A steady single stride ties each leg's ``k_pre`` to its ``k_swing_<leg>_0``; else nothing."""
    from sledmj.model import LEGS

    return {f"k_pre_{leg}": f"k_swing_{leg}_0" for leg in LEGS} if case.steady else {}


def case_parameters(case: FitCase):
    """Table-I parameters for the case's strides with its overrides; ``l_b`` fixed unless the case frees it."""
    p = default_parameters(case.n_strides)
    p = p.with_vary(list(p), True).with_vary(["l_b"], False)
    for name, spec in case.parameters.items():
        ch = spec.changes()
        value = ch.pop("value", None)
        if "min" in ch or "max" in ch:
            lo, hi = ch.get("min", p[name].min), ch.get("max", p[name].max)
            v = min(max(p[name].value if value is None else value, lo), hi)
            p = p.set(name, value=v, min=lo, max=hi)
        if value is not None:
            p = p.set(name, value=value)
        if ch.get("vary") is not None:
            p = p.set(name, vary=ch["vary"])
        if ch.get("scale") is not None:
            p = p.set(name, scale=ch["scale"])
    for dep in case_ties(case):
        p = p.set(dep, vary=False)
    return p


__all__ = ["BODY_PARAMETERS", "CASES_DIR", "CaseError", "DEFAULT_CASE", "FitCase", "ParameterSpec", "RESULTS_DIR",
           "RUNS_DIR", "case_parameters", "case_path", "list_cases", "load_case", "parse_case"]
