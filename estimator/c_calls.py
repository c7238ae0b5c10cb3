"""The C flight code (estimator/c/, airbrake/c/) called from compiled loops and from Python.

Each wrapper is a numba function around one C function of the host library (estimator.c_library):
numba resolves the C symbol by name once the library is loaded, so a cached loop stays valid in
every process, and a call costs what a compiled call costs. Arrays travel as pointers to their data:
every array handed over must be C-contiguous float64 (bool for `present`), which the callers'
arrays are (np.ascontiguousarray makes sure where it costs nothing).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from estimator import c_library

c_library.load()          # before any loop that calls it is compiled or read from the cache

_P = types.voidptr
_L = types.int64          # C long on the LP64 hosts tellsim runs on
_ts_flight_steps = types.ExternalFunction("ts_flight_steps", _L(_L, _L, _L, *[_P] * 13, _L))
_ts_pad_steps = types.ExternalFunction("ts_pad_steps", _L(_L, _L, _L, *[_P] * 13, _L))
_ts_predict = types.ExternalFunction("ts_predict", types.void(_L, _L, *[_P] * 9))
_ts_innovation_variance = types.ExternalFunction("ts_innovation_variance", types.float64(_L, _P, _P, types.float64, _P))
_ts_dot = types.ExternalFunction("ts_dot", types.float64(_L, _P, _P))
_ts_update = types.ExternalFunction("ts_update", types.void(_L, _P, _P, types.float64, types.float64, *[_P] * 4))


@intrinsic
def data(typingctx, array):
    """The address of a C-contiguous float64 (or bool) array's first element, as C's void*; any
    other array is a typing error when the caller compiles (C would read its bytes as doubles)."""
    if not (isinstance(array, types.Array) and array.layout == "C"
            and array.dtype in (types.float64, types.boolean)):
        raise TypeError(f"the flight code takes C-contiguous float64 arrays, not {array}")

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.bitcast(ary.data, ir.IntType(8).as_pointer())

    return types.voidptr(array), codegen


@njit(cache=True)
def flight_steps(times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, x, P, memory, constants, log, row):
    """ts_flight_steps over these steps: returns (steps run, x, P), x and P new arrays (the inputs are
    not changed); memory (the flight state) and log rows row... are updated in place."""
    x, P = x.copy(), P.copy()
    times, accel, accel_t = np.ascontiguousarray(times), np.ascontiguousarray(accel), np.ascontiguousarray(accel_t)
    gyro, gyro_t, baro = np.ascontiguousarray(gyro), np.ascontiguousarray(gyro_t), np.ascontiguousarray(baro)
    baro_t, present = np.ascontiguousarray(baro_t), np.ascontiguousarray(present)
    done = _ts_flight_steps(len(times), len(x), baro.shape[1], data(times), data(accel), data(accel_t), data(gyro),
                            data(gyro_t), data(baro), data(baro_t), data(present), data(x), data(P), data(memory),
                            data(constants), data(log), row)
    return done, x, P


@njit(cache=True)
def pad_steps(times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, x, P, memory, constants, log, row):
    """ts_pad_steps over these steps, as flight_steps."""
    x, P = x.copy(), P.copy()
    times, accel, accel_t = np.ascontiguousarray(times), np.ascontiguousarray(accel), np.ascontiguousarray(accel_t)
    gyro, gyro_t, baro = np.ascontiguousarray(gyro), np.ascontiguousarray(gyro_t), np.ascontiguousarray(baro)
    baro_t, present = np.ascontiguousarray(baro_t), np.ascontiguousarray(present)
    done = _ts_pad_steps(len(times), len(x), baro.shape[1], data(times), data(accel), data(accel_t), data(gyro),
                         data(gyro_t), data(baro), data(baro_t), data(present), data(x), data(P), data(memory),
                         data(constants), data(log), row)
    return done, x, P


@njit(cache=True)
def predict(x, P, Ad, GQG, Bd, u):
    """(P1)-(P2) (ts_predict); Bd and u of size 0 mean no input. Returns new (x, P)."""
    n = len(x)
    x, P = np.ascontiguousarray(x), np.ascontiguousarray(P)
    Ad, GQG, Bd, u = np.ascontiguousarray(Ad), np.ascontiguousarray(GQG), np.ascontiguousarray(Bd), np.ascontiguousarray(u)
    x_out, P_out, AP = np.empty(n), np.empty((n, n)), np.empty((n, n))
    _ts_predict(n, len(u), data(x), data(P), data(Ad), data(GQG), data(Bd), data(u), data(x_out), data(P_out), data(AP))
    return x_out, P_out


@njit(cache=True)
def innovation_scalar(x, P, y, c, r, predicted, use_predicted):
    """(nu, s, P c) for one scalar measurement; nu = y - c^T x, or y - predicted (an EKF's h(x))."""
    x, P, c = np.ascontiguousarray(x), np.ascontiguousarray(P), np.ascontiguousarray(c)
    Pc = np.empty(len(x))
    s = _ts_innovation_variance(len(x), data(P), data(c), r, data(Pc))
    nu = y - (predicted if use_predicted else _ts_dot(len(x), data(c), data(x)))
    return nu, s, Pc


@njit(cache=True)
def update_scalar(x, P, nu, s, Pc):
    """(C1')-(C3'): returns new (x, P, k)."""
    n = len(x)
    x, P, Pc = np.ascontiguousarray(x), np.ascontiguousarray(P), np.ascontiguousarray(Pc)
    x_out, P_out, k = np.empty(n), np.empty((n, n)), np.empty(n)
    _ts_update(n, data(x), data(P), nu, s, data(Pc), data(x_out), data(P_out), data(k))
    return x_out, P_out, k
