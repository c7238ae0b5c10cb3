"""FlightEstimator.step compiled for the pad: a step before lift-off whose samples are one
accelerometer and one gyro sample and (EKF) any of the barometers, all good and within the gate.

The pad is a second or more of 1 kHz steps before ignition, and in Python it was the largest cost
left in the estimator. `pad_steps` runs such steps back to back with the arithmetic and order of
estimator.flight (which stays the reference, and runs every other pad step):

1. checks of each sample (newer than the last, finite, accelerometer and gyro below 0.999 of full
   scale, pressure within its range); on the pad nothing counts as stuck;
2. the calibration: each sample's values summed into the 100 ms block of the step's time
   (`_Calibration.add`); lift-off detection on the accelerometer's axial reading: the kernel stops
   before the step that would detect it (`_lift_off` is Python's);
3. time update with the pad's Ad and Gd Q Gd^T;
4. zero-velocity and zero-acceleration pseudo-measurements (ZUPT_STD);
5. each barometer (EKF): its pressure through the barometric formula at the estimate, against the
   mean of its calibration so far as p0 and the default 288.15 K, gated;
6. the accelerometer-offset constraint.

It stops before the first step that needs anything else and returns how many steps it ran. The
calibration travels as arrays: `counts` (block x key), `sums` (block x key x 3), keys 0 the
accelerometer, 1 the gyro, 2 + j barometer j; `block_start` is NaN before the first block.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from estimator.imu_kernel import pressure_row
from estimator.kalman_kernels import innovation_into, predict_into, update_in_place

# the scalars array of pad_steps
(PAD_ACC_LAST_T, PAD_GYRO_LAST_T, PAD_LAUNCH_COUNT, PAD_BLOCK_START, PAD_N_BLOCKS, PAD_RATIO_HEIGHT,
 N_PAD_SCALARS) = range(7)
# per barometer, rows of `baro_state`
PB_LAST_T, PB_USED, PB_LAST_ACCEPT, N_PAD_BARO = range(4)
# the constants array
(PK_DT_BLOCK, PK_LAUNCH_ACCEL, PK_LAUNCH_SAMPLES, PK_ACCEL_RANGE, PK_GYRO_RANGE, PK_P_MIN, PK_P_MAX, PK_ZUPT_R,
 PK_V_INDEX, PK_A_INDEX, PK_BARO_R, PK_GATE, PK_T0, PK_LAPSE, PK_PAD_ELEVATION, PK_G0, PK_R_AIR, PK_EARTH_R,
 PK_OFFSET_INDEX, PK_OFFSET_LIMIT, N_PAD_CONSTANTS) = range(21)


@njit(cache=True, inline="always")
def _finite_below(values, n, full_scale):
    worst = 0.0
    for i in range(n):
        v = values[i]
        if not math.isfinite(v):
            return False
        worst = max(worst, abs(v))
    return worst < 0.999 * full_scale


@njit(cache=True, inline="always")
def _add(counts, sums, block, key, values, n):
    """One sample into its block's sums, in the order _Calibration.add sums them."""
    if counts[block, key] == 0:
        for i in range(n):
            sums[block, key, i] = values[i]
    else:
        for i in range(n):
            sums[block, key, i] = sums[block, key, i] + values[i]
    counts[block, key] += 1


@njit(cache=True, inline="always")
def _mean_first(counts, sums, n_blocks, key):
    """_Calibration.means(drop_newest=0)[key][0]: the totals over the blocks, block by block."""
    total = 0.0
    count = 0.0
    seen = False
    for b in range(n_blocks):
        if counts[b, key] == 0:
            continue
        if not seen:
            total, seen = sums[b, key, 0], True
        else:
            total = total + sums[b, key, 0]
        count += counts[b, key]
    return total / count


