"""The survey's pieces without Dask: windows, starts, the identifiability rule, the test's statistics, the CLI."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from sledmj.survey.stats import holm, mann_whitney, summarise
from sledmj.survey.windows import Window, parse_select
from tests.conftest import IND1_CSV, IND2_CSV, ROOT

RESULTS = ROOT / "fitting" / "results"


@pytest.fixture(scope="module")
def ind1(data_dir):
    from sledmj.data import load_recording

    return load_recording(data_dir / IND1_CSV)


def test_two_stride_windows_cover_every_boundary(ind1):
    from sledmj.survey.windows import windows

    ws = windows(ind1, 2)
    assert len(ws.windows) == 188 and not ws.skipped
    c = Counter(w.transition for w in ws.windows)
    assert c["TranR->RotL"] == 25 and c["RotL->TranR"] == 18 and c["RotL->TranL"] == 6 and c["RotL->RotL"] == 95
    assert sum(w.is_change for w in ws.windows) == 67
    w = ws.windows[5]
    t = w.target()
    assert t.n_strides == 2 and t.timing.shape == (2, 8) and len(t.force[0]) == 101
    assert w.key == "individual_1-w2-s005"
    back = Window.from_json(json.loads(json.dumps(w.to_json())))
    assert back.key == w.key and np.allclose(back.force, w.force) and back.gaits == w.gaits


def test_longer_windows_test_their_second_boundary(ind1):
    from sledmj.survey.windows import windows

    ws = windows(ind1, 3, select=(10, 20))
    assert [w.first_stride for w in ws.windows] == list(range(10, 20))
    w = ws.windows[0]
    assert w.boundary == 1 and w.boundary_transition == f"{w.gaits[1]}->{w.gaits[2]}"
    long = windows(ind1, 8).windows
    assert len(long) == 189 - 8 + 1 and all(x.n_strides == 8 for x in long)


@pytest.mark.parametrize("text, expected", [("3:7", (3, 7)), (":5", (None, 5)), ("4:", (4, None)), ("6", (6, 7))])
def test_parse_select(text, expected):
    assert parse_select(text) == expected


@pytest.mark.parametrize("text", ["a:b", "5:3", "-1:4", "2:2"])
def test_parse_select_refuses(text):
    with pytest.raises(ValueError, match="--select"):
        parse_select(text)


def test_starts_are_consistent_sequences():
    """A doubled gait fit and an extended transition fit simulate, with the strides joining."""
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.survey.start import catalog, start_for

    cat = catalog(IND1_CSV, RESULTS)
    assert {"RotL", "TranR"} <= set(cat.gaits) and "RotL->TranR" in cat.transitions
    for gaits, b, policy, want in [(("RotL", "RotL"), 0, "gait", "gait RotL"),
                                   (("RotL", "TranR"), 0, "matching", "transition RotL->TranR"),
                                   (("RotL", "TranR"), 0, "gait", "gait RotL"),
                                   (("TranR", "RotL", "TranR"), 1, "gait", "gait RotL")]:
        sol, how, _ = start_for(gaits, cat, b, policy=policy)
        assert how.startswith(want) and sol.n_strides == len(gaits)
        assert all(p.vary for n, p in sol.model.params.items() if n != "l_b")
        tr = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
        assert tr.success
        # event consistency: feet on the ground at their events in every stride
        assert np.all(np.linalg.norm(tr.residuals[:, :9], axis=1) < 1e-6), how
    gait_start = start_for(("RotL", "TranR"), cat, 0, policy="gait")[0].model.params.valuesdict()
    assert all(abs(gait_start[f"k_swing_{leg}_0"] - gait_start[f"k_pre_{leg}"]) < 1e-12 for leg in ("BL", "FL", "BR", "FR"))
    with pytest.raises(ValueError, match="policy"):
        start_for(("RotL", "RotL"), cat, 0, policy="other")


def test_mann_whitney_and_holm():
    rng = np.random.default_rng(1)
    x, y = rng.normal(2.0, 1.0, 12), rng.normal(0.0, 1.0, 30)
    g = mann_whitney(x, y, "greater", permutations=4000)
    assert g["p"] < 0.01 and g["U"] > 0.8 * 12 * 30
    assert mann_whitney(x, y, "less", permutations=4000)["p"] > 0.9
    assert mann_whitney(y[:15], y[15:], "two-sided", permutations=4000)["p"] > 0.05
    assert mann_whitney([], y, "greater")["p"] is None
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([None, 0.02]) == [None, 0.02]


def _fake(key, tr, dk, r2w=0.95, res=1e-9):
    return {"key": key, "recording": "R", "transition": tr, "R2_w": r2w, "residual_norm": res,
            "delta_k_swing_estimate": dict(zip(("LH", "LF", "RF", "RH"), dk))}


def test_summarise_answers_the_three_hypotheses():
    rng = np.random.default_rng(0)
    ws = [_fake(f"c{i}", "RotL->RotL", rng.normal(0, 2, 4)) for i in range(30)]
    ws += [_fake(f"d{i}", "TranR->TranR", rng.normal(0, 2, 4)) for i in range(10)]
    ws += [_fake(f"e{i}", "TranL->TranL", rng.normal(0, 2, 4)) for i in range(4)]
    ws += [_fake(f"a{i}", "RotL->TranR", [12 + rng.normal(), 0, 0, -15 + rng.normal()]) for i in range(8)]
    ws += [_fake(f"b{i}", "TranR->RotL", [-20 + rng.normal(), 0, 0, 20 + rng.normal()]) for i in range(8)]
    ws += [_fake(f"f{i}", "RotL->TranL", [0, -9 + rng.normal(), 15 + rng.normal(), 0]) for i in range(5)]
    ws += [_fake("bad", "RotL->TranR", [0, 0, 0, 0], r2w=0.5)]
    s = summarise(ws)
    assert s["answer"] == "supported", s["answer"]
    assert [h["hypothesis"] for h in s["hypotheses"]] == ["H1", "H2", "H3"]
    assert s["left_out"] == [{"key": "bad", "transition": "RotL->TranR", "reason": "R2_w 0.500 < 0.85"}]
    # flip H2's sign: not supported, and named
    for w in ws:
        if w["transition"] == "TranR->RotL":
            w["delta_k_swing_estimate"]["LH"], w["delta_k_swing_estimate"]["RH"] = 20.0, -20.0
    assert summarise(ws)["answer"].startswith("not supported: H2")


def test_identifiability_of_a_two_stride_window():
    """The paper's Delta k (k_swing_0 - k_pre) has a null direction in a two-stride window (the
    swing under way at the start trades against the leg's initial angle and rate); a three-stride
    window's boundary-1 Delta k does not (docs/survey.md section 2.2)."""
    from sledmj.fit.problem import FitProblem
    from sledmj.fit.scores import Target
    from sledmj.fit.terms import CostWeights
    from sledmj.survey.start import catalog, start_for
    from sledmj.survey.uncertainty import laplace

    cat = catalog(IND1_CSV, RESULTS)
    for n in (2, 3):
        sol, _, _ = start_for(("RotL",) * n, cat, 0 if n == 2 else 1)
        tr = __import__("sledmj.engines.analytic", fromlist=["AnalyticEngine"]).AnalyticEngine(dense=True).simulate(
            sol.model, sol.state0, n, sol.schedule)
        timing = tr.schedule.normalised_timing()
        grid = np.linspace(0, 1, 21)
        from sledmj.fit.scores import simulated_force

        force = simulated_force(tr, [grid] * n)
        target = Target(timing, tr.events[:n, 8], tuple([grid] * n), tuple(force), (40,) * n, name="self")
        p = FitProblem.from_solution(sol, target, CostWeights(residual=1e6), kind="transition")
        u = laplace(p, p.x0())
        b = u["boundaries"][0 if n == 2 else 1]
        shares = [b["delta_k_swing"][k]["null_share"] for k in ("LH", "LF", "RF", "RH")]
        if n == 2:
            assert min(shares) > 1e-3 and not any(b["delta_k_swing"][k]["identifiable"] for k in ("LH", "RH"))
            assert u["boundaries"][0]["delta_k_swing"]["LH"]["ci"] is None
        else:
            assert max(shares) < 1e-3


