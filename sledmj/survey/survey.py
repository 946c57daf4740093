"""A recording's survey, end to end: windows -> starts -> Dask tasks -> result files -> summary.

:func:`survey` is what ``python -m sledmj.survey`` runs (:mod:`sledmj.cli.survey`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from sledmj.data.recording import Recording
from sledmj.survey.run import SurveyRun, result_file, run_survey
from sledmj.survey.start import catalog, start_for
from sledmj.survey.stats import summarise
from sledmj.survey.task import LIMBS, SurveySettings
from sledmj.survey.windows import Window, windows

#: The keys of one ``windows`` entry of the ``--json`` output (the issue's list, plus a few).
ENTRY_KEYS = ("key", "first_stride", "strides", "gaits", "boundary_stride", "transition", "fitted_gaits", "R2_T",
              "R2_F", "R2_D", "R2_w", "residual_norm", "delta_k_swing", "delta_k_swing_ci", "identifiable",
              "seconds", "stop")


@dataclass
class SurveyOutput:
    windows: list[dict[str, Any]]
    summary: dict[str, Any]
    run: SurveyRun
    skipped_windows: tuple[tuple[int, str], ...]
    seconds: float

    def to_json(self) -> dict[str, Any]:
        return {"windows": self.windows, "summary": self.summary, "scheduler": self.run.scheduler,
                "seconds": self.seconds, "ran": len(self.run.ran), "already_done": len(self.run.skipped),
                "failed": self.run.failed,
                "left_out": [{"first_stride": i, "reason": r} for i, r in self.skipped_windows]}


def entry(res: dict[str, Any], out: Path) -> dict[str, Any]:
    """One ``windows`` entry of the ``--json`` output from a window's result."""
    e = {k: res.get(k) for k in ENTRY_KEYS}
    ident = res.get("identifiable", {})
    e["identifiable"] = {k: ident.get(f"delta_k_swing_{k}") for k in LIMBS} | {
        "hind_pair": ident.get("hind_pair"), "fore_pair": ident.get("fore_pair"),
        "parameters": sorted(n for n, v in ident.items() if v and not n.startswith(("delta_k_swing_", "hind", "fore")))}
    e["result"] = str(result_file(out, res["key"]))
    return e


def survey(recording: Recording, out: str | Path, *, length: int = 2, select: tuple[int | None, int | None] | None = None,
           keep: Callable[[Window], bool] | None = None, scheduler: str | None = None, workers: int | None = None,
           settings: SurveySettings | None = None, results_dir: str | Path | None = None, policy: str = "gait",
           seed: int = 0, progress: bool = True, task=None, profiles: bool = False, profile_controls: int = 0,
           grow_from: str | Path | None = None) -> SurveyOutput:
    """Fit every window of ``recording`` (``length`` strides; ``select``: first strides ``A:B``;
    ``keep``: a further filter), write each result under ``out`` and summarise them all.

    ``policy``: ``"gait"``/``"matching"``/``"own"`` (:func:`sledmj.survey.start.start_for`) or ``"grow"``
    (:func:`sledmj.survey.chain.grow_start`, from the shorter-window results in ``grow_from``)."""
    from sledmj import config

    t0 = time.perf_counter()
    out = Path(out)
    ws = windows(recording, length, select=select)
    chosen = [w for w in ws.windows if keep is None or keep(w)]
    cat = catalog(recording.path.name, results_dir or config.folder("results", check=False))
    st = settings or SurveySettings()
    jobs = []
    if policy == "grow" and grow_from is None:
        raise ValueError("start policy 'grow' needs the folder of the shorter-window results (grow_from)")
    for w in chosen:
        if policy == "grow":
            from sledmj.survey.chain import extension_candidates, grow_start

            sol, how, path = grow_start(w, grow_from)
            extra = {"extend": extension_candidates(w, grow_from, cat, have=sol.n_strides)}
        else:
            sol, how, path = start_for(w.gaits, cat, w.boundary, policy=policy)
            extra = {}
        jobs.append((w.key, w.to_json(), {"solution": sol.to_json_dict(), "how": how, "path": path, **extra}))
    run = run_survey(jobs, st.as_dict(), out, scheduler=scheduler, workers=workers, seed=seed, progress=progress,
                     task=task)
    results = [run.results[w.key] for w in chosen if w.key in run.results]
    summary = summarise(results, seed=seed)
    if profiles:
        summary["profiles"] = profile_changes(results, {w.key: w for w in chosen}, out, scheduler=scheduler,
                                              workers=workers, seed=seed, progress=progress,
                                              controls=profile_controls)
    return SurveyOutput([entry(r, out) for r in results], summary, run, ws.skipped, time.perf_counter() - t0)


def control_sample(results: list[dict[str, Any]], n: int, seed: int = 0) -> list[dict[str, Any]]:
    """A seeded sample of ``n`` usable same-gait windows, drawn in proportion from the control gaits
    of the three hypotheses (``RotL->RotL``, ``TranR->TranR``, ``TranL->TranL``) present."""
    import numpy as np

    from sledmj.survey.stats import usable

    pool = sorted((r for r in results if not r.get("change") and usable(r)[0]
                   and r["transition"] in ("RotL->RotL", "TranR->TranR", "TranL->TranL")), key=lambda r: r["key"])
    if n <= 0 or not pool:
        return []
    pick = np.random.default_rng(seed).choice(len(pool), size=min(n, len(pool)), replace=False)
    return [pool[i] for i in sorted(pick)]


def profile_changes(results: list[dict[str, Any]], by_key: dict[str, Window], out: Path, *, scheduler=None,
                    workers=None, seed: int = 0, progress: bool = True, controls: int = 0) -> dict[str, Any]:
    """Profiles (:mod:`sledmj.survey.profile`) of the pairs whose touchdown order swaps, for every
    usable gait-change window, and of both pairs for a seeded sample of ``controls`` usable
    same-gait windows (:func:`control_sample`), written to ``<out>/profiles/<key>-<pair>.json``
    (reruns skip them)."""
    from sledmj.survey.profile import profile_task, swapped_pairs
    from sledmj.survey.stats import usable

    jobs = []
    for r in results:
        if not r.get("change") or not usable(r)[0]:
            continue
        for pair in swapped_pairs(r["transition"]):
            k = f"{r['key']}-{pair}"
            jobs.append((k, by_key[r["key"]].to_json(), {"key": k, "pair": pair, "result": r}))
    for r in control_sample(results, controls, seed):
        for pair in ("hind", "fore"):
            k = f"{r['key']}-{pair}"
            jobs.append((k, by_key[r["key"]].to_json(), {"key": k, "pair": pair, "result": r}))
    run = run_survey(jobs, {}, out / "profiles", scheduler=scheduler, workers=workers, seed=seed,
                     progress=progress, task=profile_task)
    rows = []
    for k, _, _ in jobs:
        p = run.results.get(k)
        if p is None:
            continue
        iv = p.get("interval")
        rows.append({"key": k, "transition": p["transition"], "pair": p["pair"], "estimate": p["estimate"],
                     "interval": iv, "excludes_zero": iv is not None and (iv[0] > 0 or iv[1] < 0)})
    by_type: dict[str, dict[str, int]] = {}
    for r in rows:
        t = by_type.setdefault(f"{r['transition']} {r['pair']}", {"profiles": 0, "bounded": 0, "excludes_zero": 0})
        t["profiles"] += 1
        t["bounded"] += r["interval"] is not None
        t["excludes_zero"] += r["excludes_zero"]
    return {"windows": rows, "by_type": by_type, "failed": run.failed}
