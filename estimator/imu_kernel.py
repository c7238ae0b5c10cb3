"""FlightEstimator.step compiled for its most frequent case: a 1 ms step in flight whose samples
are one accelerometer and one gyro sample and, with the EKF, any of the barometers, all good and
all passing their gates.

That is nearly every step of a flight (the GPS comes at 1 Hz), and in Python it was the largest
cost of the co-simulation. `imu_steps` runs such steps back to back with the same arithmetic in
the same order as estimator.flight (the Python loop stays the reference, and is what runs every
other case and the FLOP count):

1. checks of both samples (newer than the last, finite, below 0.999 full scale, not stuck while
   moving faster than STUCK_MIN_SPEED_MPS);
2. attitude: q <- q + dt/2 q (x) (0, w - w_bias), normalised;
3. time update x = Ad x, P = Ad P Ad^T + Gd Q Gd^T (estimator.kalman_kernels.predict);
4. the accelerometer's vertical specific force f_up = -(row 3 of R(q)) . f, measured as
   z = f_up - g0 with row c: innovation, the gate nu^2 / s <= gate_nis, the scalar update;
4b. each barometer present (EKF): pressure through the barometric formula at the estimate,
   p = p0 (1 - L H / T0)^(g0 / (R L)) with H the geopotential height, H row dp/dh, R from the
   phase, times baro_deweight_factor above baro_deweight_mach while the accelerometer reports;
5. the accelerometer-offset constraint, and the phase: burnout after BURNOUT_SAMPLES negative
   axial samples in boost, apogee at the first negative vertical speed in coast.

It stops before the first step that needs anything else (a bad sample, a rejection) and returns
how many steps it ran; the caller hands that step to the Python loop. Nothing of a step it did
not finish is kept.

The estimator's bookkeeping travels in two float arrays, read and written back by
estimator.flight.FlightEstimator.imu_steps: `scalars` (indices ACC_* for the accelerometer's
health, GYRO_*, LAST_ACCEL_S, BURNOUT_COUNT, PHASE (BOOST or COAST), BURNOUT_T and APOGEE_T (NaN
until they happen), the test ratios RATIO_*, ACCEL_FRESH) and `baro_state` (a row per barometer,
columns BARO_*; BARO_P0 is NaN for a barometer never calibrated on the pad).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from estimator.kalman_kernels import innovation_into, predict_into, update_in_place

# indices into the scalars array
(ACC_LAST_T, ACC_REPEATS, ACC_USED, ACC_LAST_ACCEPT, GYRO_LAST_T, GYRO_REPEATS, GYRO_USED, LAST_ACCEL_S,
 BURNOUT_COUNT, PHASE, BURNOUT_T, APOGEE_T, RATIO_ACCEL, ACCEL_FRESH, RATIO_HEIGHT, N_SCALARS) = range(16)
BOOST, COAST = 1.0, 2.0


class ImuConstants(NamedTuple):
    """What imu_steps needs that is fixed for a flight (estimator.flight.FlightEstimator._imu_plan)."""

    dt: float
    Ad_boost: np.ndarray            # the phases' Ad and Gd Q Gd^T
    GQG_boost: np.ndarray
    Ad_coast: np.ndarray
    GQG_coast: np.ndarray
    c_accel: np.ndarray             # the accelerometer's C row
    r_accel_boost: float            # its R per phase
    r_accel_coast: float
    g0: float
    gate_nis: float
    accel_range: float
    gyro_range: float
    stuck_min_speed: float
    accel_stuck_samples: int
    gyro_stuck_samples: int
    accel_stale_s: float
    offset_index: int               # of a_off in x, -1 without one
    offset_limit: float
    burnout_samples: int
    baro_r_boost: float             # a barometer's R (Pa^2) per phase
    baro_r_coast: float
    t0_k: float                     # pad temperature (from lift-off)
    lapse: float
    pad_elevation_m: float
    r_air: float
    earth_radius_m: float
    deweight_mach: float
    deweight_factor: float
    p_min: float                    # the pressure range a barometer sample must be in
    p_max: float
    baro_stuck_samples: int

# ImuConstants as imu_steps takes them: one array of the scalars (SCALAR_FIELDS order; imu_steps
# unpacks them by position) and the matrices. A NamedTuple argument costs numba some 4 us per call
# to unbox, more than ten compiled steps.
MATRIX_FIELDS = ('Ad_boost', 'GQG_boost', 'Ad_coast', 'GQG_coast', 'c_accel')
SCALAR_FIELDS = ('dt', 'r_accel_boost', 'r_accel_coast', 'g0', 'gate_nis', 'accel_range', 'gyro_range',
                 'stuck_min_speed', 'accel_stuck_samples', 'gyro_stuck_samples', 'accel_stale_s',
                 'offset_index', 'offset_limit', 'burnout_samples', 'baro_r_boost', 'baro_r_coast', 't0_k',
                 'lapse', 'pad_elevation_m', 'r_air', 'earth_radius_m', 'deweight_mach', 'deweight_factor',
                 'p_min', 'p_max', 'baro_stuck_samples')
assert set(SCALAR_FIELDS) | set(MATRIX_FIELDS) == set(ImuConstants._fields)



# per barometer, rows of `baro_state`
(BARO_LAST_T, BARO_REPEATS, BARO_USED, BARO_LAST_ACCEPT, BARO_LAST_P, BARO_LAST_T_K, BARO_P0, N_BARO) = range(8)


@njit(cache=True, inline="always")
def _sample_ok(values, last_values, t, last_t, full_scale, moving, stuck_samples, repeats):
    """estimator.flight.FlightEstimator._valid for one IMU sample: (ok, repeats after it)."""
    if t <= last_t:
        return False, repeats
    worst = 0.0
    for i in range(3):
        v = values[i]
        if not math.isfinite(v):
            return False, repeats
        worst = max(worst, abs(v))
    if worst >= 0.999 * full_scale:
        return False, repeats
    same = moving and values[0] == last_values[0] and values[1] == last_values[1] and values[2] == last_values[2]
    repeats = repeats + 1 if same else 0
    return repeats < stuck_samples, repeats


@njit(cache=True, inline="always")
def _baro_ok(p, temp, last_p, last_temp, t, last_t, p_min, p_max, moving, stuck_samples, repeats):
    """_valid for one barometer sample (pressure, temperature): (ok, repeats after it)."""
    if t <= last_t or not (math.isfinite(p) and math.isfinite(temp)) or not (p_min < p < p_max):
        return False, repeats
    repeats = repeats + 1 if (moving and p == last_p and temp == last_temp) else 0
    return repeats < stuck_samples, repeats


@njit(cache=True, inline="always")
def pressure_row(h, H, p0, t0_k, lapse, pad_elevation_m, g0, r_air, earth_radius_m):
    """A barometer's pressure at the estimated height h (estimator.barometric: the geopotential
    height above the pad, then p = p0 (1 - L H / T0)^(g0 / (R L))); its H row, dp/dh, goes into
    H[0] (the rest of H stays 0)."""
    h0 = pad_elevation_m
    big_h = earth_radius_m * (h0 + h) / (earth_radius_m + h0 + h) - earth_radius_m * h0 / (earth_radius_m + h0)
    p_hat = p0 * (1.0 - lapse * big_h / t0_k) ** (g0 / (r_air * lapse))
    H[0] = -g0 * p_hat / (r_air * (t0_k - lapse * big_h))
    return p_hat


@njit(cache=True)
def imu_steps(times, accel, accel_t, gyro, gyro_t, baro, baro_t, baro_present, x, P, q, scalars, accel_last,
              gyro_last, baro_state, gyro_bias, c_scalars, c_Ad_boost,
              c_GQG_boost, c_Ad_coast, c_GQG_coast, c_c_accel, x_out, var_out, ratio_out, ratio_height_out, baro_used_out):
    """Run steps 0, 1, ... of `times` while each is the plain case; returns (steps run, x, P).
    Barometer j's sample of step k is baro[k, j] = (pressure, temperature) at baro_t[k, j] where
    baro_present[k, j]. `q`, `scalars`, `accel_last`, `gyro_last` (the last sample values) and
    `baro_state` (rows BARO_*) are updated in place; row k of x_out, var_out (P's diagonal),
    ratio_out and ratio_height_out (test ratios) and baro_used_out gets step k. The c_ arguments
    are the flight's constants (ImuConstants), as imu_steps_in_memory unpacks them from
    pack_constants' array."""
    c_dt = c_scalars[0]
    c_r_accel_boost = c_scalars[1]
    c_r_accel_coast = c_scalars[2]
    c_g0 = c_scalars[3]
    c_gate_nis = c_scalars[4]
    c_accel_range = c_scalars[5]
    c_gyro_range = c_scalars[6]
    c_stuck_min_speed = c_scalars[7]
    c_accel_stuck_samples = int(c_scalars[8])
    c_gyro_stuck_samples = int(c_scalars[9])
    c_accel_stale_s = c_scalars[10]
    c_offset_index = int(c_scalars[11])
    c_offset_limit = c_scalars[12]
    c_burnout_samples = int(c_scalars[13])
    c_baro_r_boost = c_scalars[14]
    c_baro_r_coast = c_scalars[15]
    c_t0_k = c_scalars[16]
    c_lapse = c_scalars[17]
    c_pad_elevation_m = c_scalars[18]
    c_r_air = c_scalars[19]
    c_earth_radius_m = c_scalars[20]
    c_deweight_mach = c_scalars[21]
    c_deweight_factor = c_scalars[22]
    c_p_min = c_scalars[23]
    c_p_max = c_scalars[24]
    c_baro_stuck_samples = int(c_scalars[25])
    n = len(x)
    n_baro = baro.shape[1]
    x, P = x.copy(), P.copy()                 # the committed estimate; x_u, P_u the step's
    x_u, P_u, AP, Pc, H = np.empty(n), np.empty((n, n)), np.empty((n, n)), np.empty(n), np.zeros(n)
    baro_repeats = np.empty(n_baro, dtype=np.int64)
    done = 0
    for k in range(len(times)):
        t = times[k]
        # 1. checks (on the estimate before this step, as the Python loop)
        moving = abs(x[1]) > c_stuck_min_speed
        ok_a, rep_a = _sample_ok(accel[k], accel_last, accel_t[k], scalars[ACC_LAST_T], c_accel_range, moving,
                                 c_accel_stuck_samples, int(scalars[ACC_REPEATS]))
        ok_g, rep_g = _sample_ok(gyro[k], gyro_last, gyro_t[k], scalars[GYRO_LAST_T], c_gyro_range, moving,
                                 c_gyro_stuck_samples, int(scalars[GYRO_REPEATS]))
        if not (ok_a and ok_g):
            break
        ok_b = True
        for j in range(n_baro):
            baro_repeats[j] = int(baro_state[j, BARO_REPEATS])
            if baro_present[k, j]:
                ok, baro_repeats[j] = _baro_ok(baro[k, j, 0], baro[k, j, 1], baro_state[j, BARO_LAST_P],
                                               baro_state[j, BARO_LAST_T_K], baro_t[k, j], baro_state[j, BARO_LAST_T],
                                               c_p_min, c_p_max, moving, c_baro_stuck_samples, baro_repeats[j])
                ok_b = ok_b and ok
        if not ok_b:
            break
        # 2. attitude
        wx = gyro[k, 0] - gyro_bias[0]
        wy = gyro[k, 1] - gyro_bias[1]
        wz = gyro[k, 2] - gyro_bias[2]
        qw, qx, qy, qz = q[0], q[1], q[2], q[3]
        h = 0.5 * c_dt
        nw = qw + h * (-qx * wx - qy * wy - qz * wz)
        nx = qx + h * (qw * wx + qy * wz - qz * wy)
        ny = qy + h * (qw * wy - qx * wz + qz * wx)
        nz = qz + h * (qw * wz + qx * wy - qy * wx)
        inv = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        qw, qx, qy, qz = nw * inv, nx * inv, ny * inv, nz * inv
        # 3. time update
        accel_fresh = t - scalars[LAST_ACCEL_S] <= c_accel_stale_s
        boost = scalars[PHASE] == BOOST
        if boost:
            predict_into(x, P, c_Ad_boost, c_GQG_boost, x_u, P_u, AP)
        else:
            predict_into(x, P, c_Ad_coast, c_GQG_coast, x_u, P_u, AP)
        # 4. the accelerometer
        f0, f1, f2 = accel[k, 0], accel[k, 1], accel[k, 2]
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = qw * qw - qx * qx - qy * qy + qz * qz
        f_up = -(r20 * f0 + r21 * f1 + r22 * f2)
        predicted = 0.0
        for i in range(n):
            predicted += c_c_accel[i] * x_u[i]
        r_accel = c_r_accel_boost if boost else c_r_accel_coast
        nu, s = innovation_into(x_u, P_u, f_up - c_g0, c_c_accel, r_accel, predicted, Pc)
        nis = nu * nu / s
        if nis > c_gate_nis:
            break
        ratio_accel = math.sqrt(nis / c_gate_nis)
        update_in_place(x_u, P_u, nu, s, Pc)
        # 4b. the barometers, in order
        ratio_height = scalars[RATIO_HEIGHT]
        rejected = False
        for j in range(n_baro):
            if not baro_present[k, j] or math.isnan(baro_state[j, BARO_P0]):
                continue                       # no sample, or never calibrated: nothing to use
            p0 = baro_state[j, BARO_P0]
            t_est = max(c_t0_k - c_lapse * x_u[0], 150.0)
            r_p = c_baro_r_boost if boost else c_baro_r_coast
            if accel_fresh:
                speed_of_sound = math.sqrt(1.4 * c_r_air * t_est)
                if abs(x_u[1]) > c_deweight_mach * speed_of_sound:
                    r_p = r_p * c_deweight_factor
            p_hat = pressure_row(x_u[0], H, p0, c_t0_k, c_lapse, c_pad_elevation_m, c_g0, c_r_air, c_earth_radius_m)
            nu, s = innovation_into(x_u, P_u, baro[k, j, 0], H, r_p, p_hat, Pc)
            nis = nu * nu / s
            if nis > c_gate_nis:
                rejected = True
                break
            ratio_height = math.sqrt(nis / c_gate_nis)
            update_in_place(x_u, P_u, nu, s, Pc)
        if rejected:
            break
        # 5. constraint and phase
        if c_offset_index >= 0:
            value = x_u[c_offset_index]
            if abs(value) > c_offset_limit:
                x_u[c_offset_index] = x_u[c_offset_index] * (c_offset_limit / abs(value))
        # commit the step (the buffers swap: the next step's x_u, P_u are free)
        x, x_u = x_u, x
        P, P_u = P_u, P
        q[0], q[1], q[2], q[3] = qw, qx, qy, qz
        for i in range(3):
            accel_last[i] = accel[k, i]
            gyro_last[i] = gyro[k, i]
        scalars[ACC_LAST_T] = accel_t[k]
        scalars[ACC_REPEATS] = rep_a
        scalars[GYRO_LAST_T] = gyro_t[k]
        scalars[GYRO_REPEATS] = rep_g
        scalars[GYRO_USED] += 1.0
        scalars[ACC_USED] += 1.0
        scalars[ACC_LAST_ACCEPT] = t
        scalars[LAST_ACCEL_S] = accel_t[k]
        scalars[ACCEL_FRESH] = 1.0 if accel_fresh else 0.0
        scalars[RATIO_ACCEL] = ratio_accel
        scalars[RATIO_HEIGHT] = ratio_height
        for j in range(n_baro):
            baro_used_out[k, j] = 0.0
            if baro_present[k, j]:
                baro_state[j, BARO_LAST_T] = baro_t[k, j]
                baro_state[j, BARO_REPEATS] = baro_repeats[j]
                baro_state[j, BARO_LAST_P] = baro[k, j, 0]
                baro_state[j, BARO_LAST_T_K] = baro[k, j, 1]
                if not math.isnan(baro_state[j, BARO_P0]):
                    baro_state[j, BARO_USED] += 1.0
                    baro_state[j, BARO_LAST_ACCEPT] = t
                    baro_used_out[k, j] = 1.0
        if boost:
            scalars[BURNOUT_COUNT] = scalars[BURNOUT_COUNT] + 1.0 if f0 < 0.0 else 0.0
            if scalars[BURNOUT_COUNT] >= c_burnout_samples:
                scalars[PHASE] = COAST
                scalars[BURNOUT_T] = t
        elif math.isnan(scalars[APOGEE_T]) and x[1] < 0.0:
            scalars[APOGEE_T] = t
        for i in range(n):
            x_out[k, i] = x[i]
            var_out[k, i] = P[i, i]
        ratio_out[k] = ratio_accel
        ratio_height_out[k] = ratio_height
        done = k + 1
    return done, x, P


# -- the same steps with everything in three arrays (a numba call costs ~0.5 us per array) --------
@njit(cache=True)
def memory_layout(n_baro):
    """Offsets in the state memory of q (4), the scalars (N_SCALARS), the accelerometer's and the
    gyro's last values (3 each), baro_state (n_baro x N_BARO) and the gyro bias (3), and its size
    (x and P travel on their own: imu_steps returns them anew)."""
    o_q = 0
    o_scalars = o_q + 4
    o_accel_last = o_scalars + N_SCALARS
    o_gyro_last = o_accel_last + 3
    o_baro = o_gyro_last + 3
    o_bias = o_baro + n_baro * N_BARO
    return o_q, o_scalars, o_accel_last, o_gyro_last, o_baro, o_bias, o_bias + 3


def pack_constants(c: ImuConstants) -> np.ndarray:
    """The constants as one array: SCALAR_FIELDS, then each of MATRIX_FIELDS flattened."""
    return np.concatenate([np.array([float(getattr(c, name)) for name in SCALAR_FIELDS])]
                          + [np.ravel(getattr(c, name)).astype(float) for name in MATRIX_FIELDS])


def log_width(n, n_baro):
    """Columns of the steps' log: x (n), P's diagonal (n), the accelerometer's and the height's
    test ratios, a used flag per barometer (n_baro), then the step's time and the accelerometer's
    and the gyro's used flags (log_time_column on)."""
    return 2 * n + 2 + n_baro + 3


def log_time_column(n, n_baro):
    return 2 * n + 2 + n_baro


@njit(cache=True)
def imu_steps_in_memory(times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, x, P, memory, constants,
                        log, row):
    """imu_steps with its in-place state in `memory` (memory_layout), its constants in
    `constants` (pack_constants) and row row + k of `log` (log_width columns) for step k."""
    done, x, P = _imu_steps_in_memory(times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, x, P, memory,
                                      constants, log, row)
    c_time = 2 * len(x) + 2 + baro.shape[1]
    for k in range(done):
        log[row + k, c_time] = times[k]
        log[row + k, c_time + 1] = 1.0
        log[row + k, c_time + 2] = 1.0
    return done, x, P


@njit(cache=True)
def _imu_steps_in_memory(times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, x, P, memory, constants,
                         log, row):
    n = len(x)
    n_baro = baro.shape[1]
    o_q, o_sc, o_al, o_gl, o_baro, o_bias, _ = memory_layout(n_baro)
    n_sc = len(SCALAR_FIELDS)
    m = n * n
    return imu_steps(times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, x, P, memory[o_q:o_q + 4],
                     memory[o_sc:o_sc + N_SCALARS], memory[o_al:o_al + 3], memory[o_gl:o_gl + 3],
                     memory[o_baro:o_bias].reshape((n_baro, N_BARO)), memory[o_bias:o_bias + 3],
                     constants[:n_sc], constants[n_sc:n_sc + m].reshape((n, n)),
                     constants[n_sc + m:n_sc + 2 * m].reshape((n, n)), constants[n_sc + 2 * m:n_sc + 3 * m].reshape((n, n)),
                     constants[n_sc + 3 * m:n_sc + 4 * m].reshape((n, n)), constants[n_sc + 4 * m:n_sc + 4 * m + n],
                     log[row:, 0:n], log[row:, n:2 * n], log[row:, 2 * n], log[row:, 2 * n + 1],
                     log[row:, 2 * n + 2:2 * n + 2 + n_baro])
