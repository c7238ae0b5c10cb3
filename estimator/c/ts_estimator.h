/* tellsim flight computer: the default estimator's steps (estimator/flight.py's FlightEstimator.step,
 * for its common cases), in one fixed layout of state the caller owns.
 *
 * ts_flight_steps runs 1 ms steps in flight, ts_pad_steps steps on the pad, back to back, each step
 * with at most one accelerometer and one gyro sample, any barometer samples and at most one GPS fix
 * (a NaN time: no sample of it in that step, as a fault that drops it leaves; the checks and the
 * gate's health rules are the C's, on the pad as in flight). Each returns how many steps it ran; the
 * pad steps stop before a lift-off they cannot hand over (TS_PK_LIFT_OFF 0, or fewer than three
 * calibration blocks): the caller's reference loop takes that step. Nothing of a step not finished
 * is kept.
 *
 * Flight steps (thesis 2.6; estimator/flight.py):
 *   1. checks: newer than the last, finite, below 0.999 of full scale, not stuck while moving faster
 *      than stuck_min_speed (the IMU) or the pressure within [p_min, p_max] (barometers); a sample
 *      that fails them is counted invalid and skipped (no gyro: the attitude holds; no
 *      accelerometer: no update, and burnout is then an estimated acceleration below -g0 more than
 *      1 s after lift-off, once the accelerometer has not been used for 0.1 s);
 *   2. attitude: q <- q + dt/2 q (x) (0, w - w_bias), normalised;
 *   3. time update with the phase's Ad and Gd Q Gd^T;
 *   4. the accelerometer's vertical specific force f_up = -(row 3 of R(q)) . f, measured as
 *      z = f_up - g0: innovation, the gate and the health rules (below), the scalar update;
 *   4b. each calibrated barometer: p = p0 (1 - L H / T0)^(g0 / (R L)) at the estimated geopotential
 *      height H, dp/dh as its row, R deweighted above deweight_mach while the accelerometer reports;
 *      the gate and the health rules;
 *   4c. the GPS fix: its height above the pad's GPS height (the first fix sets it) plus v times the
 *      latency, gated with the health rules; then its vertical speed plus a times the latency, gated;
 *   5. the accelerometer-offset constraint; burnout after burnout_samples negative axial samples in
 *      boost, apogee at the first negative vertical speed in coast.
 * The gate and the health rules (FlightEstimator._gate): a measurement with nu^2 / s <= gate_nis is
 * used, except from a dropped source until readmit_after agree in a row; a rejected one is skipped,
 * and after drop_after rejections in a row its source is dropped if another source of its quantity
 * (another barometer, the GPS height) was used within 0.25 s, or else forced: P grows along its row H
 * by nu^2 / (H . H) and it is used until it agrees again.
 * Pad steps: the checks (as in flight, not moving), each good sample into the calibration's 100 ms
 * block, the time update, zero velocity and acceleration pseudo-measurements, the barometers against
 * the calibration's mean so far, a GPS fix as in flight, each gated with the health rules, the offset
 * constraint; lift-off after launch_samples accelerometer samples above launch_accel in a row.
 *
 * Types: the estimate (x, P) and the samples' values (accel, gyro, baro) are ts_real, the build's
 * precision, and so are the constants. The bookkeeping is double in every build: the times (exact,
 * as a chip's integer ticks would be), the flight and pad state (`memory`: a float build's values
 * sit in it exactly, and are computed in float) and the log. Arrays are row-major; `present` is one byte per
 * (step, barometer). The index lists below are the state's layout: estimator/flight_layout.py reads
 * the same numbers from this header and the library's ts_layout, and refuses to run on a mismatch. */
#ifndef TS_ESTIMATOR_H
#define TS_ESTIMATOR_H

#include "ts_real.h"

#define TS_MAX_BARO 6
#define TS_MAX_KEYS (2 + TS_MAX_BARO)

/* flight state: q (4), the scalars (TS_N_SCALARS), the accelerometer's and the gyro's last values
 * (3 each), one row of TS_N_BARO per barometer, the gyro bias (3), the GPS's last values (6);
 * TS_GPS_H0 is the GPS height of the pad (NaN until its first fix sets it), TS_T0_K the pad
 * temperature the barometric formula starts from (set at lift-off) */
