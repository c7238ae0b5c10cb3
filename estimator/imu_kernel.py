"""FlightEstimator.step compiled for its most frequent case: a 1 ms step in flight whose only
samples are one accelerometer and one gyro sample, both good, the accelerometer passing its gate.

That is nine steps in ten of a flight (the barometers and the GPS come at 100 Hz and below), and
in Python it was the largest cost of the co-simulation. `imu_steps` runs such steps back to back
with the same arithmetic in the same order as estimator.flight (the Python loop stays the
reference, and what runs every other case and the FLOP count):

1. checks of both samples (newer than the last, finite, below 0.999 full scale, not stuck while
   moving faster than STUCK_MIN_SPEED_MPS);
2. attitude: q <- q + dt/2 q (x) (0, w - w_bias), normalised;
3. time update x = Ad x, P = Ad P Ad^T + Gd Q Gd^T (estimator.kalman_kernels.predict);
4. the accelerometer's vertical specific force f_up = -(row 3 of R(q)) . f, measured as
   z = f_up - g0 with row c: innovation, the gate nu^2 / s <= gate_nis, the scalar update;
5. the accelerometer-offset constraint, and the phase: burnout after BURNOUT_SAMPLES negative
   axial samples in boost, apogee at the first negative vertical speed in coast.

It stops before the first step that needs anything else (a bad sample, a rejection) and returns
how many steps it ran; the caller hands that step to the Python loop. Nothing of a step it did
not finish is kept.

State in `scalars` (floats), read and written back by estimator.flight:
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from estimator.kalman_kernels import innovation_scalar, predict, update_scalar

# indices into the scalars array
(ACC_LAST_T, ACC_REPEATS, ACC_USED, ACC_LAST_ACCEPT, GYRO_LAST_T, GYRO_REPEATS, GYRO_USED, LAST_ACCEL_S,
 BURNOUT_COUNT, PHASE, BURNOUT_T, APOGEE_T, RATIO_ACCEL, ACCEL_FRESH, N_SCALARS) = range(15)
BOOST, COAST = 1.0, 2.0
__doc__ += "    " + ", ".join(("ACC_LAST_T", "ACC_REPEATS", "ACC_USED", "ACC_LAST_ACCEPT", "GYRO_LAST_T",
                               "GYRO_REPEATS", "GYRO_USED", "LAST_ACCEL_S", "BURNOUT_COUNT", "PHASE", "BURNOUT_T",
                               "APOGEE_T (NaN: not yet)", "RATIO_ACCEL", "ACCEL_FRESH")) + "\n"


@njit(cache=True)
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


@njit(cache=True)
def imu_steps(times, accel, accel_t, gyro, gyro_t, x, P, q, scalars, accel_last, gyro_last, gyro_bias, dt,
              Ad_boost, GQG_boost, Ad_coast, GQG_coast, c_accel, r_boost, r_coast, g0, gate_nis, accel_range,
              gyro_range, stuck_min_speed, accel_stuck_samples, gyro_stuck_samples, accel_stale_s, offset_index,
              offset_limit, burnout_samples, x_out, var_out, ratio_out):
    """Run steps 0, 1, ... of `times` while each is the plain IMU case; returns (steps run, x, P).
    `q`, `scalars`, `accel_last` and `gyro_last` (the last sample values) are updated in place; row k of
    x_out, var_out (P's diagonal) and ratio_out (the accelerometer's test ratio) gets step k."""
    n = len(x)
    empty_b = np.empty((0, 0))
    empty_u = np.empty(0)
    done = 0
    for k in range(len(times)):
        t = times[k]
        # 1. checks (on the estimate before this step, as the Python loop)
        moving = abs(x[1]) > stuck_min_speed
        ok_a, rep_a = _sample_ok(accel[k], accel_last, accel_t[k], scalars[ACC_LAST_T], accel_range, moving,
                                 accel_stuck_samples, int(scalars[ACC_REPEATS]))
        ok_g, rep_g = _sample_ok(gyro[k], gyro_last, gyro_t[k], scalars[GYRO_LAST_T], gyro_range, moving,
                                 gyro_stuck_samples, int(scalars[GYRO_REPEATS]))
        if not (ok_a and ok_g):
            break
        # 2. attitude
        wx = gyro[k, 0] - gyro_bias[0]
        wy = gyro[k, 1] - gyro_bias[1]
        wz = gyro[k, 2] - gyro_bias[2]
        qw, qx, qy, qz = q[0], q[1], q[2], q[3]
        h = 0.5 * dt
        nw = qw + h * (-qx * wx - qy * wy - qz * wz)
        nx = qx + h * (qw * wx + qy * wz - qz * wy)
        ny = qy + h * (qw * wy - qx * wz + qz * wx)
        nz = qz + h * (qw * wz + qx * wy - qy * wx)
        inv = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        qw, qx, qy, qz = nw * inv, nx * inv, ny * inv, nz * inv
        # 3. time update
        accel_fresh = t - scalars[LAST_ACCEL_S] <= accel_stale_s
        boost = scalars[PHASE] == BOOST
        if boost:
            x_p, P_p = predict(x, P, Ad_boost, GQG_boost, empty_b, empty_u)
        else:
            x_p, P_p = predict(x, P, Ad_coast, GQG_coast, empty_b, empty_u)
        # 4. the accelerometer
        f0, f1, f2 = accel[k, 0], accel[k, 1], accel[k, 2]
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = qw * qw - qx * qx - qy * qy + qz * qz
        f_up = -(r20 * f0 + r21 * f1 + r22 * f2)
        predicted = 0.0
        for i in range(n):
            predicted += c_accel[i] * x_p[i]
        nu, s, Pc = innovation_scalar(x_p, P_p, f_up - g0, c_accel, r_boost if boost else r_coast, predicted, True)
        nis = nu * nu / s
        if nis > gate_nis:
            break
        x_u, P_u, _ = update_scalar(x_p, P_p, nu, s, Pc)
        # 5. constraint and phase
        if offset_index >= 0:
            value = x_u[offset_index]
            if abs(value) > offset_limit:
                x_u = x_u.copy()
                x_u[offset_index] = x_u[offset_index] * (offset_limit / abs(value))
        # commit the step
        x, P = x_u, P_u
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
        scalars[RATIO_ACCEL] = math.sqrt(nis / gate_nis)
        if boost:
            scalars[BURNOUT_COUNT] = scalars[BURNOUT_COUNT] + 1.0 if f0 < 0.0 else 0.0
            if scalars[BURNOUT_COUNT] >= burnout_samples:
                scalars[PHASE] = COAST
                scalars[BURNOUT_T] = t
        elif math.isnan(scalars[APOGEE_T]) and x[1] < 0.0:
            scalars[APOGEE_T] = t
        for i in range(n):
            x_out[k, i] = x[i]
            var_out[k, i] = P[i, i]
        ratio_out[k] = scalars[RATIO_ACCEL]
        done = k + 1
    return done, x, P
