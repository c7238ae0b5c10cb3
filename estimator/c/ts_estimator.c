/* The default estimator's flight and pad steps: see ts_estimator.h. The arithmetic and its order are
 * estimator/flight.py's (the Python reference), so the double build gives the same bits.
 *
 * Values are computed in ts_real; V(a) reads a value from the double bookkeeping into it, D(v) stores
 * one back (exactly: a float is a double). Times stay double throughout. */
#include "ts_estimator.h"
#include "ts_kalman.h"

#include <string.h>

#define V(a) ((ts_real)(a))
#define D(v) ((double)(v))

/* FlightEstimator._valid on one sample of `count` channels (the IMU's 3, a barometer's pressure and
 * temperature), in flight: 1 if it passes. A stale sample (not newer than the last) is counted invalid
 * and changes nothing else; one not finite, saturated (|v| >= 0.999 of full_scale on every channel
 * when full_scale > 0) or out of [lo, hi] (channel 0, when lo < hi) also moves the last time; a stuck
 * one (the same values stuck_samples times in a row while moving) the last values too. `state`:
 * the source's last time, repeats, invalid count and last valid time, at the offsets given. */
enum { SAMPLE_OK, SAMPLE_STALE, SAMPLE_BAD, SAMPLE_ABSENT };
static int sample_check(const ts_real *v, int count, double t, double last_t, ts_real full_scale, ts_real lo,
                        ts_real hi)
{
    if (isnan(t))
        return SAMPLE_ABSENT; /* no sample this step (a fault dropped it): nothing to check or count */
    if (t <= last_t)
        return SAMPLE_STALE;
    int bad = 0;
    ts_real worst = R(0.0);
    for (int i = 0; i < count; i++) {
        bad = bad || !isfinite(v[i]);
        worst = ts_max(worst, TS_FABS(v[i]));
    }
    bad = bad || (full_scale > R(0.0) && worst >= R(0.999) * full_scale) || (lo < hi && !(lo < v[0] && v[0] < hi));
    return bad ? SAMPLE_BAD : SAMPLE_OK;
}

/* sample_valid's bookkeeping for a sample whose sample_check gave `check` (against *last_t). */
static int sample_record(int check, const ts_real *v, int count, double *last, double t, double *last_t,
                         double *repeats, double *invalid, double *last_valid, int moving, long stuck_samples)
{
    if (check == SAMPLE_ABSENT)
        return 0;
    if (check == SAMPLE_STALE) {
        *invalid += 1.0;
        return 0;
    }
    if (check == SAMPLE_BAD) {
        *invalid += 1.0;
        *last_t = t;
        return 0;
    }
    int same = moving;
    for (int i = 0; i < count; i++)
        same = same && v[i] == V(last[i]);
    *repeats = same ? *repeats + 1.0 : 0.0;
    for (int i = 0; i < count; i++)
        last[i] = D(v[i]);
    *last_t = t;
    if (*repeats >= (double)stuck_samples) {
        *invalid += 1.0;
        return 0;
    }
    *last_valid = t;
    return 1;
}

static int sample_valid(const ts_real *v, int count, double *last, double t, double *last_t, double *repeats,
                        double *invalid, double *last_valid, ts_real full_scale, ts_real lo, ts_real hi, int moving,
                        long stuck_samples)
{
    return sample_record(sample_check(v, count, t, *last_t, full_scale, lo, hi), v, count, last, t, last_t, repeats,
                         invalid, last_valid, moving, stuck_samples);
}

/* FlightEstimator._gate's health rules on one gated measurement (see ts_estimator.h): 0 skip it,
 * 1 use it, 2 force it (the caller grows P along H, then uses it). `health` is the source's five
 * TS_H_* values; `others_agree`: another source of its quantity was used within 0.25 s. */
enum { GATE_SKIP, GATE_USE, GATE_FORCE };
static int gate_rule(int within, double *health, long drop_after, long readmit_after, int others_agree)
{
    if (within) {
        health[TS_H_REJECTED_IN_ROW] = 0.0;
        health[TS_H_FORCED] = 0.0;
        if (health[TS_H_DROPPED] != 0.0) {
            health[TS_H_AGREEING] += 1.0;
            if (health[TS_H_AGREEING] >= (double)readmit_after)
                health[TS_H_DROPPED] = 0.0;
            else
                return GATE_SKIP;
        }
        return GATE_USE;
    }
    if (health[TS_H_FORCED] != 0.0)
        return GATE_USE; /* the only source of its quantity: followed until it agrees */
    health[TS_H_REJECTED] += 1.0;
    health[TS_H_AGREEING] = 0.0;
    health[TS_H_REJECTED_IN_ROW] += 1.0;
    if (health[TS_H_DROPPED] != 0.0 || health[TS_H_REJECTED_IN_ROW] < (double)drop_after)
        return GATE_SKIP;
    if (others_agree) {
        health[TS_H_DROPPED] = 1.0;
        return GATE_SKIP;
    }
    health[TS_H_REJECTED_IN_ROW] = 0.0;
    health[TS_H_FORCED] = 1.0;
    return GATE_FORCE;
}

/* P <- P + H H^T nu^2 / max(H . H, 1e-30): the covariance opened along the measured direction
 * (KalmanCore.inflate), for a forced measurement. */
static void inflate_along(long n, ts_real *P, const ts_real *H, ts_real nu)
{
    ts_real hh = R(0.0);
    for (long i = 0; i < n; i++)
        hh += H[i] * H[i];
    const ts_real extra = nu * nu / ts_max(hh, R(1e-30));
    for (long i = 0; i < n; i++)
        for (long j = 0; j < n; j++)
            P[i * n + j] = P[i * n + j] + H[i] * H[j] * extra;
}