enum ts_scalar { TS_ACC_LAST_T, TS_ACC_REPEATS, TS_ACC_USED, TS_ACC_LAST_ACCEPT, TS_GYRO_LAST_T, TS_GYRO_REPEATS,
                 TS_GYRO_USED, TS_LAST_ACCEL_S, TS_BURNOUT_COUNT, TS_PHASE, TS_BURNOUT_T, TS_APOGEE_T, TS_RATIO_ACCEL,
                 TS_ACCEL_FRESH, TS_RATIO_HEIGHT, TS_ACC_DROPPED, TS_ACC_FORCED, TS_ACC_AGREEING,
                 TS_ACC_REJECTED_IN_ROW, TS_ACC_REJECTED, TS_GPS_LAST_ACCEPT, TS_ACC_INVALID, TS_ACC_LAST_VALID,
                 TS_GYRO_INVALID, TS_GYRO_LAST_VALID, TS_GYRO_LAST_ACCEPT, TS_LAUNCH_T, TS_STEPS, TS_GPS_LAST_T,
                 TS_GPS_REPEATS, TS_GPS_USED, TS_GPS_INVALID, TS_GPS_LAST_VALID, TS_GPS_H0, TS_GPS_DROPPED,
                 TS_GPS_FORCED, TS_GPS_AGREEING, TS_GPS_REJECTED_IN_ROW, TS_GPS_REJECTED, TS_RATIO_VELOCITY,
                 TS_T0_K, TS_N_SCALARS };
enum ts_baro { TS_BARO_LAST_T, TS_BARO_REPEATS, TS_BARO_USED, TS_BARO_LAST_ACCEPT, TS_BARO_LAST_P, TS_BARO_LAST_T_K,
               TS_BARO_P0, TS_BARO_DROPPED, TS_BARO_FORCED, TS_BARO_AGREEING, TS_BARO_REJECTED_IN_ROW,
               TS_BARO_REJECTED, TS_BARO_INVALID, TS_BARO_LAST_VALID, TS_N_BARO };
/* a source's health, in the order the accelerometer's and the GPS's scalars and a barometer's row
 * hold it from TS_ACC_DROPPED, TS_GPS_DROPPED and TS_BARO_DROPPED on (FlightEstimator._gate's
 * SourceHealth fields) */
enum ts_health { TS_H_DROPPED, TS_H_FORCED, TS_H_AGREEING, TS_H_REJECTED_IN_ROW, TS_H_REJECTED };
#define TS_BOOST R(1.0)
#define TS_COAST R(2.0)
/* the flight constants: these scalars, then Ad_boost, GQG_boost, Ad_coast, GQG_coast (n x n each), the
 * accelerometer's C row, the height's and the vertical speed's (n each) */
enum ts_constant { TS_K_DT, TS_K_R_ACCEL_BOOST, TS_K_R_ACCEL_COAST, TS_K_G0, TS_K_GATE_NIS, TS_K_ACCEL_RANGE,
                   TS_K_GYRO_RANGE, TS_K_STUCK_MIN_SPEED, TS_K_ACCEL_STUCK_SAMPLES, TS_K_GYRO_STUCK_SAMPLES,
                   TS_K_ACCEL_STALE_S, TS_K_OFFSET_INDEX, TS_K_OFFSET_LIMIT, TS_K_BURNOUT_SAMPLES, TS_K_BARO_R_BOOST,
                   TS_K_BARO_R_COAST, TS_K_LAPSE, TS_K_PAD_ELEVATION_M, TS_K_R_AIR, TS_K_EARTH_RADIUS_M,
                   TS_K_DEWEIGHT_MACH, TS_K_DEWEIGHT_FACTOR, TS_K_P_MIN, TS_K_P_MAX, TS_K_BARO_STUCK_SAMPLES,
                   TS_K_DROP_AFTER, TS_K_READMIT_AFTER, TS_K_A_INDEX, TS_K_GPS_LATENCY_S, TS_K_GPS_R_HEIGHT_BOOST,
                   TS_K_GPS_R_HEIGHT_COAST, TS_K_GPS_R_VZ_BOOST, TS_K_GPS_R_VZ_COAST, TS_K_GPS_STUCK_SAMPLES,
                   TS_N_CONSTANTS };