def test_cli_refuses_bad_input(tmp_path, data_dir, capsys):
    from sledmj.cli.survey import main

    assert main([IND2_CSV, "--data", str(data_dir), "--out", str(tmp_path), "--window", "1"]) == 2
    assert "--window must be at least 2" in capsys.readouterr().err
    assert main([IND2_CSV, "--data", str(data_dir), "--out", str(tmp_path), "--select", "9:3"]) == 2
    f = tmp_path / "file"
    f.write_text("x")
    assert main([IND2_CSV, "--data", str(data_dir), "--out", str(f)]) == 2
    assert "is a file" in capsys.readouterr().err
    assert main([IND2_CSV, "--data", str(data_dir), "--out", str(RESULTS)]) == 2
    assert main(["nope.csv", "--data", str(data_dir), "--out", str(tmp_path)]) == 2
    assert main([IND2_CSV, "--data", str(data_dir), "--out", str(tmp_path), "--controls", "3"]) == 2


def test_swapped_pairs():
    from sledmj.survey.profile import swapped_pairs

    assert swapped_pairs("RotL->TranR") == ["hind"] and swapped_pairs("TranR->RotL") == ["hind"]
    assert swapped_pairs("RotL->TranL") == ["fore"] and swapped_pairs("RotR->TranR") == ["fore"]
    assert swapped_pairs("TranR->TranL") == ["hind", "fore"] and swapped_pairs("RotL->RotL") == []


def test_held_contrast_holds_the_pair_contrast():
    """The profile's wrapper: its extra row holds the hind contrast where asked, its Jacobian row is exact."""
    from sledmj.fit.problem import FitProblem
    from sledmj.fit.terms import CostWeights
    from sledmj.survey.profile import HeldContrast, contrast_gradient
    from sledmj.survey.start import catalog, start_for

    cat = catalog(IND1_CSV, RESULTS)
    sol, _, _ = start_for(("RotL", "RotL", "TranR"), cat, 1)
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.fit.scores import Target, simulated_force

    tr = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, 3, sol.schedule)
    grid = np.linspace(0, 1, 11)
    target = Target(tr.schedule.normalised_timing(), tr.events[:3, 8], (grid,) * 3,
                    tuple(simulated_force(tr, [grid] * 3)), (40,) * 3)
    p = FitProblem.from_solution(sol, target, CostWeights(residual=1e4), kind="transition")
    g, off = contrast_gradient(p, "hind", 1)
    x = p.x0()
    vals = p.decision_values(x)
    want = (vals["k_swing_BL_1"] - vals["k_swing_BL_0"]) - (vals["k_swing_BR_1"] - vals["k_swing_BR_0"])
    assert float(g @ x) + off == pytest.approx(want)
    h = HeldContrast(p, g, want + 3.0)
    h.offset = off
    r = h.residuals(x)
    assert r.size == p.layout.size + 1 and r[-1] == pytest.approx(-3.0 * 1e3)
    r2, J = h.jacobian(x)
    assert J.shape == (r.size, p.n) and np.allclose(J[-1], 1e3 * g)