@njit(cache=True)
def pad_steps(times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, x, P, Ad, GQG, k, scalars, counts, sums,
              accel_last, gyro_last, baro_last, baro_state, x_out, var_out, ratio_height_out, baro_used_out):
    """Run steps 0, 1, ... of `times` while each is the plain pad case; returns (steps run, x, P).
    The arrays after P are updated in place (baro_last: each barometer's last pressure and
    temperature); row k of the outputs gets step k."""
    n = len(x)
    n_baro = baro.shape[1]
    block_s = k[PK_DT_BLOCK]
    capacity = counts.shape[0]
    c_unit = np.zeros(n)
    x, P = x.copy(), P.copy()                 # the committed estimate; x_u, P_u the step's
    x_u, P_u, AP, Pc, H = np.empty(n), np.empty((n, n)), np.empty((n, n)), np.empty(n), np.zeros(n)
    done = 0
    for step in range(len(times)):
        t = times[step]
        # 1. checks
        if accel_t[step] <= scalars[PAD_ACC_LAST_T] or not _finite_below(accel[step], 3, k[PK_ACCEL_RANGE]):
            break
        if gyro_t[step] <= scalars[PAD_GYRO_LAST_T] or not _finite_below(gyro[step], 3, k[PK_GYRO_RANGE]):
            break
        ok = True
        for j in range(n_baro):
            if present[step, j]:
                p, temp = baro[step, j, 0], baro[step, j, 1]
                if (baro_t[step, j] <= baro_state[j, PB_LAST_T] or not (math.isfinite(p) and math.isfinite(temp))
                        or not (k[PK_P_MIN] < p < k[PK_P_MAX])):
                    ok = False
        if not ok:
            break
        # 2. lift-off (Python's), then the calibration block of this step
        count = scalars[PAD_LAUNCH_COUNT] + 1.0 if accel[step, 0] > k[PK_LAUNCH_ACCEL] else 0.0
        if count >= k[PK_LAUNCH_SAMPLES]:
            break
        block_start = scalars[PAD_BLOCK_START]
        n_blocks = int(scalars[PAD_N_BLOCKS])
        if math.isnan(block_start) or t >= block_start + block_s:
            if n_blocks >= capacity:
                break
            block_start = t if math.isnan(block_start) else block_start + block_s * math.floor(
                (t - block_start) / block_s)
            n_blocks += 1
        block = n_blocks - 1
        # from here on the step goes through: the calibration first (the barometers' p0 needs it)
        saved_counts = counts[block].copy()
        saved_sums = sums[block].copy()
        _add(counts, sums, block, 0, accel[step], 3)
        _add(counts, sums, block, 1, gyro[step], 3)
        for j in range(n_baro):
            if present[step, j]:
                _add(counts, sums, block, 2 + j, baro[step, j], 2)
        # 3. time update, 4. zero-velocity and zero-acceleration updates
        predict_into(x, P, Ad, GQG, x_u, P_u, AP)
        for index in (int(k[PK_V_INDEX]), int(k[PK_A_INDEX])):
            if index < 0:
                continue
            c_unit[:] = 0.0
            c_unit[index] = 1.0
            z_hat = 0.0
            for i in range(n):
                z_hat += c_unit[i] * x_u[i]
            nu, s = innovation_into(x_u, P_u, 0.0, c_unit, k[PK_ZUPT_R], z_hat, Pc)
            update_in_place(x_u, P_u, nu, s, Pc)
        # 5. the barometers, in order
        ratio_height = scalars[PAD_RATIO_HEIGHT]
        rejected = False
        for j in range(n_baro):
            if not present[step, j]:
                continue
            p0 = _mean_first(counts, sums, n_blocks, 2 + j)
            p_hat = pressure_row(x_u[0], H, p0, k[PK_T0], k[PK_LAPSE], k[PK_PAD_ELEVATION], k[PK_G0], k[PK_R_AIR],
                                 k[PK_EARTH_R])
            nu, s = innovation_into(x_u, P_u, baro[step, j, 0], H, k[PK_BARO_R], p_hat, Pc)
            nis = nu * nu / s
            if nis > k[PK_GATE]:
                rejected = True
                break
            ratio_height = math.sqrt(nis / k[PK_GATE])
            update_in_place(x_u, P_u, nu, s, Pc)
        if rejected:
            counts[block] = saved_counts
            sums[block] = saved_sums
            break
        # 6. the offset constraint
        oi = int(k[PK_OFFSET_INDEX])
        if oi >= 0 and abs(x_u[oi]) > k[PK_OFFSET_LIMIT]:
            x_u[oi] = x_u[oi] * (k[PK_OFFSET_LIMIT] / abs(x_u[oi]))
        # commit (the buffers swap)
        x, x_u = x_u, x
        P, P_u = P_u, P
        scalars[PAD_ACC_LAST_T] = accel_t[step]
        scalars[PAD_GYRO_LAST_T] = gyro_t[step]
        scalars[PAD_LAUNCH_COUNT] = count
        scalars[PAD_BLOCK_START] = block_start
        scalars[PAD_N_BLOCKS] = n_blocks
        scalars[PAD_RATIO_HEIGHT] = ratio_height
        for i in range(3):
            accel_last[i] = accel[step, i]
            gyro_last[i] = gyro[step, i]
        for j in range(n_baro):
            baro_used_out[step, j] = 0.0
            if present[step, j]:
                baro_state[j, PB_LAST_T] = baro_t[step, j]
                baro_state[j, PB_USED] += 1.0
                baro_state[j, PB_LAST_ACCEPT] = t
                baro_last[j, 0] = baro[step, j, 0]
                baro_last[j, 1] = baro[step, j, 1]
                baro_used_out[step, j] = 1.0
        for i in range(n):
            x_out[step, i] = x[i]
            var_out[step, i] = P[i, i]
        ratio_height_out[step] = ratio_height
        done = step + 1
    return done, x, P


