"""Leg names and orders, the one place that maps model legs to anatomical limbs.

The model indexes legs ``BL, FL, BR, FR`` (back-left, front-left, back-right, front-right);
the data side and the paper's timing vector use anatomical names ``LH, LF, RF, RH``.
"""

from __future__ import annotations

from typing import Final

#: Model leg order, used for every per-leg array in the model, the engines and their outputs.
LEGS: Final[tuple[str, ...]] = ("BL", "FL", "BR", "FR")
#: Anatomical order of the paper's timing vector and of the data side.
LIMBS: Final[tuple[str, ...]] = ("LH", "LF", "RF", "RH")
#: Model leg -> anatomical limb.
LEG_TO_LIMB: Final[dict[str, str]] = {"BL": "LH", "FL": "LF", "BR": "RH", "FR": "RF"}
LIMB_TO_LEG: Final[dict[str, str]] = {v: k for k, v in LEG_TO_LIMB.items()}
#: True for hind legs (attached at the hip, ``-l_b`` from the CoM).
IS_HIND: Final[tuple[bool, ...]] = (True, False, True, False)

#: Event columns of a schedule row (model order), then the stride time.
EVENT_NAMES: Final[tuple[str, ...]] = tuple(f"{leg}_{e}" for leg in LEGS for e in ("TD", "LO"))
SCHEDULE_COLUMNS: Final[tuple[str, ...]] = EVENT_NAMES + ("t_stride",)

#: Column permutation: anatomical timing vector[i] = model events[ANAT_FROM_MODEL[i]].
ANAT_FROM_MODEL: Final[tuple[int, ...]] = tuple(
    EVENT_NAMES.index(f"{LIMB_TO_LEG[limb]}_{e}") for limb in LIMBS for e in ("TD", "LO")
)
#: Inverse permutation: model events[i] = anatomical timing vector[MODEL_FROM_ANAT[i]].
MODEL_FROM_ANAT: Final[tuple[int, ...]] = tuple(ANAT_FROM_MODEL.index(i) for i in range(8))
