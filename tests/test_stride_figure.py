"""The stride figure draws what it says: forces per leg in limb colours, tension, swing rates."""

import numpy as np
from matplotlib.colors import to_hex

from sledmj.engines.analytic import AnalyticEngine
from sledmj.figures.stride import dense_leg_forces, stride_figure
from sledmj.figures.style import LIMB_COLORS, save
from sledmj.model import Model
from sledmj.solvers.periodic import solve_periodic
from sledmj.data.templates import load_templates

from conftest import ROOT


def test_stride_figure_content(tmp_path):
    g = load_templates(ROOT / "fitting/templates/individual_1.json").gaits["TranR"]
    sol = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, force_mean=float(np.mean(g.force_mean))).solution
    traj = AnalyticEngine().simulate(sol.model, sol.state0, 2)
    fig = stride_figure(sol.model, traj, title="TranR")
    axes = fig.axes
    assert len(axes) >= 5
    forces = axes[1]
    colours = {to_hex(ln.get_color()) for ln in forces.get_lines()}
    assert {c.lower() for c in LIMB_COLORS.values()} <= colours
    # the dense leg forces peak where the engine's own samples do
    t, lf, st = dense_leg_forces(sol.model, traj)
    assert np.nanmax(np.where(st, lf, np.nan)) == np.float64(np.max(lf))
    assert abs(np.max(lf) - np.max(traj.leg_force)) < 0.02 * np.max(traj.leg_force)
    paths = save(fig, tmp_path, "stride", formats=("png",))
    assert paths[0].stat().st_size > 50_000
