"""The C apogee predictors and the predictive decision (airbrake/c/ts_predict.c), called from
compiled loops and from Python (as estimator.c_calls does for the estimator). The layouts of the
decision's arrays (the header's enums) and the drag tables' packing are airbrake.c_layout's.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from estimator.c_calls import FLOAT_BUILD, REAL, data, real, widened

_F, _L, _P = REAL, types.int64, types.voidptr
_ts_apogee_rk4 = types.ExternalFunction("ts_apogee_rk4", _F(_F, _F, _F, _L, _P, _P, _L, _F, _F, _F, _F, _F))
_ts_closed_form_apogee = types.ExternalFunction("ts_closed_form_apogee", _F(_F, _P, _P, _P))
_ts_closed_form_deployment = types.ExternalFunction("ts_closed_form_deployment", _F(_F, _L, _P, _P, _P))
_ts_predictive_decision = types.ExternalFunction("ts_predictive_decision", _L(_P, _P, _P, _P))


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