/* The gate and its health rules' counts. */
typedef struct {
    ts_real gate;
    long drop_after, readmit_after;
} health_rules;

/* Barometer j's gated update (FlightEstimator._gate for a barometer), on the pad as in flight: its
 * innovation nu with row H and variance r_p, through the gate and the health rules (dropped when
 * another barometer or the GPS, sc's TS_GPS_LAST_ACCEPT, was used within 0.25 s; else forced, P
 * opened along H). Returns 1 if used. */
static int baro_gated_update(const health_rules *rules, long n, long n_baro, long j, ts_real nu, const ts_real *H,
                             ts_real r_p, double t, const double *sc, double *baro_state, ts_real *x, ts_real *P,
                             ts_real *Pc, ts_real *ratio_height)
{
    double *b = baro_state + j * TS_N_BARO;
    ts_real s = ts_innovation_variance(n, P, H, r_p, Pc);
    const ts_real nis = nu * nu / s;
    *ratio_height = TS_SQRT(nis / rules->gate);
    int others_agree = sc[TS_GPS_LAST_ACCEPT] > t - 0.25;
    for (long i = 0; i < n_baro; i++)
        others_agree = others_agree || (i != j && baro_state[i * TS_N_BARO + TS_BARO_LAST_ACCEPT] > t - 0.25);
    const int rule = gate_rule(nis <= rules->gate, b + TS_BARO_DROPPED, rules->drop_after, rules->readmit_after,
                               others_agree);
    if (rule == GATE_FORCE) {
        inflate_along(n, P, H, nu);
        s = ts_innovation_variance(n, P, H, r_p, Pc);
    }
    if (rule == GATE_SKIP)
        return 0;
    ts_update_in_place(n, x, P, nu, s, Pc);
    b[TS_BARO_USED] += 1.0;
    b[TS_BARO_LAST_ACCEPT] = t;
    return 1;
}

/* What the GPS update needs: the height's and the vertical speed's C rows, their R (the phase's),
 * the fix's latency, the gate, the acceleration's index in x and the health rules' counts. */
typedef struct {
    const ts_real *c_height, *c_velocity;
    ts_real r_height, r_vz, latency, gate;
    long a_index, drop_after, readmit_after;
} gps_rules;

/* FlightEstimator._gps_update on a good fix g (latitude, longitude, height, v_north, v_east, v_down)
 * at time t, on the step's estimate (x, P; Pc scratch), on the pad as in flight: the first fix sets
 * the pad's GPS height (sc's TS_GPS_H0); a later one measures the height above it plus v times the
 * latency, through the gate and its health rules (dropped when a barometer, in baro_state, was used
 * within 0.25 s), then the vertical speed plus a times the latency, gated. sc: the flight state's
 * scalars (the GPS's health and bookkeeping). Returns 1 if the height was used. */
static int gps_update(const gps_rules *rules, long n, long n_baro, const ts_real *g, double t, double *sc,
                      const double *baro_state, ts_real *x, ts_real *P, ts_real *Pc, ts_real *ratio_height,
                      ts_real *ratio_velocity)
{
    const ts_real latency = rules->latency, gate = rules->gate;
    if (isnan(sc[TS_GPS_H0])) {
        sc[TS_GPS_H0] = D(g[2] - (x[0] - x[1] * latency));
        return 0;
    }
    int used = 0;
    const ts_real z_h = g[2] - V(sc[TS_GPS_H0]) + x[1] * latency;
    ts_real s = ts_innovation_variance(n, P, rules->c_height, rules->r_height, Pc);
    ts_real nu = z_h - ts_dot(n, rules->c_height, x);
    ts_real nis = nu * nu / s;
    *ratio_height = TS_SQRT(nis / gate);
    int others_agree = 0;
    for (long i = 0; i < n_baro; i++)
        others_agree = others_agree || baro_state[i * TS_N_BARO + TS_BARO_LAST_ACCEPT] > t - 0.25;
    const int rule = gate_rule(nis <= gate, sc + TS_GPS_DROPPED, rules->drop_after, rules->readmit_after,
                               others_agree);
    if (rule == GATE_FORCE) {
        inflate_along(n, P, rules->c_height, nu);
        s = ts_innovation_variance(n, P, rules->c_height, rules->r_height, Pc);
        nu = z_h - ts_dot(n, rules->c_height, x);
    }
    if (rule != GATE_SKIP) {
        ts_update_in_place(n, x, P, nu, s, Pc);
        sc[TS_GPS_USED] += 1.0;
        sc[TS_GPS_LAST_ACCEPT] = t;
        used = 1;
    }
    const ts_real z_v = -g[5] + x[rules->a_index] * latency;
    s = ts_innovation_variance(n, P, rules->c_velocity, rules->r_vz, Pc);
    nu = z_v - ts_dot(n, rules->c_velocity, x);
    nis = nu * nu / s;
    *ratio_velocity = TS_SQRT(nis / gate);
    if (nis <= gate)
        ts_update_in_place(n, x, P, nu, s, Pc);
    return used;
}

ts_real ts_pressure_at(ts_real h, ts_real p0, ts_real t0_k, ts_real lapse, ts_real pad_elevation_m, ts_real g0,
                       ts_real r_air, ts_real earth_radius_m, ts_real *dp_dh)
{
    /* geopotential height above the pad (estimator/barometric.py), then the barometric formula */
    ts_real h0 = pad_elevation_m, re = earth_radius_m;
    ts_real big_h = re * (h0 + h) / (re + h0 + h) - re * h0 / (re + h0);
    ts_real p_hat = p0 * TS_POW(R(1.0) - lapse * big_h / t0_k, g0 / (r_air * lapse));
    *dp_dh = -g0 * p_hat / (r_air * (t0_k - lapse * big_h));
    return p_hat;
}

