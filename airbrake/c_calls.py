"""The C apogee predictors and the predictive decision (airbrake/c/ts_predict.c), called from
compiled loops and from Python (as estimator.c_calls does for the estimator).

The layouts of the decision's arrays (its inputs, its state, the drag tables, the air) are the
header's enums, read here by name: DS_* the state kept between decisions, D_* the inputs, A_* the
air and vehicle numbers, F_* the closed form's first point, S_* the state codes (control.csv).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from estimator import c_library
from estimator.c_calls import FLOAT_BUILD, REAL, data, real, widened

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

_F, _L, _P = REAL, types.int64, types.voidptr
_ts_apogee_rk4 = types.ExternalFunction("ts_apogee_rk4", _F(_F, _F, _F, _L, _P, _P, _L, _F, _F, _F, _F, _F))
_ts_closed_form_apogee = types.ExternalFunction("ts_closed_form_apogee", _F(_F, _P, _P, _P))
_ts_closed_form_deployment = types.ExternalFunction("ts_closed_form_deployment", _F(_F, _L, _P, _P, _P))
_ts_predictive_decision = types.ExternalFunction("ts_predictive_decision", _L(_P, _P, _P, _P))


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


@njit(cache=True)
def apogee_rk4(state, steps, drag, air):
    """Height where v_z reaches 0 from state (h, v_z, v_h) (ts_apogee_rk4; airbrake.predictor.apogee_rk4);
    drag (Mach grid, Cd grid, A / (2 m)), air (p0, T0, lapse rate, g at the pad)."""
    h, vz, vh = state
    mach_grid, cd_grid, area_over_2m = drag
    p0, t0, lapse, g_pad = air
    mach_grid, cd_grid = real(mach_grid), real(cd_grid)
    return np.float64(
        _ts_apogee_rk4(
            REAL(h),
            REAL(vz),
            REAL(vh),
            steps,
            data(mach_grid),
            data(cd_grid),
            len(mach_grid),
            REAL(area_over_2m),
            REAL(p0),
            REAL(t0),
            REAL(lapse),
            REAL(g_pad),
        )
    )


@njit(cache=True)
def closed_form_apogee(deployment, first, tables, air):
    """The closed form's second iteration at `deployment` from its first point (ts_closed_form_apogee)."""
    first, tables, air = real(first), real(tables), real(air)
    return np.float64(_ts_closed_form_apogee(REAL(deployment), data(first), data(tables), data(air)))


@njit(cache=True)
def closed_form_deployment(goal, bisections, first, tables, air):
    """The deployment in [0, 1] whose closed-form apogee is `goal` (ts_closed_form_deployment)."""
    first, tables, air = real(first), real(tables), real(air)
    return np.float64(_ts_closed_form_deployment(REAL(goal), bisections, data(first), data(tables), data(air)))


@njit(cache=True)
def predictive_decision(state, inputs, tables, out):
    """One predictive decision (ts_predictive_decision): state updated in place, out[0] the command,
    out[1] the predicted apogee; returns the state code."""
    state_c, inputs_c, tables_c, out_c = real(state), real(inputs), real(tables), real(out)
    code = _ts_predictive_decision(data(state_c), data(inputs_c), data(tables_c), data(out_c))
    if FLOAT_BUILD:  # the double build worked on the arrays themselves
        state[:], out[:] = widened(state_c), widened(out_c)
    return code
