"""The layout of the C predictive decision's arrays (airbrake/c/ts_predict.h's enums, read by name)
and the drag tables packed in it: DS_* the state kept between decisions, D_* the inputs, A_* the
air and vehicle numbers, S_* the state codes (control.csv). Plain Python: the flight computer's
Python builds its arrays from these without importing the compiled calls (airbrake.c_calls).
"""

from __future__ import annotations

import numpy as np

from estimator import c_library

_LAYOUT = c_library.enums(c_library.PREDICT_HEADER)
MAX_GRID = _LAYOUT["TS_MAX_GRID"]
# the decision's state
DS_COMMANDED, DS_LAST_STATE = _LAYOUT["TS_DS_COMMANDED"], _LAYOUT["TS_DS_LAST_STATE"]
N_DECISION_STATE = _LAYOUT["TS_N_DECISION_STATE"]
# its inputs: the flight state, the rules, then the air (A_* from D_AIR on)
D_H, D_VZ, D_VH, D_BURNOUT = _LAYOUT["TS_D_H"], _LAYOUT["TS_D_VZ"], _LAYOUT["TS_D_VH"], _LAYOUT["TS_D_BURNOUT"]
D_MACH_LIMIT, D_RETRACT_S, D_TARGET = _LAYOUT["TS_D_MACH_LIMIT"], _LAYOUT["TS_D_RETRACT_S"], _LAYOUT["TS_D_TARGET"]
D_EVERY, D_HOLD_DEADBAND = _LAYOUT["TS_D_EVERY"], _LAYOUT["TS_D_HOLD_DEADBAND"]
D_HOLD_AUTHORITY, D_AIR, N_DECISION_IN = (
    _LAYOUT["TS_D_HOLD_AUTHORITY"],
    _LAYOUT["TS_D_AIR"],
    _LAYOUT["TS_N_DECISION_IN"],
)
# the air and the vehicle
A_AREA_M2, A_MASS_KG, A_P0, A_T0 = (
    _LAYOUT["TS_A_AREA_M2"],
    _LAYOUT["TS_A_MASS_KG"],
    _LAYOUT["TS_A_P0"],
    _LAYOUT["TS_A_T0"],
)
A_LAPSE, A_G_PAD = _LAYOUT["TS_A_LAPSE"], _LAYOUT["TS_A_G_PAD"]
# the state codes
S_OFF, S_BOOST, S_MACH_LIMIT = _LAYOUT["TS_S_OFF"], _LAYOUT["TS_S_BOOST"], _LAYOUT["TS_S_MACH_LIMIT"]
S_CONTROL, S_RETRACT, S_NO_DATA = _LAYOUT["TS_S_CONTROL"], _LAYOUT["TS_S_RETRACT"], _LAYOUT["TS_S_NO_DATA"]


def pack_tables(mach, cd, deployment, brake_mach, brake_rows, grid, clean, grid_rows) -> np.ndarray:
    """The vehicle's drag in ts_predict.h's table layout: the sizes, Cd(M), the brakes' deployments,
    Mach grid and dCd rows, and the same on the union grid."""
    brake_rows, grid_rows = np.asarray(brake_rows, dtype=float), np.asarray(grid_rows, dtype=float)
    if len(grid) > MAX_GRID:
        raise ValueError(
            f"the drag tables' Mach grids have {len(grid)} points together; the flight code has room for {MAX_GRID}"
        )
    head = [len(mach), len(deployment), len(brake_mach), len(grid)]
    return np.concatenate(
        [
            np.array(head, dtype=float),
            *(
                np.ravel(np.asarray(a, dtype=float))
                for a in (mach, cd, deployment, brake_mach, brake_rows, grid, clean, grid_rows)
            ),
        ]
    )