/* Row k's barometer j sample: pressure and temperature, its time and whether it is there. */
#define BARO_P(k, j) baro[((k) * n_baro + (j)) * 2]
#define BARO_TEMP(k, j) baro[((k) * n_baro + (j)) * 2 + 1]
#define BARO_T(k, j) baro_t[(k) * n_baro + (j)]
#define PRESENT(k, j) present[(k) * n_baro + (j)]

long ts_flight_steps(long n_steps, long n, long n_baro, const double *times, const ts_real *accel,
                     const double *accel_t, const ts_real *gyro, const double *gyro_t, const ts_real *baro,
                     const double *baro_t, const unsigned char *present, const ts_real *gps, const double *gps_t,
                     ts_real *x_io, ts_real *P_io, double *memory, const ts_real *constants, double *log, long row)
{
    if (n > TS_MAX_STATES || n_baro > TS_MAX_BARO)
        return 0;
    const ts_real *k_ = constants;
    const long m = n * n;
    const ts_real *Ad_boost = constants + TS_N_CONSTANTS, *GQG_boost = Ad_boost + m;
    const ts_real *Ad_coast = GQG_boost + m, *GQG_coast = Ad_coast + m, *c_accel = GQG_coast + m;
    const ts_real *c_height = c_accel + n, *c_velocity = c_height + n;
    const ts_real dt = V(k_[TS_K_DT]), g0 = V(k_[TS_K_G0]), gate = V(k_[TS_K_GATE_NIS]);
    const ts_real lapse = V(k_[TS_K_LAPSE]), r_air = V(k_[TS_K_R_AIR]);
    const ts_real pad_elevation = V(k_[TS_K_PAD_ELEVATION_M]), earth_radius = V(k_[TS_K_EARTH_RADIUS_M]);
    const ts_real offset_limit = V(k_[TS_K_OFFSET_LIMIT]), stuck_min_speed = V(k_[TS_K_STUCK_MIN_SPEED]);
    const long accel_stuck = (long)k_[TS_K_ACCEL_STUCK_SAMPLES], gyro_stuck = (long)k_[TS_K_GYRO_STUCK_SAMPLES];
    const long baro_stuck = (long)k_[TS_K_BARO_STUCK_SAMPLES], offset_index = (long)k_[TS_K_OFFSET_INDEX];
    const long burnout_samples = (long)k_[TS_K_BURNOUT_SAMPLES];
    const long drop_after = (long)k_[TS_K_DROP_AFTER], readmit_after = (long)k_[TS_K_READMIT_AFTER];
    const long a_index = (long)k_[TS_K_A_INDEX], gps_stuck = (long)k_[TS_K_GPS_STUCK_SAMPLES];
    const health_rules health = {gate, drop_after, readmit_after};
    gps_rules gps_rule = {c_height, c_velocity, R(0.0), R(0.0), V(k_[TS_K_GPS_LATENCY_S]), gate, a_index, drop_after,
                     readmit_after};
    double *q = memory, *sc = memory + 4, *accel_last = sc + TS_N_SCALARS, *gyro_last = accel_last + 3;
    double *baro_state = gyro_last + 3, *gyro_bias = baro_state + n_baro * TS_N_BARO, *gps_last = gyro_bias + 3;
    const ts_real t0_k = V(sc[TS_T0_K]);
    const long width = TS_LOG_WIDTH(n, n_baro), c_time = 2 * n + 2 + n_baro;

    /* the committed estimate (x, P) and the step's (x_u, P_u): the buffers swap on commit */
    ts_real xa[TS_MAX_STATES], xb[TS_MAX_STATES], Pa[TS_MAX_STATES * TS_MAX_STATES];
    ts_real Pb[TS_MAX_STATES * TS_MAX_STATES], AP[TS_MAX_STATES * TS_MAX_STATES], Pc[TS_MAX_STATES];
    ts_real H[TS_MAX_STATES] = {0};
    ts_real *x = xa, *x_u = xb, *P = Pa, *P_u = Pb;
    memcpy(x, x_io, (size_t)n * sizeof(ts_real));
    memcpy(P, P_io, (size_t)m * sizeof(ts_real));
    long done = 0;
    for (long k = 0; k < n_steps; k++) {
        const double t = times[k];
        const ts_real *a = accel + 3 * k, *w = gyro + 3 * k;
        /* 1. checks, on the estimate before this step */
        const int moving = TS_FABS(x[1]) > stuck_min_speed;
        const int ok_a = sample_valid(a, 3, accel_last, accel_t[k], &sc[TS_ACC_LAST_T], &sc[TS_ACC_REPEATS],
                                      &sc[TS_ACC_INVALID], &sc[TS_ACC_LAST_VALID], V(k_[TS_K_ACCEL_RANGE]), R(0.0),
                                      R(0.0), moving, accel_stuck);
        const int ok_g = sample_valid(w, 3, gyro_last, gyro_t[k], &sc[TS_GYRO_LAST_T], &sc[TS_GYRO_REPEATS],
                                      &sc[TS_GYRO_INVALID], &sc[TS_GYRO_LAST_VALID], V(k_[TS_K_GYRO_RANGE]), R(0.0),
                                      R(0.0), moving, gyro_stuck);
        int baro_ok[TS_MAX_BARO] = {0};
        for (long j = 0; j < n_baro; j++) {
            double *b = baro_state + j * TS_N_BARO;
            if (PRESENT(k, j))
                baro_ok[j] = sample_valid(&BARO_P(k, j), 2, &b[TS_BARO_LAST_P], BARO_T(k, j), &b[TS_BARO_LAST_T],
                                          &b[TS_BARO_REPEATS], &b[TS_BARO_INVALID], &b[TS_BARO_LAST_VALID], R(0.0),
                                          V(k_[TS_K_P_MIN]), V(k_[TS_K_P_MAX]), moving, baro_stuck);
        }
        const ts_real *g = gps + 6 * k;
        const int ok_gps = sample_valid(g, 6, gps_last, gps_t[k], &sc[TS_GPS_LAST_T], &sc[TS_GPS_REPEATS],
                                           &sc[TS_GPS_INVALID], &sc[TS_GPS_LAST_VALID], R(0.0), R(0.0), R(0.0), moving,
                                           gps_stuck);
        /* 2. attitude (held without a good gyro sample) */
        ts_real qw = V(q[0]), qx = V(q[1]), qy = V(q[2]), qz = V(q[3]);
        if (ok_g) {
            const ts_real wx = w[0] - V(gyro_bias[0]), wy = w[1] - V(gyro_bias[1]), wz = w[2] - V(gyro_bias[2]);
            const ts_real h = R(0.5) * dt;
            const ts_real nw = qw + h * (-qx * wx - qy * wy - qz * wz);
            const ts_real nx = qx + h * (qw * wx + qy * wz - qz * wy);
            const ts_real ny = qy + h * (qw * wy - qx * wz + qz * wx);
            const ts_real nz = qz + h * (qw * wz + qx * wy - qy * wx);
            const ts_real inv = R(1.0) / TS_SQRT(nw * nw + nx * nx + ny * ny + nz * nz);
            qw = nw * inv, qx = nx * inv, qy = ny * inv, qz = nz * inv;
        }
        /* 3. time update */
        const int accel_fresh = t - sc[TS_LAST_ACCEL_S] <= D(k_[TS_K_ACCEL_STALE_S]);
        const int boost = sc[TS_PHASE] == D(TS_BOOST);
        if (boost)
            ts_predict_into(n, x, P, Ad_boost, GQG_boost, x_u, P_u, AP);
        else
            ts_predict_into(n, x, P, Ad_coast, GQG_coast, x_u, P_u, AP);
        /* 4. the accelerometer (a good sample) */
        const ts_real f0 = a[0], f1 = a[1], f2 = a[2];
        ts_real ratio_accel = V(sc[TS_RATIO_ACCEL]), s, nu, nis;
        int rule, accel_used = 0;
        if (ok_a) {
            const ts_real r20 = R(2.0) * (qx * qz - qw * qy);
            const ts_real r21 = R(2.0) * (qy * qz + qw * qx);
            const ts_real r22 = qw * qw - qx * qx - qy * qy + qz * qz;
            const ts_real f_up = -(r20 * f0 + r21 * f1 + r22 * f2);
            const ts_real predicted = ts_dot(n, c_accel, x_u);
            const ts_real r_accel = boost ? V(k_[TS_K_R_ACCEL_BOOST]) : V(k_[TS_K_R_ACCEL_COAST]);
            s = ts_innovation_variance(n, P_u, c_accel, r_accel, Pc);
            nu = f_up - g0 - predicted;
            nis = nu * nu / s;
            ratio_accel = TS_SQRT(nis / gate);
            sc[TS_LAST_ACCEL_S] = accel_t[k];
            /* the only accelerometer: nobody else measures its quantity */
            rule = gate_rule(nis <= gate, sc + TS_ACC_DROPPED, drop_after, readmit_after, 0);
            if (rule == GATE_FORCE) {
                inflate_along(n, P_u, c_accel, nu);
                s = ts_innovation_variance(n, P_u, c_accel, r_accel, Pc);
                nu = f_up - g0 - ts_dot(n, c_accel, x_u);
            }
            accel_used = rule != GATE_SKIP;
            if (accel_used) {
                ts_update_in_place(n, x_u, P_u, nu, s, Pc);
                sc[TS_ACC_USED] += 1.0;
                sc[TS_ACC_LAST_ACCEPT] = t;
            }
        }
        /* 4b. the barometers, in order */
        ts_real ratio_height = V(sc[TS_RATIO_HEIGHT]);
        int baro_used[TS_MAX_BARO] = {0};
        for (long j = 0; j < n_baro; j++) {
            double *b = baro_state + j * TS_N_BARO;
            const double p0_stored = b[TS_BARO_P0];
            if (!PRESENT(k, j) || !baro_ok[j] || isnan(p0_stored))
                continue;                          /* no good sample, or never calibrated */
            const ts_real t_est = ts_max(t0_k - lapse * x_u[0], R(150.0));
            ts_real r_p = boost ? V(k_[TS_K_BARO_R_BOOST]) : V(k_[TS_K_BARO_R_COAST]);
            if (accel_fresh) {
                const ts_real speed_of_sound = TS_SQRT(R(1.4) * r_air * t_est);
                if (TS_FABS(x_u[1]) > V(k_[TS_K_DEWEIGHT_MACH]) * speed_of_sound)
                    r_p = r_p * V(k_[TS_K_DEWEIGHT_FACTOR]);
            }
            const ts_real p_hat = ts_pressure_at(x_u[0], V(p0_stored), t0_k, lapse, pad_elevation, g0, r_air,
                                                 earth_radius, &H[0]);
            baro_used[j] = baro_gated_update(&health, n, n_baro, j, BARO_P(k, j) - p_hat, H, r_p, t, sc, baro_state,
                                             x_u, P_u, Pc, &ratio_height);
        }
        /* 4c. the GPS (a good fix): its height against the pad's, then its vertical speed, each a step
         * of latency ahead; the first fix only sets the pad's GPS height */
        ts_real ratio_velocity = V(sc[TS_RATIO_VELOCITY]);
        gps_rule.r_height = boost ? V(k_[TS_K_GPS_R_HEIGHT_BOOST]) : V(k_[TS_K_GPS_R_HEIGHT_COAST]);
        gps_rule.r_vz = boost ? V(k_[TS_K_GPS_R_VZ_BOOST]) : V(k_[TS_K_GPS_R_VZ_COAST]);
        const int gps_used = ok_gps && gps_update(&gps_rule, n, n_baro, g, t, sc, baro_state, x_u, P_u, Pc, &ratio_height,
                                                  &ratio_velocity);
        /* 5. the offset constraint */
        if (offset_index >= 0) {
            const ts_real value = x_u[offset_index];
            if (TS_FABS(value) > offset_limit)
                x_u[offset_index] = x_u[offset_index] * (offset_limit / TS_FABS(value));
        }
        /* commit the step */
        ts_real *swap = x; x = x_u; x_u = swap;
        swap = P; P = P_u; P_u = swap;
        q[0] = D(qw), q[1] = D(qx), q[2] = D(qy), q[3] = D(qz);
        if (ok_g) {
            sc[TS_GYRO_USED] += 1.0;
            sc[TS_GYRO_LAST_ACCEPT] = t;
        }
        sc[TS_STEPS] += 1.0;
        sc[TS_ACCEL_FRESH] = accel_fresh ? 1.0 : 0.0;
        sc[TS_RATIO_ACCEL] = D(ratio_accel);
        sc[TS_RATIO_HEIGHT] = D(ratio_height);
        sc[TS_RATIO_VELOCITY] = D(ratio_velocity);
        double *log_row = log + (row + k) * width;
        for (long j = 0; j < n_baro; j++)
            log_row[2 * n + 2 + j] = baro_used[j] ? 1.0 : 0.0;
        if (boost) {
            if (ok_a) {
                sc[TS_BURNOUT_COUNT] = f0 < R(0.0) ? sc[TS_BURNOUT_COUNT] + 1.0 : 0.0;
            } else if (t - sc[TS_ACC_LAST_ACCEPT] > 0.1) {
                /* no accelerometer: burnout is the estimated acceleration below -g0, 1 s after lift-off */
                const int below = t - sc[TS_LAUNCH_T] > 1.0 && D(x[a_index]) < -D(g0);
                sc[TS_BURNOUT_COUNT] = below ? sc[TS_BURNOUT_COUNT] + 1.0 : 0.0;
            }
            if (sc[TS_BURNOUT_COUNT] >= (double)burnout_samples) {
                sc[TS_PHASE] = D(TS_COAST);
                sc[TS_BURNOUT_T] = t;
            }
        } else if (isnan(sc[TS_APOGEE_T]) && x[1] < R(0.0)) {
            sc[TS_APOGEE_T] = t;
        }
        for (long i = 0; i < n; i++) {
            log_row[i] = D(x[i]);
            log_row[n + i] = D(P[i * n + i]);
        }
        log_row[2 * n] = D(ratio_accel);
        log_row[2 * n + 1] = D(ratio_height);
        log_row[c_time] = t;
        log_row[c_time + 1] = accel_used ? 1.0 : 0.0;
        log_row[c_time + 2] = ok_g ? 1.0 : 0.0;
        log_row[c_time + 3] = D(ratio_velocity);
        log_row[c_time + 4] = gps_used ? 1.0 : 0.0;
        done = k + 1;
    }
    memcpy(x_io, x, (size_t)n * sizeof(ts_real));
    memcpy(P_io, P, (size_t)m * sizeof(ts_real));
    return done;
}

