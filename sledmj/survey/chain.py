"""The start of a long window grown from the shorter-window fit at its first stride (``--start grow``).

A window of ``n > 3`` strides from one steady gait fit (``--start gait``) must move every stride
after the first to its own recorded gait in one fit; through a transition-rich stretch (seven
gait changes in eight strides) that fit ran out of its evaluations far from the recorded
footfalls (``docs/survey.md`` section 5.5). Chaining the two-stride fits of the same strides
into one start fails too: their shared parameters (leg, tugline, load) differ from window to
window, so the chained strides do not join (the start's simulation breaks down at the third
join). So a long window grows instead: it starts from the committed fit of the shorter window
(``m < n`` strides) that starts at the same stride, and :func:`sledmj.survey.task.fit_window`
adds one stride at a time, refitting the whole window after each, until it holds all ``n`` (each
stage is in the result's ``stages``). The added stride starts from whichever of these candidates
gives the lowest cost of the longer window at the start (one simulation each): the last stride
repeated (:func:`sledmj.survey.start.extend`); that stride of the shorter survey's windows that
hold it (its schedule row and swing stiffnesses: as the middle stride of the window starting one
stride before it, as the last of the one two before, as the first of its own); the committed
steady fit of its recorded gait. A repeat alone breaks down where the stride before is a
transition stride (its end is not its start): the repeated stride's legs meet the ground at the
wrong angles and its simulation fails (section 5.5).

The shorter fits started every window, changes and controls alike, from its boundary's steady
gait fit (``Delta k_swing = 0``), and each added stride starts as a repeat of the one before
(``Delta k = 0`` at its new boundary), so the long windows' changes and controls still start alike.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from sledmj.errors import SledmjError


class ChainError(SledmjError, ValueError):
    """A long window's grown start lacks its shorter-window result (names the file)."""


def shorter_key(key: str, first: int, m: int) -> str:
    """The key of the ``m``-stride window starting at ``first`` of the recording of window ``key``."""
    slug = key.rsplit("-w", 1)[0]
    return f"{slug}-w{m}-s{first:03d}"


def _read(path: Path, key: str) -> dict[str, Any]:
    try:
        res = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ChainError(f"--start grow: no readable result {path} ({type(exc).__name__})") from None
    if res.get("key") != key or "solution" not in res:
        raise ChainError(f"--start grow: {path} is not the result {key}")
    return res


def _candidate(sol, stride: int, how: str) -> dict[str, Any]:
    from sledmj.model import LEGS
    from sledmj.model.parameters import k_swing_name

    return {"row": sol.schedule.as_array()[stride].tolist(),
            "k_swing": {leg: sol.model.params[k_swing_name(leg, stride)].value for leg in LEGS}, "how": how}


def extension_candidates(window, folder: str | Path, catalog=None, have: int = 2) -> dict[str, list[dict[str, Any]]]:
    """Per added stride ``m`` (``have .. n - 1``, as a string key), the candidates of the module
    docstring other than the repeat: ``{"row": schedule row, "k_swing": {leg: value}, "how": ...}``."""
    from sledmj.io.solution import load_solution
    from sledmj.survey.start import solution_from_json as _solution_from_json

    folder = Path(folder)
    i, n = window.first_stride, window.n_strides
    out: dict[str, list[dict[str, Any]]] = {}
    cache: dict[str, Any] = {}
    files = {p.stem: p for p in folder.glob("*.json")}
    for m in range(have, n):
        cands = []
        for j_off in (1, 2, 0):  # stride m as the middle, the last, the first stride of a shorter window
            for mm in range(n - 1, 1, -1):
                key = shorter_key(window.key, i + m - j_off, mm)
                if key not in files or j_off >= mm:
                    continue
                if key not in cache:
                    try:
                        cache[key] = _solution_from_json(_read(files[key], key)["solution"])
                    except ChainError:
                        cache[key] = None
                if cache[key] is not None:
                    cands.append(_candidate(cache[key], j_off, f"stride {j_off} of {key}"))
                break
        gait = window.gaits[m]
        if catalog is not None and gait in catalog.gaits:
            if gait not in cache:
                cache[gait] = load_solution(catalog.gaits[gait])
            cands.append(_candidate(cache[gait], 0, f"steady {gait} fit {catalog.gaits[gait].name}"))
        out[str(m)] = cands
    return out


def apply_candidate(sol, stride: int, cand: dict[str, Any]):
    """``sol`` with stride ``stride``'s schedule row and swing stiffnesses set from ``cand``."""
    import numpy as np

    from sledmj.io.solution import Solution
    from sledmj.model import Model, Schedule
    from sledmj.model.parameters import k_swing_name

    table = sol.schedule.as_array().copy()
    table[stride] = np.asarray(cand["row"], dtype=float)
    params = sol.model.params
    for leg, v in cand["k_swing"].items():
        name = k_swing_name(leg, stride)
        p = params[name]
        params = params.set(name, value=float(v), min=min(p.min, float(v)), max=max(p.max, float(v)))
    return Solution(Model(params, sol.model.options), sol.state0, sol.n_strides, Schedule.from_array(table),
                    name=sol.name)


def grow_start(window, folder: str | Path):
    """``(solution, how, path)``: the fitted solution of the longest shorter window (``2 <= m < n``
    strides) starting at ``window``'s first stride found in ``folder``; ``fit_window`` grows it."""
    from sledmj.survey.start import solution_from_json as _solution_from_json

    folder = Path(folder)
    n, i = window.n_strides, window.first_stride
    for m in range(n - 1, 1, -1):
        key = shorter_key(window.key, i, m)
        p = folder / f"{key}.json"
        if p.is_file():
            res = _read(p, key)
            return _solution_from_json(res["solution"]), f"grown from {key} (R2_w {res.get('R2_w')})", str(p)
    raise ChainError(f"--start grow: no shorter-window result for stride {i} in {folder} "
                     f"(expected {shorter_key(window.key, i, n - 1)}.json or shorter; run the survey with a "
                     f"shorter --window into that folder first)")
