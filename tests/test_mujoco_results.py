"""Committed results on the MuJoCo engine, events inside a step, the authors' swing option.

* every committed result re-simulates on MuJoCo with the analytic engine's gait sequence, events
  within 0.5 % of each stride and tension R^2 >= 0.99 (slow: all of them; fast: one);
* a sequence a physical engine cannot re-create is failed with its cause named;
* the events do not depend on where step boundaries fall (smooth in the timestep).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from sledmj import config
from sledmj.engines.analytic import AnalyticEngine
from sledmj.engines.mujoco import MujocoEngine
from sledmj.io.solution import Solution, load_solution
from sledmj.model import Model, ModelOptions, Schedule
from sledmj.model.layout import TD
from sledmj.validation import EVENT_TARGET, FORCE_R2_TARGET
from sledmj.validation.results import gaits_of, physical_cause, result_files, validate_result, validate_results

RESULTS = config.results_dir()


def _result(name: str) -> Solution:
    path = RESULTS / f"{name}.json"
    if not path.is_file():
        pytest.skip(f"no committed result {path}")
    return load_solution(path)


@pytest.mark.slow
def test_every_committed_result_reproduces_on_mujoco_or_names_why_not():
    """Single strides and transitions, both dogs, fitted on either engine: each meets the targets,
    or (a fit a physical engine cannot re-create) fails with the cause named."""
    files = result_files(RESULTS)
    assert files, f"no results in {RESULTS}"
    rows = validate_results(RESULTS)
    assert len(rows) == len(files)
    for c in rows:
        cause = physical_cause(load_solution(RESULTS / f"{c.name.removeprefix('result ')}.json"))
        if cause:
            assert not c.meets_targets() and f"not reproducible on a physical engine: {cause}" in c.message
        else:
            assert c.meets_targets(), (c.name, c.event_error_max, c.force_r2, c.message)
            assert c.event_error_max <= EVENT_TARGET and c.force_r2 >= FORCE_R2_TARGET


def test_a_transition_keeps_its_gait_sequence_and_stride_ends():
    """ind1-rotl-tranr: the second stride ends where the analytic one does (it did not when the
    engine left the authors' swing option out: 2.47 against 1.62 model time units)."""
    c = validate_result(RESULTS / "ind1-rotl-tranr.json") if (RESULTS / "ind1-rotl-tranr.json").is_file() else None
    if c is None:
        pytest.skip("no committed ind1-rotl-tranr")
    assert c.meets_targets(), c
    assert c.strides == 2 and c.duration_error_max < 2e-3


def test_the_feet_follow_the_authors_swing_option():
    """With swing="authors" the feet do not feel the tugline's pull on the hip; with "consistent"
    they do: MuJoCo follows the analytic engine in both, and the two options differ.

    An engine property, so on a fixed solution of its own (``tests/data/``: a copy of
    fitting/results/ind1-rotl-tranr.json as committed at 2e584e5, on which the two options end the
    strides 0.85 apart), not on the committed result: a refit may be a gait on which they nearly
    agree (0.009 on ind1-rotl-tranr's warm refit)."""
    from pathlib import Path

    sol = load_solution(Path(__file__).parent / "data" / "swing_options_ind1-rotl-tranr.json")
    errs, strides_end = {}, {}
    for swing in ("authors", "consistent"):
        model = Model(sol.model.params, ModelOptions(swing=swing, friction=sol.model.options.friction))
        ref = AnalyticEngine().simulate(model, sol.state0, 2)
        tr = MujocoEngine().simulate(model, sol.state0, 2)
        assert gaits_of(tr.events) == gaits_of(ref.events)
        errs[swing] = np.max(np.abs(tr.events - ref.events) / ref.events[:, -1:])
        strides_end[swing] = ref.stride_start[1] + ref.events[1, -1]
    assert max(errs.values()) < EVENT_TARGET
    assert abs(strides_end["authors"] - strides_end["consistent"]) > 0.1


def test_a_foot_below_the_ground_before_its_touchdown_is_named():
    """A fitted touchdown 5 % of a stride late: the foot has crossed the ground before it."""
    sol = _result("ind1-rotl")
    assert physical_cause(sol) == ""
    ev = sol.schedule.events.copy()
    ev[0, TD[1]] += 0.05 * sol.schedule.durations[0]  # FL
    late = Solution(sol.model, sol.state0, 1, Schedule(ev, sol.schedule.durations), name="late")
    cause = physical_cause(late)
    assert cause.startswith("foot FL is below the ground before its touchdown"), cause


def test_feet_that_would_slip_are_named(tmp_path):
    """ind1-tranl's stance legs lean to |tan psi| = 0.50: held by the feet's friction 2, not by 0.3."""
    sol = _result("ind1-tranl")
    assert physical_cause(sol) == ""
    assert "friction coefficient above the feet's 0.3" in physical_cause(sol, friction=0.3)
    (tmp_path / "ind1-tranl.json").write_text((RESULTS / "ind1-tranl.json").read_text())
    (c,) = validate_results(tmp_path, mujoco_settings={"friction": 0.3})
    assert not c.meets_targets() and "not reproducible on a physical engine" in c.message


def test_validate_takes_a_results_folder(tmp_path, capsys):
    from sledmj.cli.validate import main

    if not (RESULTS / "ind1-tranl.json").is_file():
        pytest.skip("no committed ind1-tranl")
    (tmp_path / "ind1-tranl.json").write_text((RESULTS / "ind1-tranl.json").read_text())
    (tmp_path / "ind1-tranl.ckpt.json").write_text("{}")  # a checkpoint is not a result
    code = main(["--json", "--pinned", "--no-reference", "--no-convergence", "--results", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["summary"]["results"] == 1 and out["summary"]["results_failing"] == {}
    assert [c["name"] for c in out["cases"] if c["name"].startswith("result ")] == ["result ind1-tranl"]


def test_events_are_smooth_in_the_timestep():
    """Touchdowns, liftoffs and the apex are applied at their instants inside a step, so the
    events move smoothly with the step (second differences over 1 % of dt far below dt);
    when the model was switched at the next step boundary they jumped by a fraction of dt."""
    sol = _result("ind1-rotl")
    for dt in (1e-3, 2e-3):
        ev = np.array([MujocoEngine(timestep=dt * f).simulate(sol.model, sol.state0, 1).events[0]
                       for f in np.linspace(1.0, 1.01, 6)])
        assert np.abs(np.diff(ev, 2, axis=0)).max() < 0.02 * dt


def test_events_converge_with_the_timestep():
    """dt 1e-3 (the default) against dt 2.5e-4: within 0.5 % of a stride of each other."""
    sol = _result("ind1-rotl")
    a = MujocoEngine().simulate(sol.model, sol.state0, 1).events[0]
    b = MujocoEngine(timestep=2.5e-4).simulate(sol.model, sol.state0, 1).events[0]
    assert np.abs(a - b).max() / b[-1] < EVENT_TARGET


def test_a_batch_of_perturbed_strides_equals_them_one_by_one():
    """The perturbed models of a finite-difference Jacobian in one rollout call over two threads."""
    sol = _result("ind1-rotl")
    run = MujocoEngine().prepare(sol.model)
    v0 = sol.model.params.valuesdict()
    vals = [None, dict(v0, k=v0["k"] * 1.001), dict(v0, k_swing_FL_0=v0["k_swing_FL_0"] + 1e-3), None]
    x0 = sol.state0.vector
    states = [x0, x0, x0, x0 + 1e-4 * np.eye(16)[1]]
    batch = run.simulate_batch(vals, states, 1, nthread=2)
    for v, x, b in zip(vals, states, batch):
        one = run.simulate(v, x, 1)
        assert b.success and one.success
        # the same numbers (each run takes its own block lengths, the solver starts cold at each
        # block): a finite-difference Jacobian from a batch is that of the runs one by one
        np.testing.assert_array_equal(b.events, one.events)
        np.testing.assert_array_equal(b.residuals, one.residuals)
        np.testing.assert_array_equal(b.states, one.states)
    assert np.abs(batch[1].events - batch[0].events).max() > 1e-6  # the perturbation shows


@pytest.mark.parametrize("name", ["ind1-tranr-rotl", "ind1-rotl-tranr", "ind1-rotl-tranl"])
def test_committed_mujoco_transition_fit(name):
    """A MuJoCo fit of a transition (stride-wise swing stiffnesses, forward mode, started from the
    analytic fit) meets its R2_w floor and re-simulates on MuJoCo to its stored scores."""
    from sledmj.fit.cases import load_case
    from sledmj.fit.pipeline import build_target
    from sledmj.fit.scores import score

    path = RESULTS / f"{name}-mujoco.json"
    if not path.is_file():
        pytest.skip(f"no MuJoCo fit {path.name} committed")
    sol = load_solution(path)
    assert sol.schedule is None and sol.meta["mode"] == "forward" and sol.meta["engine"] == "mujoco"
    assert sol.n_strides == 2 and sol.meta["targets_met"]["R2_w"]
    traj = MujocoEngine().simulate(sol.model, sol.state0, 2)
    assert traj.success
    case = load_case(name)
    sc = score(traj, build_target(case)).as_dict()
    for k in ("R2_T", "R2_F", "R2_D", "R2_w"):
        assert sc[k] == pytest.approx(sol.meta["scores"][k], abs=1e-6), k
    assert sc["R2_w"] >= case.targets["R2_w"]
    assert gaits_of(traj.events) == list(build_target(case).gait_sequence)