/* One sample into its block's sums (in the build's precision), in the order the calibration sums them. */
static void calibration_add(double *counts, double *sums, long keys, long block, long key, const ts_real *v, int count)
{
    double *s = sums + (block * keys + key) * 3;
    if (counts[block * keys + key] == 0.0)
        for (int i = 0; i < count; i++)
            s[i] = D(v[i]);
    else
        for (int i = 0; i < count; i++)
            s[i] = D(V(s[i]) + v[i]);
    counts[block * keys + key] += 1.0;
}

/* A new block: the second-newest joins the older blocks' total (in block order), the newest becomes
 * the second-newest, and the newest is empty (_Calibration.add). */
static void calibration_new_block(double *counts, double *sums, long keys)
{
    double *older = sums + TS_CAL_OLDER * keys * 3, *previous = sums + TS_CAL_PREVIOUS * keys * 3;
    for (long key = 0; key < keys; key++) {
        if (counts[TS_CAL_PREVIOUS * keys + key] == 0.0)
            continue;
        for (int i = 0; i < 3; i++)
            older[key * 3 + i] = counts[TS_CAL_OLDER * keys + key] == 0.0
                                     ? previous[key * 3 + i]
                                     : D(V(older[key * 3 + i]) + V(previous[key * 3 + i]));
        counts[TS_CAL_OLDER * keys + key] += counts[TS_CAL_PREVIOUS * keys + key];
    }
    for (long i = 0; i < keys; i++) {
        counts[TS_CAL_PREVIOUS * keys + i] = counts[TS_CAL_CURRENT * keys + i];
        counts[TS_CAL_CURRENT * keys + i] = 0.0;
    }
    for (long i = 0; i < 3 * keys; i++) {
        previous[i] = sums[TS_CAL_CURRENT * keys * 3 + i];
        sums[TS_CAL_CURRENT * keys * 3 + i] = 0.0;
    }
}

