"""Conformance with the authors' code: every anchor solution re-simulated in prescribed mode
reproduces their Octave run (ode45, 1e-12) at the reference's own time points."""

from pathlib import Path

import numpy as np
import pytest

from sledmj.io.anchor import read_anchor
from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.scores import Target, r2_force_authors, score
from sledmj.model import layout as L

NAMES = [
    "P3_Individual_1_RL", "P3_Individual_1_RR", "P3_Individual_1_TL", "P3_Individual_1_TR",
    "P3_Individual_2_RL", "P3_Individual_2_TR", "P4_RL_TL_Individual_1", "P4_RL_TR_Individual_1",
    "P4_TR_RL_Individual_1", "P4_TR_RL_Individual_1_identical", "P4_TR_TL_Individual_1",
]
#: The reference README's table: (R2_T, R2_F by the authors' variant, R2_D).
AUTHORS_SCORES = {
    "P3_Individual_1_RL": (0.9928, 0.9397, 0.9267), "P3_Individual_1_RR": (0.9930, 0.9567, 0.9962),
    "P3_Individual_1_TL": (0.9879, 0.9459, 0.8923), "P3_Individual_1_TR": (0.9870, 0.9577, 0.9861),
    "P3_Individual_2_RL": (0.9841, 0.9241, 0.8410), "P3_Individual_2_TR": (0.9850, 0.9611, 0.8718),
    "P4_RL_TL_Individual_1": (0.9997, 0.8810, 0.9995), "P4_RL_TR_Individual_1": (0.9986, 0.2973, 0.9895),
    "P4_TR_RL_Individual_1_identical": (0.9988, 0.8261, 0.9997), "P4_TR_RL_Individual_1": (0.9989, 0.4012, 0.9935),
    "P4_TR_TL_Individual_1": (0.9999, 0.6340, 0.9999),
}
ENGINE = AnalyticEngine(rtol=1e-10, atol=1e-10)


def _load(reference_dir: Path, name: str):
    anchor = read_anchor(reference_dir / "anchor-solutions" / f"{name}.mat")
    run = np.load(reference_dir / "octave-runs" / f"{name}.npz")
    sol = anchor.solution
    traj = ENGINE.simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
    return anchor, run, traj


def test_all_eleven_reference_files_are_tested(reference_dir):
    found = sorted(p.stem for p in (reference_dir / "anchor-solutions").glob("*.mat"))
    assert found == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_prescribed_mode_reproduces_octave_run(reference_dir, name):
    anchor, run, traj = _load(reference_dir, name)
    sol = anchor.solution
    assert traj.success, traj.message
    T, sid = run["T"], run["stride_id"] - 1
    x0 = traj.sample(traj.stride_start)[:, L.X]
    errs = []
    for side in ("left", "right"):  # at an event instant the reference holds one side or both
        f = ENGINE.forces_at(sol.model, traj, T, side)
        y = f["states"].copy()
        y[:, L.X] -= x0[sid]
        y[:, L.X_LOAD] -= x0[sid]
        # GRF columns: leg force (4), x (4), z (4); the authors' x component is the force on the ground
        grf = np.column_stack([f["leg_force"], -f["grf"][:, :, 0], f["grf"][:, :, 1]])
        errs.append(np.column_stack([np.abs(y - run["Y"][:, :16]), np.abs(f["tug_force"] - run["F_Load"])[:, None],
                                     np.abs(grf - run["GRF"])]))
    err = np.minimum(*errs)
    # away from events both sides are the same point: require the left value there
    events_abs = (traj.stride_start[:, None] + traj.events[:, :L.N_EVENTS]).ravel()
    away = np.min(np.abs(T[:, None] - events_abs[None, :]), axis=1) > 1e-12
    err[away] = errs[0][away]
    assert err[:, :16].max() <= 1e-6, f"state error {err[:, :16].max():.2e}"
    assert err[:, 16].max() <= 1e-6, f"tension error {err[:, 16].max():.2e}"
    assert err[:, 17:].max() <= 1e-6, f"leg force error {err[:, 17:].max():.2e}"
    np.testing.assert_array_equal(traj.events, run["P"][:, :9])  # events identical
    np.testing.assert_allclose(traj.residuals[:, :9].ravel(), run["R9"], atol=1e-6, rtol=0)
    np.testing.assert_allclose(traj.residuals.ravel(), run["R"], atol=1e-6, rtol=0)
    # the load height entries of the authors' 18-column state are the constant H_L
    np.testing.assert_allclose(run["Y"][:, 16], sol.model.params.value("H_L"))


@pytest.mark.parametrize("name", NAMES)
def test_scores_reproduce_the_authors_table(reference_dir, name):
    anchor, run, traj = _load(reference_dir, name)
    target = Target.from_anchor(anchor)
    s = score(traj, target)
    r2t, r2f_authors, r2d = AUTHORS_SCORES[name]
    assert s.R2_T == pytest.approx(r2t, abs=5e-5)
    assert s.R2_D == pytest.approx(r2d, abs=5e-5)
    # the authors' force score needs the authors' output points: on the Octave run it matches
    assert r2_force_authors(run["T"], run["F_Load"], run["stride_id"] - 1, target.force) == pytest.approx(r2f_authors, abs=5e-5)
    # on a uniform grid (sledmj's score) it is a different, step-independent number
    assert -1.0 < s.R2_F < 1.0


def test_uniform_grid_force_score_of_authors_rotl(reference_dir):
    """MODEL.md section 7: scored on a uniform grid, the authors' Ind. 1 RotL gets ~0.80, not 0.94."""
    anchor, run, traj = _load(reference_dir, "P3_Individual_1_RL")
    t = anchor.template.t[0]
    T = traj.events[0, L.T_STRIDE]
    f_exp = anchor.template.force[0]
    from sledmj.fit.scores import r2

    # grid k/(n-1) (the template's last sample at the stride end) is MODEL.md's "about 0.80" ...
    assert r2(f_exp, traj.tension_at(t / t[-1] * T)) == pytest.approx(0.80, abs=0.01)
    # ... sledmj's grid k/n (a stride of n samples lasts n sample periods) gives 0.86
    assert score(traj, Target.from_anchor(anchor)).R2_F == pytest.approx(0.861, abs=0.002)
