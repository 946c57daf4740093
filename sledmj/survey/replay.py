"""Why a window's event-driven re-simulation does not give the recorded gaits (``fitted_gaits``).

Each survey result holds its fitted solution (prescribed mode: parameters, apex state and the
schedule of events the fit chose), the gaits of that prescribed run (``prescribed_gaits``) and
the gaits of the same solution re-simulated in the event-driven (forward) mode, where the
events are found, not prescribed (``fitted_gaits``). A window whose ``fitted_gaits`` differ from
the recorded ``gaits`` is one of four things, told apart by :func:`replay` from the result alone
(no recording needed):

* ``reproduced``: the forward gaits are the recorded ones;
* ``fit_in_another_gait``: the *fit's own schedule* already has another gait in some stride (its
  touchdowns in another order than the recorded gait's, :attr:`Replay.swaps`): the cost traded
  the touchdown-order term (a soft penalty) against the others, and the forward run only
  replays that schedule (:attr:`Replay.event_error` then says how closely);
* ``forward_departs``: the schedule has the recorded gaits, the forward run takes other events
  (:attr:`Replay.departure`: the first event off the schedule by more than
  :data:`sledmj.validation.compare.EVENT_TARGET` of a stride; :attr:`Replay.cause`: the first
  rule of :func:`sledmj.validation.results.physical_cause` the solution breaks);
* ``forward_incomplete``: the forward run does not complete the window's strides.

``python -m sledmj.survey.replay FOLDER [--json]`` prints the counts of a survey folder and one
line per window that is not ``reproduced`` (docs/survey.md, section 5.8).
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from sledmj.data.gaits import TOUCHDOWN_ORDERS
from sledmj.model.layout import N_EVENTS, T_STRIDE, TIMING_TD
from sledmj.model.legs import EVENT_NAMES, LEG_TO_LIMB, LIMBS
from sledmj.model.schedule import Schedule
from sledmj.fit.admissibility import ADMISSIBILITY_SAMPLES
from sledmj.validation.results import GROUND_TOLERANCE, SCAN_SAMPLES

VERDICTS = ("reproduced", "fit_in_another_gait", "forward_departs", "forward_incomplete")
#: A survey folder's window results (``<key>-sNNN.json``; not its ``.error.json`` or profile files).
WINDOW_FILES = "*-s[0-9][0-9][0-9].json"

#: The touchdown order (first to land first) of each gallop, anatomical limbs.
ORDER_OF_GAIT: dict[str, tuple[str, ...]] = {g: o for o, g in TOUCHDOWN_ORDERS.items()}


@dataclass(frozen=True)
class Swap:
    """Two touchdowns of one stride, consecutive in the recorded gait's order (``first`` lands
    before ``second``), that the prescribed run has the other way round or closer than 0:
    ``gap = t_second - t_first`` in stride fractions (negative: swapped)."""

    stride: int
    first: str
    second: str
    gap: float


@dataclass(frozen=True)
class Replay:
    """The forward re-simulation of one window's fit, against its schedule and the recorded gaits.

    ``stride``: the first stride whose forward gait differs from the recorded one (None if
    none). ``swaps``: in that stride, the prescribed touchdown pairs out of the recorded order.
    ``event_error``: the largest ``|forward event - scheduled event| / T`` (stride fractions) over
    the strides the forward run completed (None if it completed none). ``departure``: the first
    forward event (in time) off its scheduled time by more than ``EVENT_TARGET``: ``{"stride",
    "event" (anatomical, e.g. ``LH_TD``; ``T`` the stride's end), "scheduled", "forward"}`` in
    stride fractions. ``cause``: :func:`~sledmj.validation.results.physical_cause` of the
    solution ("" where the forward run replays the schedule within ``EVENT_TARGET``).
    """

    key: str
    verdict: str
    recorded: tuple[str, ...]
    prescribed: tuple[str, ...]
    forward: tuple[str, ...]
    stride: int | None
    swaps: tuple[Swap, ...]
    event_error: float | None
    departure: dict[str, Any] | None
    cause: str
    forward_message: str

    def line(self) -> str:
        """One line for a listing."""
        head = f"{self.key}: {'-'.join(self.recorded)} recorded, {'-'.join(self.prescribed)} fitted, " \
               f"{'-'.join(self.forward) or 'incomplete'} forward: {self.verdict}"
        bits = []
        if self.swaps:
            bits.append(", ".join(f"stride {s.stride} {s.first}->{s.second} gap {s.gap:+.3f}" for s in self.swaps))
        if self.event_error is not None:
            bits.append(f"forward events within {self.event_error:.1e} of a stride of the schedule")
        if self.departure:
            d = self.departure
            bits.append(f"first departure stride {d['stride']} {d['event']} (scheduled {d['scheduled']:.3f}, "
                        f"forward {d['forward']:.3f})")
        if self.cause:
            bits.append(self.cause)
        if self.verdict == "forward_incomplete":
            bits.append(self.forward_message)
        return head + ("; " + "; ".join(bits) if bits else "")


def swaps_against(gait: str, timing: np.ndarray, stride: int = 0) -> tuple[Swap, ...]:
    """The touchdown pairs of one stride's anatomical ``timing`` vector (stride fractions) that are
    out of ``gait``'s order: consecutive pairs of :data:`ORDER_OF_GAIT` whose gap is not positive,
    phases taken mod 1 from the stride's start (the order :func:`~sledmj.data.gaits.gait_of_timing`
    and the fit's touchdown-order term use; an unknown gait, e.g. ``other``: none)."""
    order = ORDER_OF_GAIT.get(gait)
    if order is None:
        return ()
    # touchdown phases from the stride's start (its apex), as the gait label and the order term take them
    td = {limb: float(np.mod(timing[TIMING_TD[j]], 1.0)) for j, limb in enumerate(LIMBS)}
    out = []
    for a, b in zip(order[:-1], order[1:]):
        gap = td[b] - td[a]
        if gap <= 0:
            out.append(Swap(stride, a, b, gap))
    return tuple(out)


def _event_deviation(fwd_events: np.ndarray, sched_events: np.ndarray, T: np.ndarray) -> np.ndarray:
    """``(strides x 9)`` deviations in stride fractions: each event's wrapped time, and ``T``."""
    wrapped = np.mod(sched_events, T[:, None])
    d = np.abs(np.mod(fwd_events[:, :N_EVENTS] - wrapped + T[:, None] / 2, T[:, None]) - T[:, None] / 2) / T[:, None]
    return np.column_stack([d, np.abs(fwd_events[:, T_STRIDE] - T) / T])


def replay(result: dict[str, Any], *, with_cause: bool = True) -> Replay:
    """Re-simulate a survey window's fitted solution forward and say why its gaits are what they
    are (module docstring). ``with_cause``: also run
    :func:`~sledmj.validation.results.physical_cause` (a foot-height scan; off for speed)."""
    from sledmj.data.gaits import gait_of_timing
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.survey.start import solution_from_json
    from sledmj.validation.compare import EVENT_TARGET
    from sledmj.validation.results import physical_cause

    sol = solution_from_json(result["solution"])
    n = sol.n_strides
    recorded = tuple(result["gaits"][:n])
    sched = sol.schedule
    prescribed = tuple(gait_of_timing(t) for t in sched.normalised_timing())
    try:
        tr = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, n)
        ev = tr.events[: tr.n_strides]
        done = int(np.sum(np.all(np.isfinite(ev), axis=1)))
        message = tr.message
    except (ValueError, ZeroDivisionError, FloatingPointError) as exc:
        ev, done, message = np.zeros((0, N_EVENTS + 1)), 0, f"{type(exc).__name__}: {exc}"
    T = sched.durations
    forward: tuple[str, ...] = ()
    event_error, departure = None, None
    if done:
        fwd = ev[:done]
        forward = tuple(gait_of_timing(t) for t in Schedule(fwd[:, :N_EVENTS], fwd[:, T_STRIDE]).normalised_timing())
        dev = _event_deviation(fwd, sched.events[:done], T[:done])
        event_error = float(dev.max())
        off = np.argwhere(dev > EVENT_TARGET)
        if off.size:
            # the earliest in time of the events off the schedule
            times = np.column_stack([np.mod(sched.events[:done], T[:done, None]), T[:done]]) + \
                np.concatenate([[0.0], np.cumsum(T[:done])[:-1]])[:, None]
            k, j = min(off, key=lambda kj: times[kj[0], kj[1]])
            name = "T" if j == T_STRIDE else _anat_event(int(j))
            sched_frac = 1.0 if j == T_STRIDE else float(np.mod(sched.events[k, j], T[k]) / T[k])
            fwd_frac = float(fwd[k, T_STRIDE] / T[k]) if j == T_STRIDE else float(np.mod(fwd[k, j], fwd[k, T_STRIDE]) / fwd[k, T_STRIDE])
            departure = {"stride": int(k), "event": name, "scheduled": sched_frac, "forward": fwd_frac}
    if done < n:
        forward = ()
        stride_incomplete = done
    if forward == recorded:
        verdict, stride = "reproduced", None
    else:
        diff = [k for k in range(n) if k >= len(forward) or forward[k] != recorded[k]]
        stride = diff[0] if diff else None
        bad_fit = [k for k in range(n) if prescribed[k] != recorded[k]]
        if bad_fit and (stride is None or bad_fit[0] <= stride):
            verdict, stride = "fit_in_another_gait", bad_fit[0]
        elif done < n:
            verdict, stride = "forward_incomplete", stride_incomplete
        else:
            verdict = "forward_departs"
    swaps = () if stride is None else swaps_against(recorded[stride], sched.normalised_timing()[stride], stride)
    cause = physical_cause(sol) if with_cause and verdict != "reproduced" else ""
    return Replay(str(result.get("key", sol.name)), verdict, recorded, prescribed, forward, stride, swaps,
                  event_error, departure, cause, "" if done == n else f"{message} ({done} of {n} strides)")


def grazing(solution, samples: int = SCAN_SAMPLES, fit_samples: int = ADMISSIBILITY_SAMPLES) -> list[dict[str, Any]]:
    """The swing runs of the prescribed run of ``solution`` whose foot re-emerges (ahead of its
    hip and above the ground: the forward mode arms its contact) and then dips below the ground
    before its touchdown, as :func:`~sledmj.validation.results.foot_below_ground` scans them
    (``samples`` a stride), and whether the fit's admissibility samples (``fit_samples`` a stride
    at the midpoints, :func:`sledmj.fit.admissibility.sample_times`) see the re-emergence before
    the dip. Each: ``{"limb", "touchdown" (absolute time), "armed_from", "armed_for"
    (time the foot is ahead and above before the dip), "height_armed" (its highest there),
    "depth" (deepest below the ground after), "fit_armed" (a fit sample ahead and above before
    the deepest point)}``, model units."""
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.fit.admissibility import sample_times
    from sledmj.model.kinematics import Geometry, foot_heights
    from sledmj.model.layout import ALPHA, PITCH
    from sledmj.model.legs import LEGS

    tr = AnalyticEngine(dense=True).simulate(solution.model, solution.state0, solution.n_strides, solution.schedule)
    n = int(np.sum(np.isfinite(tr.events[:, T_STRIDE])))
    if n == 0:
        return []
    geom = Geometry.of(solution.model)
    t_end = tr.stride_start[n - 1] + tr.events[n - 1, T_STRIDE]
    ts = [np.linspace(0.0, t_end, samples * n), sample_times(tr, n, fit_samples)]
    scans = []
    for t in ts:
        y = tr.sample(t)
        scans.append((t, foot_heights(y, geom), np.column_stack([y[:, PITCH] + y[:, ALPHA[i]] for i in range(4)])))
    out = []
    for leg in range(4):
        prev_lo = 0.0
        for k in range(n):
            td = tr.stride_start[k] + tr.events[k, 2 * leg]
            lo = tr.stride_start[k] + tr.events[k, 2 * leg + 1]
            lo = lo if lo > td else lo + tr.events[k, T_STRIDE]
            t, h, psi = scans[0]
            sw = (t >= prev_lo) & (t < td)
            run_lo, prev_lo = prev_lo, lo
            idx = np.flatnonzero(sw)
            ahead = (psi[idx, leg] > 0) & (h[idx, leg] > 0)
            if not ahead.any():
                continue
            first = idx[int(np.argmax(ahead))]
            after = idx[idx > first]
            if not after.size or h[after, leg].min() >= -GROUND_TOLERANCE:
                continue
            j = after[int(np.argmin(h[after, leg]))]
            before = idx[(idx >= first) & (idx < j) & (psi[idx, leg] > 0) & (h[idx, leg] > 0)]
            tf, hf, pf = scans[1]
            fs = (tf >= run_lo) & (tf < t[j])
            out.append({"limb": LEG_TO_LIMB[LEGS[leg]], "stride": k, "touchdown": float(td),
                        "armed_from": float(t[first]), "armed_for": float(t[before[-1]] - t[first]) if before.size else 0.0,
                        "height_armed": float(h[before, leg].max()) if before.size else 0.0,
                        "depth": float(-h[j, leg]), "deepest_at": float(t[j]),
                        "fit_armed": bool(np.any(fs & (pf[:, leg] > 0) & (hf[:, leg] > 0)))})
    return out


def touchdown_phases(result: dict[str, Any], recording=None) -> list[dict[str, Any]]:
    """Per stride, the recorded (``recording``: a :class:`~sledmj.data.recording.Recording`, the
    window's target; None: left out) and the fitted schedule's touchdown phases
    ``{limb: fraction}`` (mod 1, from the stride's start), as the gait label takes them."""
    from sledmj.survey.start import solution_from_json
    from sledmj.survey.windows import windows

    sol = solution_from_json(result["solution"])
    fitted = sol.schedule.normalised_timing()
    rec = None
    if recording is not None:
        w = {x.key: x for x in windows(recording, len(result["strides"])).windows}[result["key"]]
        rec = w.target().timing
    out = []
    for k in range(sol.n_strides):
        row = {"stride": k, "fitted": {m: float(np.mod(fitted[k, TIMING_TD[j]], 1.0)) for j, m in enumerate(LIMBS)}}
        if rec is not None:
            row["recorded"] = {m: float(np.mod(rec[k, TIMING_TD[j]], 1.0)) for j, m in enumerate(LIMBS)}
        out.append(row)
    return out


def _anat_event(j: int) -> str:
    leg, e = EVENT_NAMES[j].split("_")
    return f"{LEG_TO_LIMB[leg]}_{e}"


def replay_folder(folder: str | Path, *, with_cause: bool = True) -> list[Replay]:
    """:func:`replay` of every window result ``<folder>/<key>-sNNN.json`` (the key names the recording and the
    window length, not the folder: a folder may be named as its user likes)."""
    folder = Path(folder)
    files = sorted(folder.glob(WINDOW_FILES))
    if not files:
        raise FileNotFoundError(f"{folder}: no survey window results ({WINDOW_FILES})")
    return [replay(json.loads(p.read_text()), with_cause=with_cause) for p in files]


def counts(replays: Sequence[Replay]) -> dict[str, Any]:
    """Windows per verdict, per first differing stride, and the swapped pairs of the fits in another gait."""
    by = collections.Counter(r.verdict for r in replays)
    stride = collections.Counter((r.verdict, r.stride) for r in replays if r.verdict != "reproduced")
    pairs = collections.Counter(f"{s.first}->{s.second}" for r in replays if r.verdict == "fit_in_another_gait"
                                for s in r.swaps)
    gaps = [s.gap for r in replays if r.verdict == "fit_in_another_gait" for s in r.swaps]
    replayed = [r.event_error for r in replays if r.verdict == "fit_in_another_gait" and r.event_error is not None
                and not r.departure]
    return {"windows": len(replays), **{v: by.get(v, 0) for v in VERDICTS},
            "by_stride": {f"{v} stride {k}": c for (v, k), c in sorted(stride.items(), key=lambda t: (t[0][0], t[0][1] or 0))},
            "swapped_pairs": dict(pairs),
            "swap_gap_range": [min(gaps), max(gaps)] if gaps else None,
            "fit_in_another_gait_replayed_within_target": len(replayed),
            "fit_in_another_gait_replay_error_max": max(replayed) if replayed else None}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sledmj.survey.replay", description=__doc__.split("\n")[0])
    ap.add_argument("folder", help="a survey folder (its window results <key>-sNNN.json)")
    ap.add_argument("--json", action="store_true", help="print the counts and every window as JSON")
    ap.add_argument("--no-cause", action="store_true", help="skip physical_cause (its foot-height scan)")
    ap.add_argument("--phases", metavar="S,S", help="print the touchdown phases of these windows (e.g. s004,s024), "
                    "the recorded ones from the recording in $SLEDMJ_DATA, instead of the listing")
    ap.add_argument("--grazing", action="store_true", help="count the fits with a grazing swing (grazing()) instead")
    a = ap.parse_args(argv)
    if a.grazing:
        from sledmj.survey.start import solution_from_json

        folder = Path(a.folder)
        files = sorted(folder.glob(WINDOW_FILES))
        found = {p.stem.rsplit("-", 1)[1]: grazing(solution_from_json(json.loads(p.read_text())["solution"])) for p in files}
        found = {k: g for k, g in found.items() if g}
        print(json.dumps({"windows": len(files), "with_grazing_swing": len(found),
                          "unseen_by_fit_samples": sum(all(not x["fit_armed"] for x in g) for g in found.values()),
                          "swings": found}, indent=1))
        return 0
    if a.phases:
        from sledmj.cli.common import load_recording_arg

        folder = Path(a.folder)
        for tag in a.phases.split(","):
            p = folder / f"{folder.name}-{tag.strip()}.json"
            if not p.is_file():
                print(f"error: {p}: no such window result", file=sys.stderr)
                return 2
            res = json.loads(p.read_text())
            rec = load_recording_arg(res["file"], argparse.Namespace(data=None, rate_hz=None, mass_kg=None,
                                                                    l0_m=None, limbs=None))
            for row in touchdown_phases(res, rec):
                print(tag, json.dumps(row))
        return 0
    try:
        reps = replay_folder(a.folder, with_cause=not a.no_cause)
    except (FileNotFoundError, KeyError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    c = counts(reps)
    if a.json:
        print(json.dumps({"counts": c, "windows": [asdict(r) for r in reps]}, indent=1, default=float))
        return 0
    for r in reps:
        if r.verdict != "reproduced":
            print(r.line())
    print(json.dumps(c, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