/* The mean of a key's first value over the blocks so far, block by block. */
static ts_real calibration_mean_first(const double *counts, const double *sums, long keys, long n_blocks, long key)
{
    ts_real total = R(0.0), count = R(0.0);
    int seen = 0;
    for (long b = 0; b < n_blocks; b++) {
        if (counts[b * keys + key] == 0.0)
            continue;
        total = seen ? total + V(sums[(b * keys + key) * 3]) : V(sums[(b * keys + key) * 3]);
        seen = 1;
        count += V(counts[b * keys + key]);
    }
    return total / count;
}

/* The calibration's mean of a key over its first n_blocks blocks (values 0..count-1 into mean), block
 * by block as _Calibration.means sums them; returns the samples counted (0: no mean). */
static double calibration_mean(const double *counts, const double *sums, long keys, long n_blocks, long key,
                               int count, ts_real *mean)
{
    ts_real total[3] = {R(0.0), R(0.0), R(0.0)};
    double samples = 0.0;
    for (long b = 0; b < n_blocks; b++) {
        if (counts[b * keys + key] == 0.0)
            continue;
        for (int i = 0; i < count; i++)
            total[i] = samples == 0.0 ? V(sums[(b * keys + key) * 3 + i]) : total[i] + V(sums[(b * keys + key) * 3 + i]);
        samples += counts[b * keys + key];
    }
    for (int i = 0; i < count; i++)
        mean[i] = samples > 0.0 ? total[i] / V(samples) : R(0.0);
    return samples;
}

