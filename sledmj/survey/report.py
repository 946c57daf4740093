"""The survey's report: the summary as Markdown and its figures (files written atomically): the pair
contrasts along the recording (``delta_k_along.png``, here), the per-type distributions with their
intervals and the fitted parameters along the recording (:mod:`sledmj.reports.survey_figures`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sledmj.atomic import atomic_write, atomic_write_text


def _fmt(v: Any, spec: str = ".3g") -> str:
    return "n/a" if v is None else format(v, spec)


def markdown(doc: dict[str, Any]) -> str:
    s = doc["summary"]
    lines = ["# Survey", "", f"Windows: {len(doc['windows'])} (usable for the test: {s['usable']}); "
             f"scheduler {doc['scheduler']}; {doc['seconds']:.1f} s.", "", f"**The test:** {s['answer']}", "",
             f"Rule: {s['rule']}.", "", "## Hypotheses", "",
             "| | recording | type | pair | alternative | n (type, controls) | U | p | p (Holm) | median difference |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for h in s["hypotheses"]:
        lines.append(f"| {h['hypothesis']} | {h['recording']} | {h['transition']} | {h['pair']} | {h['alternative']} | "
                     f"{h['n'][0]}, {h['n'][1]} | {_fmt(h.get('U'))} | {_fmt(h.get('p'))} | {_fmt(h.get('p_holm'))} | "
                     f"{_fmt(h.get('median_difference'))} |")
    lines += ["", "## Per boundary type (point estimates; medians with 95 % bootstrap intervals)", "",
              "| recording | type | n | LH | LF | RF | RH | hind (LH-RH) | fore (LF-RF) |", "|---|---|---|---|---|---|---|---|---|"]
    for t in s["types"]:
        cell = lambda k: f"{_fmt(t[k]['median'])} [{_fmt(t[k]['ci'][0])}, {_fmt(t[k]['ci'][1])}]" if t[k]["ci"] else "n/a"  # noqa: E731
        lines.append(f"| {t['recording']} | {t['transition']} | {t['count']} | " + " | ".join(
            cell(f"median_{k}") for k in ("LH", "LF", "RF", "RH", "hind", "fore")) + " |")
    lines += ["", "## Windows left out of the test", ""]
    lines += [f"- {x['key']} ({x['transition']}): {x['reason']}" for x in s["left_out"]] or ["none"]
    return "\n".join(lines) + "\n"


def write_report(doc: dict[str, Any], folder: str | Path) -> list[Path]:
    """``survey.md``, ``delta_k_along.png``, ``delta_k_by_type.png`` and ``parameters_along.png`` in ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = [atomic_write_text(folder / "survey.md", markdown(doc))]
    ws = [w for w in doc["windows"] if w.get("R2_w") is not None]
    if ws:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 1, figsize=(12, 6), sharex=True)
        colours = {"RotL": "tab:blue", "TranR": "tab:orange", "RotR": "tab:green", "TranL": "tab:red"}
        for ax, pair in zip(axes, ("hind", "fore")):
            for w in ws:
                est = doc_estimates(w)
                if est is None:
                    continue
                v = est[pair]
                a, b = w["transition"].split("->")
                ax.plot(w["boundary_stride"], v, "o" if a != b else ".", color="k" if a != b else "0.6",
                        ms=6 if a != b else 4)
            ax.axhline(0, color="0.8", lw=0.8)
            ax.set_ylabel(f"{pair} contrast\n({'LH-RH' if pair == 'hind' else 'LF-RF'}) of Δk_swing")
        for w in ws:
            axes[1].axvspan(w["boundary_stride"] - 0.5, w["boundary_stride"] + 0.5, ymin=0, ymax=0.05,
                            color=colours.get(w["gaits"][w["boundary_stride"] - w["first_stride"]], "0.5"), lw=0)
        axes[1].set_xlabel("boundary (stride before it); ribbon: that stride's gait (" + ", ".join(
            f"{g} {c[4:]}" for g, c in colours.items()) + "); black: gait change, grey: same-gait control")
        fig.tight_layout()
        out.append(atomic_write(folder / "delta_k_along.png", lambda p: fig.savefig(p, dpi=120, format="png")))
        plt.close(fig)
        out += _more_figures(doc, folder)
    return out


def _more_figures(doc: dict[str, Any], folder: Path) -> list[Path]:
    """The per-type and parameters-along figures from the windows' result files."""
    import json

    from sledmj.reports.survey_figures import load_profiles, write

    results, dirs = [], []
    for w in doc["windows"]:
        try:
            results.append(json.loads(Path(w["result"]).read_text()))
        except (OSError, ValueError, KeyError):
            continue
        dirs.append(Path(w["result"]).parent)
    if not results:
        return []
    src = dirs[0]
    results.sort(key=lambda r: r["first_stride"])
    return write(results, folder, profiles=load_profiles(src), title=f"{results[0]['recording']}, {src.name}")


def doc_estimates(w: dict[str, Any]) -> dict[str, float] | None:
    """The pair contrasts of a ``windows`` entry, from its result file's point estimates."""
    import json

    try:
        res = json.loads(Path(w["result"]).read_text())
    except (OSError, ValueError, KeyError):
        return None
    from sledmj.survey.stats import contrasts

    return contrasts(res)
