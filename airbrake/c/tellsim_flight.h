/*
 * tellsim flight-code ABI, version 1: the interface any team's flight computer implements to be
 * flown and scored by tellsim (`tellsim fly --flight-code lib.so`).
 *
 * tellsim calls, in this order, from one thread:
 *
 *   ts_abi_version()                          must return TS_ABI_VERSION
 *   ts_init(&site, config)                    once, before the pad phase; config is the text given
 *                                             with --flight-code-config (may be ""); nonzero = refuse
 *   then, every loop step (1 ms, time since ignition, negative on the pad):
 *     ts_feed(t, kind, id, values, n)         zero or more samples that arrived since the last step,
 *                                             in time order
 *     ts_step(t)                              the step itself
 *   and after each controller period (default 10 ms):
 *     ts_airbrake_command()                   deployment in [0, 1]; it acts one period later
 *     ts_telemetry(&out)                      the small state the ground station shows
 *
 * Samples, SI, per kind (values[0..n-1]):
 *   TS_ACCELEROMETER  specific force along body x (out of the nose), y, z      m/s^2  (+1 g on the pad)
 *   TS_GYROSCOPE      body rates p, q, r                                         rad/s
 *   TS_BAROMETER      static pressure Pa, sensor temperature K
 *   TS_GPS            latitude deg, longitude deg, height MSL m, v_north, v_east, v_down m/s
 *   TS_MAGNETOMETER   field along body x, y, z                                   (unit as configured)
 * `id` numbers the sensors of one kind from 0 (the suite's order).
 *
 * No heap is needed (state may be static: tellsim runs each flight's library in its own process),
 * nothing beyond <math.h>. A library that crashes, returns NaN or does not return is a failed flight
 * with a clear error, never a dead campaign.
 */
#ifndef TELLSIM_FLIGHT_H
#define TELLSIM_FLIGHT_H

#define TS_ABI_VERSION 1

enum ts_sensor_kind {
    TS_ACCELEROMETER = 1,
    TS_GYROSCOPE = 2,
    TS_BAROMETER = 3,
    TS_GPS = 4,
    TS_MAGNETOMETER = 5
};

enum ts_phase { TS_PAD = 0, TS_BOOST = 1, TS_COAST = 2, TS_DESCENT = 3 };

typedef struct {
    double latitude_deg;
    double longitude_deg;
    double elevation_m;            /* pad above mean sea level */
    double target_apogee_agl_m;    /* the rocket file's target (what the judges' altimeter should read) */
    double loop_rate_hz;           /* rate of ts_step (1000) */
    double controller_rate_hz;     /* rate of ts_airbrake_command (100) */
} ts_site;

typedef struct {
    double height_agl_m;
    double vertical_speed_mps;
    double predicted_apogee_agl_m; /* NaN when not predicting */
    int phase;                     /* enum ts_phase */
} ts_telemetry_state;

int ts_abi_version(void);
int ts_init(const ts_site *site, const char *config);
void ts_feed(double t_s, int kind, int id, const double *values, int n_values);
void ts_step(double t_s);
double ts_airbrake_command(void);
void ts_telemetry(ts_telemetry_state *out);

#endif