/* FlightEstimator._lift_off, from the pad state into the flight state `flight` (ts_flight_steps'
 * layout, made by the caller on the pad): the calibration's means over its first n_blocks blocks
 * (the newest two are dropped: the motor's first push), each barometer's ground pressure p0, the
 * gyro bias, the pad temperature (the configuration's, or the barometers' mean), the attitude
 * aligned with the pad's mean specific force (the shortest rotation taking its direction onto NED
 * up), the accelerometer offset |f| - g0, the state reset (h = v = a = 0, the offset; P its lift-off
 * diagonal) and the sources' bookkeeping of the pad steps. */
static void lift_off(double t_launch, long n, long n_baro, const ts_real *k_, const double *counts,
                     const double *sums, long n_blocks, ts_real *x, ts_real *P, double *flight)
{
    const long keys = 2 + n_baro, m = n * n;
    const ts_real *P_reset = k_ + TS_N_PAD_CONSTANTS + 2 * m;
    const ts_real g0 = V(k_[TS_PK_G0]);
    double *q = flight, *sc = flight + 4, *accel_last = sc + TS_N_SCALARS, *gyro_last = accel_last + 3;
    double *baro_state = gyro_last + 3, *gyro_bias = baro_state + n_baro * TS_N_BARO;
    ts_real mean[3];
    /* the barometers' ground pressures and the pad temperature */
    ts_real temps = R(0.0);
    long n_temps = 0;
    int finite_temps = 1;
    for (long j = 0; j < n_baro; j++) {
        double *b = baro_state + j * TS_N_BARO;
        if (calibration_mean(counts, sums, keys, n_blocks, 2 + j, 2, mean) > 0.0) {
            b[TS_BARO_P0] = D(mean[0]);
            temps = temps + mean[1];
            finite_temps = finite_temps && isfinite(mean[1]);
            n_temps += 1;
        }
    }
    if (k_[TS_PK_GROUND_T] > R(0.0))
        sc[TS_T0_K] = D(k_[TS_PK_GROUND_T]);
    else if (n_temps > 0 && finite_temps)
        sc[TS_T0_K] = D(temps / V((double)n_temps));
    else
        sc[TS_T0_K] = D(k_[TS_PK_T0]);
    if (calibration_mean(counts, sums, keys, n_blocks, 1, 3, mean) > 0.0)
        for (int i = 0; i < 3; i++)
            gyro_bias[i] = D(mean[i]);
    for (long i = 0; i < n; i++)
        x[i] = x[i] * R(0.0);
    if (calibration_mean(counts, sums, keys, n_blocks, 0, 3, mean) > 0.0) {
        const ts_real norm = TS_SQRT(mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2]);
        const ts_real ub0 = mean[0] / norm, ub1 = mean[1] / norm, ub2 = mean[2] / norm;
        /* q = (1 + ub . up, ub x up) normalised, up = (0, 0, -1) */
        ts_real qa[4] = {R(1.0) - ub2, ub1 * R(-1.0) - R(0.0), R(0.0) - ub0 * R(-1.0), R(0.0)};
        if (qa[0] < R(1e-9)) {
            qa[0] = R(0.0), qa[1] = R(1.0), qa[2] = R(0.0);
        }
        const ts_real qn = TS_SQRT(qa[0] * qa[0] + qa[1] * qa[1] + qa[2] * qa[2] + qa[3] * qa[3]);
        for (int i = 0; i < 4; i++)
            q[i] = D(qa[i] / qn);
        const long offset_index = (long)k_[TS_PK_OFFSET_INDEX];
        if (offset_index >= 0)
            x[offset_index] = norm - g0;
    }
    for (long i = 0; i < n; i++)
        for (long j = 0; j < n; j++)
            P[i * n + j] = i == j ? P_reset[i] : R(0.0);
    sc[TS_LAUNCH_T] = t_launch;
    sc[TS_PHASE] = D(TS_BOOST);
}

