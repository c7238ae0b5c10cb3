"""The C flight code (estimator/c/, airbrake/c/) called from compiled loops and from Python.

Each wrapper is a numba function around one C function of the host library (estimator.c_library):
numba resolves the C symbol by name once the library is loaded, so a cached loop stays valid in
every process, and a call costs what a compiled call costs. Arrays travel as pointers to their data.

The library computes in the precision it was built in (TELLSIM_FLIGHT_REAL, estimator.c_library):
double, the default, takes the callers' float64 arrays as they are; the float build (IEEE single,
as the Cortex-M4F's FPU) gets float32 copies of the estimate, the samples and the constants, and its
results are widened back. Its bookkeeping (times, the flight and pad state, the log) is double in both builds,
the times exact as a chip's integer ticks, its values floats held exactly: a flight computer whose
every step is the C's carries its estimate in single precision from one call to the next.
"""

from __future__ import annotations

import numpy as np
from llvmlite import binding, ir
from numba import njit, types
from numba.extending import intrinsic

from estimator import c_library, numba_cache

c_library.load()  # before any loop that calls it is compiled or read from the cache,
binding.load_library_permanently(str(c_library.library_path()))  # and its symbols known to the JIT
numba_cache.ensure_precision(c_library.REAL)  # and those loops from this precision's cache

FLOAT_BUILD = c_library.REAL == "float"
REAL = types.float32 if FLOAT_BUILD else types.float64  # C's ts_real
_P = types.voidptr
_L = types.int64  # C long on the LP64 hosts tellsim runs on
_ts_flight_steps = types.ExternalFunction("ts_flight_steps", _L(_L, _L, _L, *[_P] * 15, _L))
_ts_pad_steps = types.ExternalFunction("ts_pad_steps", _L(_L, _L, _L, *[_P] * 15, _L))
_ts_predict = types.ExternalFunction("ts_predict", types.void(_L, _L, *[_P] * 9))
_ts_innovation_variance = types.ExternalFunction("ts_innovation_variance", REAL(_L, _P, _P, REAL, _P))
_ts_dot = types.ExternalFunction("ts_dot", REAL(_L, _P, _P))
_ts_update = types.ExternalFunction("ts_update", types.void(_L, _P, _P, REAL, REAL, *[_P] * 4))


@intrinsic
def data(typingctx, array):
    """The address of a C-contiguous array of C's ts_real (or of bytes: bool) as C's void*; any
    other array is a typing error when the caller compiles (C would misread its bytes)."""
    if not (isinstance(array, types.Array) and array.layout == "C" and array.dtype in (REAL, types.boolean)):
        raise TypeError(f"the flight code takes C-contiguous {REAL} arrays, not {array}")

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.bitcast(ary.data, ir.IntType(8).as_pointer())

    return types.voidptr(array), codegen


@intrinsic
def double(typingctx, array):
    """The address of a C-contiguous float64 array's first element, as C's double* (void*)."""
    if not (isinstance(array, types.Array) and array.layout == "C" and array.dtype == types.float64):
        raise TypeError(f"the flight code's times, state and log are C-contiguous float64 arrays, not {array}")

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.bitcast(ary.data, ir.IntType(8).as_pointer())

    return types.voidptr(array), codegen


@njit(cache=True, inline="always")
def real(array):
    """The array as C's ts_real, C-contiguous: itself in the double build, a float32 copy in float."""
    if FLOAT_BUILD:
        return np.ascontiguousarray(array).astype(np.float32)
    return np.ascontiguousarray(array)


@njit(cache=True, inline="always")
def real_copy(array):
    """A copy the C may change: of the array itself (double build) or its float32 copy."""
    if FLOAT_BUILD:
        return np.ascontiguousarray(array).astype(np.float32)
    return np.ascontiguousarray(array).copy()


@njit(cache=True, inline="always")
def widened(array):
    """A C result as float64 (a copy in the float build, the array itself in double)."""
    if FLOAT_BUILD:
        return array.astype(np.float64)
    return array


