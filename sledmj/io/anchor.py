"""Read the authors' published solutions (``X_accum`` in their .mat files) into sledmj objects.

Layout of ``X_accum`` (0-based; ``../shared/reference/README.md``), legs ``BL, FL, BR, FR``:

====================  ====  =========================================================================
slice                 len   content
====================  ====  =========================================================================
``[0:13]``            13    apex state ``dx, z, dz, pitch, dpitch, aBL, daBL, ..., aFR, daFR`` (x = 0)
``[13:22]``           9     events ``BL_TD, BL_LO, FL_TD, FL_LO, BR_TD, BR_LO, FR_TD, FR_LO, t_apex``
``[22:36]``           14    ``k, k_pre(4), k_post(4), J, l, rest angle (unused), l_b, k_r``
``[36:38]``           2     load ``x_L - x``, ``dx_L``
``[38:44]``           6     ``H_L, M_L, mu, l_t, k_t, theta_s``
``[44+13(n-2):+13]``  13    stride n >= 2: its 9 event times and its 4 ``k_post``
====================  ====  =========================================================================

The authors' code takes the absolute value of every entry of ``[22:36]`` (and of the stride-wise
``k_post``) before use; so does this reader. The experimental template stored beside the
solution (``gait_data`` or ``TransitionTemplate_Normalized``) is returned too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sledmj.errors import SolutionFileError
from sledmj.model import LEGS, Model, Parameters, Schedule, State, default_parameters, k_pre_name, k_swing_name
from sledmj.io.solution import Solution

_BODY_ORDER = ("k",)  # X[22]
_SCALARS_36 = {"J": 31, "l": 32, "l_b": 34, "k_r": 35}
_LOAD_SCALARS = {"H_L": 38, "M_L": 39, "mu": 40, "l_t": 41, "k_t": 42, "theta_s": 43}


@dataclass(frozen=True)
class AnchorTemplate:
    """The experimental template the authors fitted, per stride (model units).

    ``timing`` (strides x 8, anatomical order ``LH_TD, LH_LO, LF_TD, ...``; stride n offset by n),
    ``t`` and ``force`` (one array per stride: the template's sample times and mean tension),
    ``force_sd`` (per stride, or None).
    """

    timing: np.ndarray
    t: list[np.ndarray]
    force: list[np.ndarray]
    force_sd: list[np.ndarray] | None = None
    timing_sd: np.ndarray | None = None
    gait: str = ""


def _widen(params: Parameters, values: dict[str, float]) -> Parameters:
    """Set values, widening a parameter's bounds where a published value lies outside them."""
    for name, v in values.items():
        p = params[name]
        if v < p.min or v > p.max:
            params = params.set(name, min=min(p.min, v), max=max(p.max, v))
        params = params.set(name, value=v)
    return params


def solution_from_x_accum(x: np.ndarray, *, name: str = "") -> Solution:
    """Build a :class:`Solution` from the authors' flat ``X_accum`` vector."""
    x = np.asarray(x, dtype=float).reshape(-1)
    if x.size < 44 or (x.size - 44) % 13:
        raise SolutionFileError(f"{name or 'X_accum'}: length {x.size} is not 44 + 13 (strides - 1)")
    if not np.all(np.isfinite(x)):
        raise SolutionFileError(f"{name or 'X_accum'}: contains non-finite entries")
    n = 1 + (x.size - 44) // 13
    a = np.abs(x[22:36])
    values: dict[str, float] = {"k": a[0], **{k: a[i - 22] for k, i in _SCALARS_36.items()}}
    values.update({k: float(x[i]) for k, i in _LOAD_SCALARS.items()})
    for j, leg in enumerate(LEGS):
        values[k_pre_name(leg)] = a[1 + j]
        values[k_swing_name(leg, 0)] = a[5 + j]
    rows = [x[13:22]]
    for s in range(1, n):
        blk = x[44 + 13 * (s - 1): 44 + 13 * s]
        rows.append(blk[:9])
        for j, leg in enumerate(LEGS):
            values[k_swing_name(leg, s)] = abs(blk[9 + j])
    params = _widen(default_parameters(n), {k: float(v) for k, v in values.items()})
    st = {"x": 0.0}
    st.update(zip(("dx", "z", "dz", "pitch", "dpitch"), x[0:5]))
    for j, leg in enumerate(LEGS):
        st[f"alpha_{leg}"] = x[5 + 2 * j]
        st[f"dalpha_{leg}"] = x[6 + 2 * j]
    st["x_load"] = x[36]
    st["dx_load"] = x[37]
    schedule = Schedule.from_array(np.array(rows))
    meta = {"source": "authors' X_accum", "swing_rest_angle": float(x[33])}
    return Solution(Model(params), State.from_mapping(st), n, schedule, name=name, meta=meta)


def _field(obj: Any, name: str, path: Path) -> Any:
    try:
        return getattr(obj, name)
    except AttributeError:
        raise SolutionFileError(f"{path}: field {name!r} missing") from None


def _template(m: dict[str, Any], path: Path) -> AnchorTemplate | None:
    if "gait_data" in m:
        g = m["gait_data"]
        t = np.atleast_1d(np.asarray(_field(g, "t_exp", path), dtype=float))
        return AnchorTemplate(
            timing=np.atleast_2d(np.asarray(_field(g, "ft_exp", path), dtype=float)),
            t=[t],
            force=[np.asarray(_field(g, "loading_force_mean", path), dtype=float)],
            force_sd=[np.asarray(_field(g, "loading_force_std", path), dtype=float)],
            timing_sd=np.atleast_2d(np.asarray(_field(g, "ft_std", path), dtype=float)),
            gait=str(m.get("gait_type", "")),
        )
    if "TransitionTemplate_Normalized" in m:
        g = m["TransitionTemplate_Normalized"]
        ts = [np.asarray(v, dtype=float) for v in np.atleast_1d(_field(g, "t_exp", path))]
        fs = [np.asarray(v, dtype=float) for v in np.atleast_1d(_field(g, "loading_force_exp", path))]
        return AnchorTemplate(timing=np.atleast_2d(np.asarray(_field(g, "ft_exp", path), dtype=float)), t=ts, force=fs)
    return None


@dataclass(frozen=True)
class Anchor:
    """An anchor file: the solution, the template it was fitted to, and the stored extras."""

    solution: Solution
    template: AnchorTemplate | None
    path: Path
    extras: dict[str, Any] = field(default_factory=dict)


def read_anchor(path: str | Path) -> Anchor:
    """Read one of the authors' ``.mat`` solution files (P3 single strides, P4 transitions)."""
    from scipy.io import loadmat

    path = Path(path)
    if not path.is_file():
        raise SolutionFileError(f"{path}: no such anchor-solution file")
    try:
        m = loadmat(path, squeeze_me=True, struct_as_record=False)
    except Exception as exc:  # scipy raises several types for non-MAT input
        raise SolutionFileError(f"{path}: not a readable MATLAB file ({exc})") from None
    if "X_accum" not in m:
        raise SolutionFileError(f"{path}: no 'X_accum' variable; not one of the authors' solution files")
    sol = solution_from_x_accum(np.asarray(m["X_accum"], dtype=float), name=path.stem)
    extras = {k: m[k] for k in ("R2", "SensitivityStudyData", "term_weights") if k in m}
    return Anchor(sol, _template(m, path), path, extras)


def load_anchor(path: str | Path) -> Solution:
    """The :class:`Solution` stored in an authors' ``.mat`` file."""
    return read_anchor(path).solution
