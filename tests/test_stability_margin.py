"""The stability-margin fit: the penalty's moduli and gradient, one short run, the forward check, the CLI."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sledmj.fit.cases import RESULTS_DIR
from sledmj.stability import floquet
from sledmj.stability.margin import RadiusPenalty, margin_fit
from sledmj.stability.optima import load_case_and_problem, spread
from sledmj.stability.verify import forward_check

CASE = "ind2-tranr"  # the committed gallop with the smallest spectral radius (1.27)


@pytest.fixture(scope="module")
def setup():
    case, sol, problem = load_case_and_problem(RESULTS_DIR / f"{CASE}.json")
    return case, sol, problem, RadiusPenalty(problem)


def test_the_penalty_moduli_are_the_floquet_multipliers(setup):
    _, sol, problem, pen = setup
    f = floquet(sol.model, sol.state0)
    m = pen.moduli(problem.x0())
    ref = sorted((abs(z) for k, z in enumerate(f.multipliers) if k != f.neutral), reverse=True)
    assert m is not None and m.size == 13
    np.testing.assert_allclose(m, ref, rtol=1e-7, atol=1e-9)
    assert pen.radius(problem.x0()) == pytest.approx(f.spectral_radius, rel=1e-7)


def test_the_schedule_does_not_enter_the_forward_stride(setup):
    """The event columns of the gradient are left out: perturbing an event entry leaves the moduli as they are."""
    _, _, problem, pen = setup
    x = problem.x0()
    events = [j for j, n in enumerate(problem.names) if n.startswith("event.")]
    assert events and set(pen.columns).isdisjoint(events) and pen.columns.size + len(events) == problem.n
    xp = x.copy()
    xp[events[0]] += 1e-3
    np.testing.assert_array_equal(pen.moduli(xp), pen.moduli(x))


def test_the_radius_gradient_against_central_differences_with_a_step_study(setup):
    """The penalty's forward differences (step 1e-6) against central differences at 1e-4 and 1e-5:
    the two central estimates agree with each other (the study) and with the forward one."""
    _, _, problem, pen = setup
    x = problem.x0()
    D = pen.moduli_jacobian(x)
    names = list(problem.names)
    for name in ("k", "state.dx", "k_swing_BL_0"):
        j = names.index(name)
        cent = []
        for h in (1e-4, 1e-5):
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            cent.append((pen.radius(xp) - pen.radius(xm)) / (2 * h))
        scale = max(abs(cent[1]), 1e-3)
        assert abs(cent[0] - cent[1]) / scale < 1e-3, name
        assert abs(D[0, j] - cent[1]) / scale < 1e-3, name


def test_the_hinge_is_off_below_the_target(setup):
    _, _, problem, pen = setup
    x = problem.x0()
    assert not np.any(pen.rows(x, 5.0, 100.0))
    assert not np.any(pen.rows_jacobian(x, 5.0, 100.0))
    r = pen.rows(x, 1.0, 100.0)
    assert r[0] == pytest.approx(10.0 * (pen.radius(x) - 1.0))


def test_a_short_margin_run_lowers_rho_on_a_periodic_orbit(setup):
    """Six LM iterations at target 1.2 (w_s 1000): the projected orbit is periodic and its radius
    has fallen below the start's 1.2689; the verdict agrees with perturbed forward runs."""
    case, sol, problem, _ = setup
    start = floquet(sol.model, sol.state0).spectral_radius
    pts = margin_fit(problem, problem.x0(), 1.2, weights=(1000.0,), max_iter=6, floors=case.check)
    p = pts[-1]
    assert p.scores["residual_norm"] <= 1e-6
    assert p.spectral_radius < start - 0.01
    assert not p.stable and p.forward["agrees"] and p.forward["verdict"] == "grows"
    assert p.monodromies > 28  # at least one gradient: one monodromy per column


def test_the_forward_check_catches_a_wrong_verdict(setup):
    """A monodromy scaled into the unit circle claims 'stable'; the forward runs still grow: disagreement."""
    _, sol, _, _ = setup
    f = floquet(sol.model, sol.state0)
    ok = forward_check(sol.model, f, strides=4)
    assert ok.agrees and ok.verdict == "grows" and ok.rate == pytest.approx(f.spectral_radius, rel=0.1)
    fake = replace(f, monodromy=0.5 * f.monodromy, stable=True, spectral_radius=0.5 * f.spectral_radius)
    bad = forward_check(sol.model, fake, strides=4)
    assert not bad.agrees and bad.linear_error > 0.5


