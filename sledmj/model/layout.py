"""Named layouts of every flat array in sledmj: the state, the event table and the residuals.

This is the one module that knows which integer index holds what (in the spirit of MuJoCo's C
enums mirrored as Python constants). Everything else indexes by these names; the numba kernels
import the same integer constants, which numba folds in at compile time.

State (16), docs/model.md section 4, legs ``BL, FL, BR, FR``::

    x, dx, z, dz, pitch, dpitch, alpha_BL, dalpha_BL, alpha_FL, dalpha_FL,
    alpha_BR, dalpha_BR, alpha_FR, dalpha_FR, x_load, dx_load

Event table of a stride (9 columns; a :class:`~sledmj.model.Schedule` row plus the stride time)::

    BL_TD, BL_LO, FL_TD, FL_LO, BR_TD, BR_LO, FR_TD, FR_LO, t_stride

Residuals of a stride (27), docs/model.md section 6: see :data:`RESIDUAL_NAMES`.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from sledmj.model.legs import ANAT_FROM_MODEL, EVENT_NAMES, LEGS, LIMB_TO_LEG, LIMBS, SCHEDULE_COLUMNS

# --- state -------------------------------------------------------------------------------------
X, DX, Z, DZ, PITCH, DPITCH = 0, 1, 2, 3, 4, 5
#: Leg angle ``alpha_i`` and its rate, per leg (model order).
ALPHA: Final[tuple[int, int, int, int]] = (6, 8, 10, 12)
DALPHA: Final[tuple[int, int, int, int]] = (7, 9, 11, 13)
X_LOAD, DX_LOAD = 14, 15
N_STATE: Final[int] = 16
#: The position entries and, at the same place, their rates (``d/dt y[POSITION[m]] = y[RATE[m]]``).
POSITION: Final[tuple[int, ...]] = (X, Z, PITCH, *ALPHA, X_LOAD)
RATE: Final[tuple[int, ...]] = (DX, DZ, DPITCH, *DALPHA, DX_LOAD)
assert sorted(POSITION + RATE) == list(range(N_STATE))

#: State entry names, in the order of every state vector and of the ``state`` array of outputs.
STATE_NAMES: Final[tuple[str, ...]] = (
    "x", "dx", "z", "dz", "pitch", "dpitch",
    *(n for leg in LEGS for n in (f"alpha_{leg}", f"dalpha_{leg}")),
    "x_load", "dx_load",
)
STATE_INDEX: Final[dict[str, int]] = {n: i for i, n in enumerate(STATE_NAMES)}
#: Entries a periodic stride returns to (all but the positions ``x`` and ``x_load``, which advance).
PERIODIC_STATE: Final[np.ndarray] = np.array([DX, Z, DZ, PITCH, DPITCH, *(j for i in range(4) for j in (ALPHA[i], DALPHA[i]))])

# --- event table ---------------------------------------------------------------------------------
#: Column of leg i's touchdown / liftoff in a stride's event row (model order).
TD: Final[tuple[int, int, int, int]] = (0, 2, 4, 6)
LO: Final[tuple[int, int, int, int]] = (1, 3, 5, 7)
T_STRIDE: Final[int] = 8
N_EVENTS: Final[int] = 8
N_EVENT_COLUMNS: Final[int] = 9
#: Per event column (0-7): the leg (model order) and whether it is a touchdown (1) or a liftoff (0).
EVENT_LEG: Final[tuple[int, ...]] = tuple(next(i for i in range(4) if k in (TD[i], LO[i])) for k in range(N_EVENTS))
EVENT_IS_TD: Final[tuple[int, ...]] = tuple(int(k in TD) for k in range(N_EVENTS))
#: The paper's (anatomical) timing vector ``LH_TD, LH_LO, LF_TD, LF_LO, RF_TD, ...`` interleaves
#: touchdowns and liftoffs the same way: entry of limb j's touchdown / liftoff (limbs LH, LF, RF, RH).
TIMING_TD: Final[tuple[int, int, int, int]] = TD
TIMING_LO: Final[tuple[int, int, int, int]] = LO
assert all(EVENT_NAMES[TD[i]] == f"{leg}_TD" and EVENT_NAMES[LO[i]] == f"{leg}_LO" for i, leg in enumerate(LEGS))
assert SCHEDULE_COLUMNS[T_STRIDE] == "t_stride"
assert all(EVENT_NAMES[ANAT_FROM_MODEL[TIMING_TD[j]]] == f"{LIMB_TO_LEG[limb]}_TD"
           and EVENT_NAMES[ANAT_FROM_MODEL[TIMING_LO[j]]] == f"{LIMB_TO_LEG[limb]}_LO" for j, limb in enumerate(LIMBS))

# --- residuals -------------------------------------------------------------------------------------
#: Names of the 27 per-stride residuals (docs/model.md section 6), in order.
RESIDUAL_NAMES: Final[tuple[str, ...]] = (
    "foot_BL_TD", "foot_FL_TD", "foot_BL_LO", "foot_FL_LO",
    "foot_BR_TD", "foot_FR_TD", "foot_BR_LO", "foot_FR_LO",
    "apex_dz", "tension", "dx_load", "load_height", "load_dheight", "tug_distance",
    "dx", "z", "dz", "pitch", "dpitch",
    *(n for leg in LEGS for n in (f"alpha_{leg}", f"dalpha_{leg}")),
)
RESIDUAL_INDEX: Final[dict[str, int]] = {n: i for i, n in enumerate(RESIDUAL_NAMES)}
N_RESIDUALS: Final[int] = 27
assert len(RESIDUAL_NAMES) == N_RESIDUALS

#: Residuals 0-7: the foot height at an event; ``FOOT_EVENT[k]`` is the event column of residual k.
FOOT_RESIDUALS: Final[np.ndarray] = np.arange(8)
FOOT_EVENT: Final[np.ndarray] = np.array([EVENT_NAMES.index(n[len("foot_"):]) for n in RESIDUAL_NAMES[:8]])
R_APEX_DZ: Final[int] = RESIDUAL_INDEX["apex_dz"]
R_TENSION: Final[int] = RESIDUAL_INDEX["tension"]
R_DX_LOAD: Final[int] = RESIDUAL_INDEX["dx_load"]
R_LOAD_HEIGHT: Final[int] = RESIDUAL_INDEX["load_height"]
R_LOAD_DHEIGHT: Final[int] = RESIDUAL_INDEX["load_dheight"]
R_TUG_DISTANCE: Final[int] = RESIDUAL_INDEX["tug_distance"]
#: Residuals 14-26: start minus end of the entries of :data:`PERIODIC_STATE`, in that order.
PERIODIC_RESIDUALS: Final[np.ndarray] = np.arange(RESIDUAL_INDEX["dx"], N_RESIDUALS)
assert [RESIDUAL_NAMES[k] for k in PERIODIC_RESIDUALS] == [STATE_NAMES[j] for j in PERIODIC_STATE]

#: Residual sets.
#: Every residual a periodic stride must zero: all but the load height and its rate (always 0 here).
ACTIVE_RESIDUALS: Final[np.ndarray] = np.array([k for k in range(N_RESIDUALS) if k not in (R_LOAD_HEIGHT, R_LOAD_DHEIGHT)])
#: The independent subset a periodic solver drives to zero: the active set without the tension
#: (implied by the tugline distance and ``z``, and kinked where the line goes slack) and the
#: periodic ``dz`` (the negative of the apex row, since a stride starts at an apex).
SOLVER_RESIDUALS: Final[np.ndarray] = np.array(
    [k for k in ACTIVE_RESIDUALS if k not in (R_TENSION, RESIDUAL_INDEX["dz"])]
)
#: Event consistency of one stride of a sequence: the feet on the ground at their 8 events, and the apex.
EVENT_CONSISTENCY: Final[np.ndarray] = np.array([*FOOT_RESIDUALS, R_APEX_DZ])


def alpha(i: int) -> int:
    """State index of leg ``i``'s angle."""
    return ALPHA[i]


def dalpha(i: int) -> int:
    """State index of leg ``i``'s angular rate."""
    return DALPHA[i]
