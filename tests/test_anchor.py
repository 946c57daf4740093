"""Reading the authors' solution files (layout in ../shared/reference/README.md)."""

import numpy as np
import pytest
from scipy.io import savemat

from sledmj.io.anchor import read_anchor, solution_from_x_accum
from sledmj.errors import SolutionFileError


def test_x_accum_layout_maps_to_named_objects():
    x = np.arange(57, dtype=float) * 0.01 + 0.05
    x[22:36] = -x[22:36]  # the authors take absolute values of this block
    x[44 + 9] = -7.0  # a negative stride-2 k_post acts as positive
    sol = solution_from_x_accum(x, name="synthetic")
    p = sol.model.params
    assert sol.n_strides == 2
    assert sol.state0["x"] == 0 and sol.state0["dx"] == x[0] and sol.state0["dalpha_FR"] == x[12]
    assert sol.state0["x_load"] == x[36] and sol.state0["dx_load"] == x[37]
    np.testing.assert_array_equal(sol.schedule.as_array()[0], x[13:22])
    np.testing.assert_array_equal(sol.schedule.as_array()[1], x[44:53])
    assert p.value("k") == abs(x[22]) and p.value("k_pre_BL") == abs(x[23]) and p.value("k_swing_FR_0") == abs(x[30])
    assert p.value("J") == abs(x[31]) and p.value("l") == abs(x[32]) and p.value("l_b") == abs(x[34]) and p.value("k_r") == abs(x[35])
    assert (p.value("H_L"), p.value("M_L"), p.value("mu"), p.value("l_t"), p.value("k_t"), p.value("theta_s")) == tuple(x[38:44])
    assert p.value("k_swing_BL_1") == 7.0 and p.value("k_swing_FR_1") == x[56]


def test_bad_files_name_the_file(tmp_path):
    with pytest.raises(SolutionFileError, match="no such anchor-solution file"):
        read_anchor(tmp_path / "missing.mat")
    junk = tmp_path / "junk.mat"
    junk.write_text("not a mat file")
    with pytest.raises(SolutionFileError, match="junk.mat: not a readable MATLAB file"):
        read_anchor(junk)
    other = tmp_path / "other.mat"
    savemat(other, {"foo": np.zeros(3)})
    with pytest.raises(SolutionFileError, match="other.mat: no 'X_accum'"):
        read_anchor(other)
    short = tmp_path / "short.mat"
    savemat(short, {"X_accum": np.zeros(50)})
    with pytest.raises(SolutionFileError, match="length 50"):
        read_anchor(short)


def test_reference_files_carry_their_templates(reference_dir):
    a = read_anchor(reference_dir / "anchor-solutions" / "P3_Individual_1_TR.mat")
    # MODEL.md section 2: the authors' "TR" file holds a TranL template by sledmj's naming
    from sledmj.solvers.periodic import gait_of_timing

    assert gait_of_timing(a.template.timing[0]) == "TranL"
    t = read_anchor(reference_dir / "anchor-solutions" / "P4_TR_RL_Individual_1.mat")
    assert t.template.timing.shape == (2, 8) and len(t.template.force) == 2 and "SensitivityStudyData" in t.extras
