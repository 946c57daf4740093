"""With every optional training term off, ``train`` is the committed recipe bit for bit.

The fingerprint (``imu_tiny.RECIPE_FINGERPRINT``) was measured with commit b0a4c97's
``sledmj/imu/train.py``, before the hind-edge (``hind_edge_weight``) and hind-gap
(``hind_gap_weight``) options existed, run beside the new code on the same inputs (state dicts
equal); another torch build may round differently, so the test runs on that build only.
"""

from __future__ import annotations

import pytest

from imu_tiny import FINGERPRINT_TORCH, KW, RECIPE_FINGERPRINT, head_of_individual_1, tiny_model_config, weights_fingerprint


@pytest.mark.parametrize("off", [{}, {"hind_edge_weight": 0.0}, {"hind_gap_weight": 0.0},
                                 {"hind_edge_weight": 0.0, "hind_gap_weight": 0.0}])
def test_every_option_off_is_the_recipe_bit_for_bit(data_dir, off) -> None:
    torch = pytest.importorskip("torch")
    from sledmj.imu.train import TrainConfig, train

    if torch.__version__ != FINGERPRINT_TORCH:
        pytest.skip(f"fingerprint measured on torch {FINGERPRINT_TORCH}, this is {torch.__version__}")
    head = head_of_individual_1(data_dir)
    state = train([head], TrainConfig(**KW, **off), tiny_model_config()).model.nets[0].state_dict()
    assert weights_fingerprint(state) == RECIPE_FINGERPRINT
