"""Floquet stability at the apex section, checked against perturbed forward runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sledmj.io.solution import load_solution
from sledmj.model import State
from sledmj.stability import floquet
from sledmj.stability.floquet import (
    N_SECTION,
    ReturnMap,
    ReturnMapError,
    SECTION_COORDINATES,
    classify,
    event_order,
    from_section,
    monodromy_fd,
    section_projection,
    to_section,
)

RESULTS = Path(__file__).resolve().parents[1] / "fitting" / "results"


def _engine():
    from sledmj.engines.analytic import AnalyticEngine

    return AnalyticEngine(dense=False, rtol=1e-12, atol=1e-12)


@pytest.fixture(scope="module")
def rotl():
    sol = load_solution(RESULTS / "ind1-rotl.json")
    return sol, floquet(sol.model, sol.state0, method="fd", step=1e-5)


def test_section_coordinates_round_trip_and_drop_x_and_dz():
    rng = np.random.default_rng(0)
    y = rng.normal(size=16)
    s = to_section(y)
    assert len(SECTION_COORDINATES) == N_SECTION == 14
    assert "x" not in SECTION_COORDINATES and "dz" not in SECTION_COORDINATES
    back = from_section(s, x=y[0])
    keep = [i for i in range(16) if i != 3]
    np.testing.assert_allclose(back[keep], y[keep], atol=1e-15)
    C, E = section_projection()
    np.testing.assert_allclose(C @ y, s, atol=1e-14)
    np.testing.assert_allclose(C @ E, np.eye(N_SECTION), atol=0)


def test_the_return_map_is_translation_invariant(rotl):
    sol, _ = rotl
    eng = _engine()
    y = np.array(sol.state0.vector)
    a = eng.simulate(sol.model, State(y), 1)
    shifted = y.copy()
    shifted[0] += 3.7
    shifted[14] += 3.7
    b = eng.simulate(sol.model, State(shifted), 1)
    np.testing.assert_allclose(to_section(a.states[-1]), to_section(b.states[-1]), atol=1e-9)


def test_fd_monodromy_is_converged_in_the_step(rotl):
    sol, f = rotl
    pmap = ReturnMap(sol.model, _engine(), order=event_order(_engine().simulate(sol.model, sol.state0, 1).events[0]))
    M4 = monodromy_fd(pmap, f.section_point, step=1e-4)
    M6 = monodromy_fd(pmap, f.section_point, step=1e-6)
    scale = np.abs(f.monodromy).max()
    # truncation error falls as step^2 from 1e-4 to 1e-5; below that the two agree to rounding
    # (measured on the committed ind1-rotl, max |M| 16.3: 1.3e-5 at 1e-4, 1.2e-5 at 1e-6, where
    # rounding takes over; the exact monodromy is within 3.2e-6 of the 1e-5 differences)
    assert np.abs(M4 - f.monodromy).max() / scale < 1e-3
    assert np.abs(M6 - f.monodromy).max() / scale < 3e-5


def test_linearisation_predicts_perturbed_forward_runs(rotl):
    """n strides of a perturbed apex state grow as M^n predicts: the verdict 'unstable' is physical."""
    sol, f = rotl
    pmap = ReturnMap(sol.model, _engine())
    w, V = np.linalg.eig(f.monodromy)
    v = V[:, np.argmax(np.abs(w))].real
    v /= np.linalg.norm(v)
    eps = 1e-7
    s0 = f.section_point
    a, b = s0.copy(), s0 + eps * v
    pred = v.copy()
    for n in range(1, 5):
        a, b = pmap(a), pmap(b)
        pred = f.monodromy @ pred
        grown = (b - a) / eps
        assert np.linalg.norm(grown - pred) / np.linalg.norm(pred) < 1e-2, n
    assert np.linalg.norm(grown) > 5.0  # four strides at |lambda| 2.8 (a rotating complex pair): it has grown


def test_the_neutral_multiplier_is_a_family_of_periodic_orbits(rotl):
    """Along the eigenvector of the multiplier +1 the stride stays periodic to second order."""
    sol, f = rotl
    assert f.neutral >= 0 and abs(f.multipliers[f.neutral] - 1.0) < 1e-6
    w, V = np.linalg.eig(f.monodromy)
    v = V[:, np.argmin(np.abs(w - 1.0))].real
    v /= np.linalg.norm(v)
    pmap = ReturnMap(sol.model, _engine())
    s0 = f.section_point
    base = np.linalg.norm(pmap(s0) - s0)
    for eps in (1e-4, 1e-5):
        drift = np.linalg.norm(pmap(s0 + eps * v) - (s0 + eps * v))
        assert drift < 50 * eps**2 + 10 * base, eps


def test_committed_single_stride_gallops_are_unstable_passive_orbits():
    """Every committed single-stride fit (both dogs): a multiplier outside the unit circle."""
    for case in ("ind1-rotl", "ind1-rotr", "ind1-tranl", "ind1-tranr", "ind2-rotl", "ind2-tranr"):
        sol = load_solution(RESULTS / f"{case}.json")
        f = floquet(sol.model, sol.state0)
        assert f.fixed_point_error < 1e-6, case
        assert f.neutral >= 0, case
        assert f.spectral_radius > 1.0 and not f.stable, case


def test_classify_on_a_known_matrix():
    M = np.diag([0.5, 1.0, -1.2, 0.1])
    mult, neutral, rho = classify(M)
    assert mult[0] == -1.2 and mult[neutral] == 1.0 and rho == pytest.approx(1.2)
    mult, neutral, rho = classify(np.diag([0.5, 0.9]))
    assert neutral == -1 and rho == pytest.approx(0.9)


def test_a_reordered_perturbation_is_refused(rotl):
    sol, f = rotl
    pmap = ReturnMap(sol.model, _engine(), order=tuple(reversed(range(8))))
    with pytest.raises(ReturnMapError, match="footfall order"):
        pmap(f.section_point)


def test_command_line_json_and_plot(tmp_path):
    import json
    import subprocess
    import sys

    png = tmp_path / "m.png"
    r = subprocess.run([sys.executable, "-m", "sledmj.stability", "--solution", str(RESULTS / "ind2-tranr.json"),
                        "--method", "fd", "--json", "--plot", str(png)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ("multipliers", "spectral_radius", "stable", "coordinates", "monodromy", "seconds"):
        assert key in d
    assert len(d["multipliers"]) == 14 and all(len(z) == 2 for z in d["multipliers"])
    assert d["coordinates"] == list(SECTION_COORDINATES)
    assert np.array(d["monodromy"]).shape == (14, 14)
    assert d["stable"] is False and d["spectral_radius"] > 1.0
    assert png.stat().st_size > 10_000
    bad = subprocess.run([sys.executable, "-m", "sledmj.stability", "--solution", str(tmp_path / "none.json")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.startswith("error:") and "Traceback" not in bad.stderr


@pytest.mark.parametrize("case", ["ind1-rotl", "ind1-rotr", "ind1-tranl", "ind1-tranr", "ind2-rotl", "ind2-tranr"])
def test_exact_monodromy_matches_the_finite_difference_return_map(case):
    """Forward-mode sensitivities (saltation at every event, the apex end moving) against central
    differences of the return map: agreement to the finite differences' own accuracy (the step study
    above puts it near 1e-6 of max |M|)."""
    from sledmj.stability.floquet import forward_state_jacobian

    sol = load_solution(RESULTS / f"{case}.json")
    fe = floquet(sol.model, sol.state0, method="exact", jacobian=forward_state_jacobian)
    ff = floquet(sol.model, sol.state0, method="fd", step=1e-5)
    assert np.abs(fe.monodromy - ff.monodromy).max() / np.abs(ff.monodromy).max() < 1e-5
    assert fe.spectral_radius == pytest.approx(ff.spectral_radius, rel=1e-5)
    assert fe.neutral >= 0 and abs(fe.multipliers[fe.neutral] - 1.0) < 1e-8  # the family direction, exactly