long ts_pad_steps(long n_steps, long n, long n_baro, const double *times, const ts_real *accel,
                  const double *accel_t, const ts_real *gyro, const double *gyro_t, const ts_real *baro,
                  const double *baro_t, const unsigned char *present, const ts_real *gps, const double *gps_t,
                  ts_real *x_io, ts_real *P_io, double *memory, const ts_real *constants, double *log, long row)
{
    if (n > TS_MAX_STATES || n_baro > TS_MAX_BARO)
        return 0;
    const ts_real *k_ = constants;
    const long m = n * n, keys = 2 + n_baro;
    const ts_real *Ad = constants + TS_N_PAD_CONSTANTS, *GQG = Ad + m;
    const ts_real *fk = GQG + m + n; /* the flight constants, after P at lift-off */
    const ts_real *c_height = fk + TS_N_CONSTANTS + 4 * m + n, *c_velocity = c_height + n;
    const double block_s = D(k_[TS_PK_DT_BLOCK]);
    const ts_real gate = V(k_[TS_PK_GATE]), offset_limit = V(k_[TS_PK_OFFSET_LIMIT]);
    const ts_real p_min = V(k_[TS_PK_P_MIN]), p_max = V(k_[TS_PK_P_MAX]);
    const gps_rules gps_rule = {c_height,
                           c_velocity,
                           V(k_[TS_PK_GPS_R_HEIGHT]),
                           V(k_[TS_PK_GPS_R_VZ]),
                           V(fk[TS_K_GPS_LATENCY_S]),
                           gate,
                           (long)k_[TS_PK_A_INDEX],
                           (long)fk[TS_K_DROP_AFTER],
                           (long)fk[TS_K_READMIT_AFTER]};
    const health_rules health = {gate, gps_rule.drop_after, gps_rule.readmit_after};
    double *sc = memory, *counts = sc + TS_N_PAD_SCALARS, *sums = counts + TS_CAL_SLOTS * keys;
    /* the sources' bookkeeping and health are the flight state's (they carry on through lift-off) */
    double *flight = sums + 3 * TS_CAL_SLOTS * keys, *fsc = flight + 4, *accel_last = fsc + TS_N_SCALARS;
    double *gyro_last = accel_last + 3, *baro_state = gyro_last + 3, *gps_last = baro_state + n_baro * TS_N_BARO + 3;
    const long width = TS_LOG_WIDTH(n, n_baro), c_time = 2 * n + 2 + n_baro;
    const long zupt[2] = {(long)k_[TS_PK_V_INDEX], (long)k_[TS_PK_A_INDEX]};
    const long offset_index = (long)k_[TS_PK_OFFSET_INDEX];

    ts_real xa[TS_MAX_STATES], xb[TS_MAX_STATES], Pa[TS_MAX_STATES * TS_MAX_STATES];
    ts_real Pb[TS_MAX_STATES * TS_MAX_STATES], AP[TS_MAX_STATES * TS_MAX_STATES], Pc[TS_MAX_STATES];
    ts_real H[TS_MAX_STATES] = {0}, c_unit[TS_MAX_STATES];
    ts_real *x = xa, *x_u = xb, *P = Pa, *P_u = Pb;
    memcpy(x, x_io, (size_t)n * sizeof(ts_real));
    memcpy(P, P_io, (size_t)m * sizeof(ts_real));
    long done = 0;
    for (long step = 0; step < n_steps; step++) {
        const double t = times[step];
        const ts_real *a = accel + 3 * step, *w = gyro + 3 * step, *g = gps + 6 * step;
        /* 1. lift-off on this step's accelerometer sample (when it passes its checks), the first of
         * the step's samples (the caller says so by TS_PK_LIFT_OFF); the two newest calibration
         * blocks are dropped, so at least three are needed, counting the one this step would open */
        const int accel_check = sample_check(a, 3, accel_t[step], fsc[TS_ACC_LAST_T], V(k_[TS_PK_ACCEL_RANGE]),
                                             R(0.0), R(0.0));
        const int accel_ok = accel_check == SAMPLE_OK;
        const double launch_count = sc[TS_PAD_LAUNCH_COUNT];
        const double count = !accel_ok ? launch_count : a[0] > V(k_[TS_PK_LAUNCH_ACCEL]) ? launch_count + 1.0 : 0.0;
        double block_start = sc[TS_PAD_BLOCK_START];
        long n_blocks = (long)sc[TS_PAD_N_BLOCKS];
        const int new_block = isnan(block_start) || t >= block_start + block_s;
        if (count >= D(k_[TS_PK_LAUNCH_SAMPLES])) {
            if (k_[TS_PK_LIFT_OFF] == R(0.0) || n_blocks + new_block <= 2)
                break;
            const double t_launch = t - (D(k_[TS_PK_LAUNCH_SAMPLES]) - 1.0) * sc[TS_PAD_DT_S];
            /* the means over every block but the newest two: the older ones, and the second-newest
             * too when this step opens a block */
            lift_off(t_launch, n, n_baro, k_, counts, sums, new_block ? 2 : 1, x, P, flight);
            sc[TS_PAD_LIFTED_OFF] = 1.0;
            memcpy(x_io, x, (size_t)n * sizeof(ts_real));
            memcpy(P_io, P, (size_t)m * sizeof(ts_real));
            const long b = n_baro;
            return step + ts_flight_steps(n_steps - step, n, n_baro, times + step, accel + 3 * step, accel_t + step,
                                          gyro + 3 * step, gyro_t + step, baro + 2 * b * step, baro_t + b * step,
                                          present + b * step, gps + 6 * step, gps_t + step, x_io, P_io, flight, fk,
                                          log, row + step);
        }
        /* 2. checks (not moving: a repeat is not stuck on the pad) */
        const int ok_a = sample_record(accel_check, a, 3, accel_last, accel_t[step], &fsc[TS_ACC_LAST_T],
                                       &fsc[TS_ACC_REPEATS], &fsc[TS_ACC_INVALID], &fsc[TS_ACC_LAST_VALID], 0, 1);
        const int ok_g = sample_valid(w, 3, gyro_last, gyro_t[step], &fsc[TS_GYRO_LAST_T], &fsc[TS_GYRO_REPEATS],
                                      &fsc[TS_GYRO_INVALID], &fsc[TS_GYRO_LAST_VALID], V(k_[TS_PK_GYRO_RANGE]), R(0.0),
                                      R(0.0), 0, 1);
        int baro_ok[TS_MAX_BARO] = {0}, any_ok = ok_a || ok_g;
        for (long j = 0; j < n_baro; j++) {
            double *b = baro_state + j * TS_N_BARO;
            if (PRESENT(step, j))
                baro_ok[j] = sample_valid(&BARO_P(step, j), 2, &b[TS_BARO_LAST_P], BARO_T(step, j), &b[TS_BARO_LAST_T],
                                          &b[TS_BARO_REPEATS], &b[TS_BARO_INVALID], &b[TS_BARO_LAST_VALID], R(0.0),
                                          p_min, p_max, 0, 1);
            any_ok = any_ok || baro_ok[j];
        }
        const int ok_gps = sample_valid(g, 6, gps_last, gps_t[step], &fsc[TS_GPS_LAST_T], &fsc[TS_GPS_REPEATS],
                                           &fsc[TS_GPS_INVALID], &fsc[TS_GPS_LAST_VALID], R(0.0), R(0.0), R(0.0), 0, 1);
        any_ok = any_ok || ok_gps;
        /* 3. each good sample into the calibration's block (the first opens a new one when due) */
        if (any_ok && new_block) {
            block_start = isnan(block_start) ? t : block_start + block_s * floor((t - block_start) / block_s);
            n_blocks += 1;
            calibration_new_block(counts, sums, keys);
        }
        const long block = TS_CAL_CURRENT;
        if (ok_a)
            calibration_add(counts, sums, keys, block, 0, a, 3);
        if (ok_g)
            calibration_add(counts, sums, keys, block, 1, w, 3);
        for (long j = 0; j < n_baro; j++)
            if (baro_ok[j])
                calibration_add(counts, sums, keys, block, 2 + j, &BARO_P(step, j), 2);
        /* 4. time update, zero-velocity and zero-acceleration updates */
        ts_predict_into(n, x, P, Ad, GQG, x_u, P_u, AP);
        for (int z = 0; z < 2; z++) {
            if (zupt[z] < 0)
                continue;
            for (long i = 0; i < n; i++)
                c_unit[i] = R(0.0);
            c_unit[zupt[z]] = R(1.0);
            const ts_real z_hat = ts_dot(n, c_unit, x_u);
            const ts_real s = ts_innovation_variance(n, P_u, c_unit, V(k_[TS_PK_ZUPT_R]), Pc);
            ts_update_in_place(n, x_u, P_u, R(0.0) - z_hat, s, Pc);
        }
        /* 5. the barometers, in order, against the calibration's mean so far; the gate and its
         * health rules as in flight */
        ts_real ratio_height = V(fsc[TS_RATIO_HEIGHT]), ratio_velocity = V(fsc[TS_RATIO_VELOCITY]);
        int baro_used[TS_MAX_BARO] = {0};
        for (long j = 0; j < n_baro; j++) {
            if (!baro_ok[j])
                continue;
            const ts_real p0 = calibration_mean_first(counts, sums, keys, TS_CAL_SLOTS, 2 + j);
            const ts_real p_hat = ts_pressure_at(x_u[0], p0, V(k_[TS_PK_T0]), V(k_[TS_PK_LAPSE]),
                                                 V(k_[TS_PK_PAD_ELEVATION]), V(k_[TS_PK_G0]), V(k_[TS_PK_R_AIR]),
                                                 V(k_[TS_PK_EARTH_R]), &H[0]);
            baro_used[j] = baro_gated_update(&health, n, n_baro, j, BARO_P(step, j) - p_hat, H, V(k_[TS_PK_BARO_R]),
                                             t, fsc, baro_state, x_u, P_u, Pc, &ratio_height);
        }
        /* 5b. a GPS fix, as in flight */
        const int gps_used = ok_gps && gps_update(&gps_rule, n, n_baro, g, t, fsc, baro_state, x_u, P_u, Pc, &ratio_height,
                                                  &ratio_velocity);
        /* 6. the offset constraint */
        if (offset_index >= 0 && TS_FABS(x_u[offset_index]) > offset_limit)
            x_u[offset_index] = x_u[offset_index] * (offset_limit / TS_FABS(x_u[offset_index]));
        /* commit */
        ts_real *swap = x; x = x_u; x_u = swap;
        swap = P; P = P_u; P_u = swap;
        sc[TS_PAD_LAUNCH_COUNT] = count;
        sc[TS_PAD_BLOCK_START] = block_start;
        sc[TS_PAD_N_BLOCKS] = (double)n_blocks;
        fsc[TS_RATIO_HEIGHT] = D(ratio_height);
        fsc[TS_RATIO_VELOCITY] = D(ratio_velocity);
        fsc[TS_STEPS] += 1.0;
        double *log_row = log + (row + step) * width;
        for (long j = 0; j < n_baro; j++)
            log_row[2 * n + 2 + j] = baro_used[j] ? 1.0 : 0.0;
        for (long i = 0; i < n; i++) {
            log_row[i] = D(x[i]);
            log_row[n + i] = D(P[i * n + i]);
        }
        log_row[2 * n] = fsc[TS_RATIO_ACCEL];
        log_row[2 * n + 1] = D(ratio_height);
        log_row[c_time] = t;
        log_row[c_time + 1] = 0.0; /* on the pad the IMU is not measured */
        log_row[c_time + 2] = 0.0;
        log_row[c_time + 3] = D(ratio_velocity);
        log_row[c_time + 4] = gps_used ? 1.0 : 0.0;
        done = step + 1;
    }
    memcpy(x_io, x, (size_t)n * sizeof(ts_real));
    memcpy(P_io, P, (size_t)m * sizeof(ts_real));
    return done;
}

long ts_layout(long which)
{
    static const long sizes[] = {TS_N_SCALARS, TS_N_BARO, TS_N_CONSTANTS, TS_N_PAD_SCALARS, TS_N_PAD_CONSTANTS, TS_MAX_STATES, TS_MAX_BARO, (long)sizeof(ts_real)};
    if (which < 0 || which >= (long)(sizeof(sizes) / sizeof(sizes[0])))
        return -1;
    return sizes[which];
}