/* pad state: the scalars (TS_N_PAD_SCALARS), the calibration's counts (TS_CAL_SLOTS x keys) and sums
 * (TS_CAL_SLOTS x keys x 3; keys: 0 the accelerometer, 1 the gyro, 2 + j barometer j), then the flight
 * state (as ts_flight_steps takes it): the sources' bookkeeping and health on the pad are its, and
 * the lift-off hands the estimate over to it. TS_PAD_DT_S is the loop's step in double (the launch
 * time's arithmetic); TS_PAD_LIFTED_OFF is 1 once the steps lifted off (the pad state is then
 * finished: the flight state holds the estimator's, and the caller goes on with ts_flight_steps). */
enum ts_pad_scalar { TS_PAD_LAUNCH_COUNT, TS_PAD_BLOCK_START, TS_PAD_N_BLOCKS, TS_PAD_DT_S, TS_PAD_LIFTED_OFF,
                     TS_N_PAD_SCALARS };
/* the calibration in fixed memory: the sums of every 100 ms block but the newest two (in block
 * order), the second-newest block and the newest */
enum ts_cal_slot { TS_CAL_OLDER, TS_CAL_PREVIOUS, TS_CAL_CURRENT, TS_CAL_SLOTS };
/* the pad constants: these, then the pad's Ad and GQG (n x n each), P at lift-off (its diagonal, n),
 * then the flight constants (as ts_flight_steps takes them). TS_PK_GROUND_T: the pad temperature
 * the configuration gives (0: the barometers' mean); TS_PK_LIFT_OFF: 1 if the lift-off is the C's
 * (else the steps stop before it) */
enum ts_pad_constant { TS_PK_DT_BLOCK, TS_PK_LAUNCH_ACCEL, TS_PK_LAUNCH_SAMPLES, TS_PK_ACCEL_RANGE, TS_PK_GYRO_RANGE,
                       TS_PK_P_MIN, TS_PK_P_MAX, TS_PK_ZUPT_R, TS_PK_V_INDEX, TS_PK_A_INDEX, TS_PK_BARO_R, TS_PK_GATE,
                       TS_PK_T0, TS_PK_LAPSE, TS_PK_PAD_ELEVATION, TS_PK_G0, TS_PK_R_AIR, TS_PK_EARTH_R,
                       TS_PK_OFFSET_INDEX, TS_PK_OFFSET_LIMIT, TS_PK_GROUND_T, TS_PK_LIFT_OFF,
                       TS_PK_GPS_R_HEIGHT, TS_PK_GPS_R_VZ, TS_N_PAD_CONSTANTS };

/* the log: row + k gets step k: x (n), P's diagonal (n), the accelerometer's and the height's test
 * ratios, a used flag per barometer, the step's time, the accelerometer's and the gyro's used flags,
 * the vertical speed's test ratio and the GPS's used flag */
#define TS_LOG_WIDTH(n, n_baro) (2 * (n) + 2 + (n_baro) + 5)

long ts_flight_steps(long n_steps, long n, long n_baro, const double *times, const ts_real *accel,
                     const double *accel_t, const ts_real *gyro, const double *gyro_t, const ts_real *baro,
                     const double *baro_t, const unsigned char *present, const ts_real *gps, const double *gps_t,
                     ts_real *x, ts_real *P, double *memory, const ts_real *constants, double *log, long row);
long ts_pad_steps(long n_steps, long n, long n_baro, const double *times, const ts_real *accel,
                  const double *accel_t, const ts_real *gyro, const double *gyro_t, const ts_real *baro,
                  const double *baro_t, const unsigned char *present, const ts_real *gps, const double *gps_t,
                  ts_real *x, ts_real *P, double *memory, const ts_real *constants, double *log, long row);

/* the barometric formula at the estimated height h above the pad: the pressure, and dp/dh into *dp_dh */
ts_real ts_pressure_at(ts_real h, ts_real p0, ts_real t0_k, ts_real lapse, ts_real pad_elevation_m, ts_real g0,
                       ts_real r_air, ts_real earth_radius_m, ts_real *dp_dh);

/* the layout's sizes, for the caller's check: which 0..; -1 past the last */
long ts_layout(long which);

#endif