# -- the same steps with everything in three arrays (as imu_kernel.imu_steps_in_memory) -------------
PK_CAPACITY = N_PAD_CONSTANTS          # the constants array: the scalars above, the calibration's
N_PAD_SCALAR_CONSTANTS = PK_CAPACITY + 1   # block capacity, then the pad's Ad and Gd Q Gd^T (n x n each)


@njit(cache=True)
def pad_memory_layout(n_baro, capacity):
    """Offsets in the pad state memory of the scalars, the accelerometer's and the gyro's last
    values (3 each), each barometer's last values (n_baro x 2), baro_state (n_baro x N_PAD_BARO),
    the calibration's counts (capacity x keys) and sums (capacity x keys x 3), and its size."""
    keys = 2 + n_baro
    o_accel = N_PAD_SCALARS
    o_gyro = o_accel + 3
    o_baro_last = o_gyro + 3
    o_baro = o_baro_last + 2 * n_baro
    o_counts = o_baro + N_PAD_BARO * n_baro
    o_sums = o_counts + capacity * keys
    return o_accel, o_gyro, o_baro_last, o_baro, o_counts, o_sums, o_sums + 3 * capacity * keys


@njit(cache=True)
def pad_steps_in_memory(times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, x, P, memory, constants,
                        log, row):
    """pad_steps with its in-place state in `memory` (pad_memory_layout), its constants in
    `constants` and row row + k of `log` (imu_kernel.log_width columns) for step k; the
    accelerometer and the gyro are not used on the pad (their used flags stay 0)."""
    n = len(x)
    n_baro = baro.shape[1]
    keys = 2 + n_baro
    capacity = int(constants[PK_CAPACITY])
    o_accel, o_gyro, o_baro_last, o_baro, o_counts, o_sums, _ = pad_memory_layout(n_baro, capacity)
    m = n * n
    c0 = N_PAD_SCALAR_CONSTANTS
    done, x, P = pad_steps(times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, x, P,
                           constants[c0:c0 + m].reshape((n, n)), constants[c0 + m:c0 + 2 * m].reshape((n, n)),
                           constants, memory[:N_PAD_SCALARS], memory[o_counts:o_sums].reshape((capacity, keys)),
                           memory[o_sums:o_sums + 3 * capacity * keys].reshape((capacity, keys, 3)),
                           memory[o_accel:o_accel + 3], memory[o_gyro:o_gyro + 3],
                           memory[o_baro_last:o_baro].reshape((n_baro, 2)),
                           memory[o_baro:o_counts].reshape((n_baro, N_PAD_BARO)),
                           log[row:, 0:n], log[row:, n:2 * n], log[row:, 2 * n + 1],
                           log[row:, 2 * n + 2:2 * n + 2 + n_baro])
    c_time = 2 * n + 2 + n_baro
    for k in range(done):
        log[row + k, c_time] = times[k]
    return done, x, P