def test_spread_keeps_the_near_equal_periodic_records():
    def rec(r2w, rho, res=1e-9):
        return {"scores": {"R2_w": r2w, "residual_norm": res}, "spectral_radius": rho, "stable": rho < 1,
                "forward": {"agrees": True}}

    s = spread([rec(0.99, 2.0), rec(0.987, 1.5), rec(0.97, 0.8), rec(0.995, 3.0, res=1e-3)])
    assert s["periodic"] == 3 and s["near_equal"] == 2
    assert s["rho_min"] == 1.5 and s["rho_max"] == 2.0 and not s["any_stable"]


def test_margin_command_line(tmp_path, capsys):
    from sledmj.cli.stability import main

    out = tmp_path / "m.json"
    rc = main(["margin", "--solution", str(RESULTS_DIR / f"{CASE}.json"), "--targets", "1.3", "--weights", "10",
               "--max-iter", "1", "--out", str(out), "--json", "--quiet"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc == json.loads(out.read_text())
    assert doc["case"] == CASE and doc["start"]["forward"]["agrees"]
    (row,) = doc["targets"]
    assert row["target"] == 1.3 and row["result"]["reached"] and row["result"]["all_floors"]
    from sledmj.reports.stability import margin_lines

    text = "\n".join(margin_lines([doc]))
    assert f"| {CASE} | committed | 1.269 |" in text and f"| {CASE} | 1.3 (10) |" in text
    assert "the perturbed runs grow on 2 of the 2 unstable ones" in text  # the start and the one run
    # the text summary (no --json), and a missing value in it (a point without a verdict)
    from sledmj.cli.stability import _num

    assert main(["margin", "--solution", str(RESULTS_DIR / f"{CASE}.json"), "--targets", "1.3", "--weights", "10",
                 "--max-iter", "1", "--quiet"]) == 0
    assert "target 1.3: rho 1.26" in capsys.readouterr().out and _num(None, ".4f") == "n/a"
    # an existing --out is not replaced without --overwrite; bad input is one line, exit 2
    for argv, msg in ((["--out", str(out)], "exists"), (["--targets", "0"], "--targets"),
                      (["--case", "ind1-rotl-tranl"], "single-stride")):
        rc = main(["margin", "--solution", str(RESULTS_DIR / f"{CASE}.json"), "--quiet", *argv])
        err = capsys.readouterr().err
        assert rc == 2 and err.startswith("error:") and msg in err and "Traceback" not in err, argv


def test_the_volume_bound_is_a_lower_bound_on_rho(setup):
    from sledmj.stability.margin import volume

    prod, bound = volume(np.array([2.0, 1.0, -0.5, 0.25j, 0.0]))
    assert prod == pytest.approx(0.25) and bound == pytest.approx(0.25 ** (1 / 3))
    _, sol, _, _ = setup
    f = floquet(sol.model, sol.state0)
    prod, bound = volume(f.multipliers)
    # four zero multipliers (the massless legs' swing state is forgotten at touchdown): 10 non-zero
    assert int(np.sum(np.abs(f.multipliers) > 1e-8)) == 10
    assert 1.0 < bound <= f.spectral_radius


STABILITY_DIR = Path(__file__).resolve().parents[1] / "fitting" / "stability"


@pytest.mark.parametrize("name", ["ind2-tranr", "ind1-rotl"])
def test_committed_margin_points_resimulate_to_their_verdicts(name):
    """The committed experiment (fitting/stability): its lowest-rho point with the floors met and its
    lowest-rho point overall re-simulate to their scores and spectral radius, and perturbed forward
    runs confirm them."""
    from sledmj.stability.optima import record_solution

    path = STABILITY_DIR / f"{name}.json"
    assert path.is_file(), f"{path} is missing: python -m sledmj.stability margin --solution fitting/results/{name}.json ..."
    doc = json.loads(path.read_text())
    pts = [r for t in doc["targets"] for r in t["runs"] if r["spectral_radius"] is not None
           and r["scores"]["residual_norm"] <= 1e-6]
    picks = [min((p for p in pts if p["all_floors"]), key=lambda p: p["spectral_radius"]),
             min(pts, key=lambda p: p["spectral_radius"])]
    for rec in picks:
        _, sol, problem = record_solution(doc, rec)
        ev = problem.evaluate(problem.x0() * 0 + np.asarray(rec["x"]))
        for k in ("R2_T", "R2_F", "R2_D"):
            assert getattr(ev.scores, k) == pytest.approx(rec["scores"][k], abs=1e-6), k
        f = floquet(sol.model, sol.state0)
        assert f.spectral_radius == pytest.approx(rec["spectral_radius"], rel=1e-6)
        assert not f.stable and f.fixed_point_error < 1e-6
        fc = forward_check(sol.model, f)
        assert fc.agrees and fc.verdict == "grows", fc