@njit(cache=True, inline="always")
def _steps(function, samples, x, P, memory, constants, log, row, in_place):
    """The estimate, the samples' values and the constants in the build's precision; the times, the
    state memory and the log are double in every build (estimator/c/ts_estimator.h). `samples`:
    (times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, gps, gps_t), one row or entry per step
    (gps_t NaN: no GPS fix in that step). in_place: the C steps x and P themselves (double build;
    the float build always steps float32 copies)."""
    times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, gps, gps_t = samples
    if in_place:
        x_c, P_c = real(x), real(P)
    else:
        x_c, P_c = real_copy(x), real_copy(P)
    accel_c, gyro_c, baro_c, constants_c = real(accel), real(gyro), real(baro), real(constants)
    times_c, accel_t_c, gyro_t_c = (
        np.ascontiguousarray(times),
        np.ascontiguousarray(accel_t),
        np.ascontiguousarray(gyro_t),
    )
    baro_t_c, present_c = np.ascontiguousarray(baro_t), np.ascontiguousarray(present)
    gps_c, gps_t_c = real(gps), np.ascontiguousarray(gps_t)
    arguments = (len(times), len(x), baro.shape[1], double(times_c), data(accel_c), double(accel_t_c), data(gyro_c),
                 double(gyro_t_c), data(baro_c), double(baro_t_c), data(present_c), data(gps_c), double(gps_t_c),
                 data(x_c), data(P_c), double(memory), data(constants_c), double(log), row)  # fmt: skip
    done = _ts_flight_steps(*arguments) if function == 0 else _ts_pad_steps(*arguments)
    return done, widened(x_c), widened(P_c)


@njit(cache=True)
def flight_steps(samples, x, P, memory, constants, log, row):
    """ts_flight_steps over these steps (`samples` as _steps takes them): returns (steps run, x, P),
    x and P new arrays (the inputs are not changed); memory (the flight state) and log rows row...
    are updated in place."""
    return _steps(0, samples, x, P, memory, constants, log, row, False)


@njit(cache=True)
def flight_steps_into(samples, x, P, memory, constants, log, row):
    """flight_steps with x and P stepped in place (C-contiguous float64; the float build returns
    new arrays, as flight_steps): for a loop that owns its estimate (sim.stretch_kernels), so that
    a period makes no copies of it. Returns (steps run, x, P)."""
    return _steps(0, samples, x, P, memory, constants, log, row, True)


@njit(cache=True)
def pad_steps(samples, x, P, memory, constants, log, row):
    """ts_pad_steps over these steps, as flight_steps."""
    return _steps(1, samples, x, P, memory, constants, log, row, False)


@njit(cache=True)
def pad_steps_into(samples, x, P, memory, constants, log, row):
    """ts_pad_steps over these steps, as flight_steps_into."""
    return _steps(1, samples, x, P, memory, constants, log, row, True)


@njit(cache=True)
def predict(x, P, Ad, GQG, Bd, u):
    """(P1)-(P2) (ts_predict); Bd and u of size 0 mean no input. Returns new (x, P)."""
    n = len(x)
    x_c, P_c, Ad_c, GQG_c, Bd_c, u_c = real(x), real(P), real(Ad), real(GQG), real(Bd), real(u)
    x_out, P_out, AP = (
        np.empty(n, dtype=x_c.dtype),
        np.empty((n, n), dtype=x_c.dtype),
        np.empty((n, n), dtype=x_c.dtype),
    )
    _ts_predict(
        n,
        len(u),
        data(x_c),
        data(P_c),
        data(Ad_c),
        data(GQG_c),
        data(Bd_c),
        data(u_c),
        data(x_out),
        data(P_out),
        data(AP),
    )
    return widened(x_out), widened(P_out)


@njit(cache=True)
def innovation_scalar(x, P, y, c, r, predicted, use_predicted):
    """(nu, s, P c) for one scalar measurement; nu = y - c^T x, or y - predicted (an EKF's h(x))."""
    x_c, P_c, c_c = real(x), real(P), real(c)
    Pc = np.empty(len(x), dtype=x_c.dtype)
    s = _ts_innovation_variance(len(x), data(P_c), data(c_c), REAL(r), data(Pc))
    if FLOAT_BUILD:
        nu = np.float64(
            np.float32(y) - (np.float32(predicted) if use_predicted else _ts_dot(len(x), data(c_c), data(x_c)))
        )
    else:
        nu = y - (predicted if use_predicted else _ts_dot(len(x), data(c_c), data(x_c)))
    return nu, np.float64(s), widened(Pc)


@njit(cache=True)
def update_scalar(x, P, nu, s, Pc):
    """(C1')-(C3'): returns new (x, P, k)."""
    n = len(x)
    x_c, P_c, Pc_c = real(x), real(P), real(Pc)
    x_out, P_out, k = np.empty(n, dtype=x_c.dtype), np.empty((n, n), dtype=x_c.dtype), np.empty(n, dtype=x_c.dtype)
    _ts_update(n, data(x_c), data(P_c), REAL(nu), REAL(s), data(Pc_c), data(x_out), data(P_out), data(k))
    return widened(x_out), widened(P_out), widened(k)
