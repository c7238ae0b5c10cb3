/*
 * A deliberately simple flight computer for the tellsim flight-code ABI (../tellsim_flight.h):
 * a fixed-gain alpha-beta filter and a bang-bang airbrake rule. An example and a test of the
 * ABI, not a competitor of the default estimator.
 *
 * Height: barometer 0 converted with the pad's mean pressure p0 and temperature T0 and the
 * standard lapse L (hypsometric): h = T0 / L (1 - (p / p0)^(R L / g)).
 * Filter (every 1 ms step, a the accelerometer's x specific force less g, as if vertical):
 *     v += (a - g) dt,  h += v dt;  on a barometer sample r = h_baro - h: h += ALPHA r, v += BETA r
 * Apogee with quadratic drag, k = -a_x / v^2 measured in the coast (the brakes' drag included):
 *     h_apogee = h + ln(1 + k v^2 / g) / (2 k)
 * Rule: in the coast, above 60 m/s below MAX_SPEED, open fully while the predicted apogee is over
 * the target, close otherwise, each decision held at least HOLD_S.
 * config: "target=3048" overrides the site's target (the height the barometer should read).
 */
#include <math.h>
#include <stddef.h>
#include "../tellsim_flight.h"

#define G0 9.80665
#define R_AIR 287.05287
#define LAPSE 0.0065
#define ALPHA 0.02
#define BETA 0.0005
#define HOLD_S 0.5
#define MAX_SPEED 250.0

static struct {
    double target, p0_sum, t0_sum, p0, t0;
    int pad_samples, phase;
    double h, v, ax, last_t, k, command, decided_at;
} s;

int ts_abi_version(void) { return TS_ABI_VERSION; }

static double parse_target(const char *config, double fallback) {
    const char *p = config;
    if (p == NULL) return fallback;
    for (; *p; p++) {
        if (p[0] == 't' && p[1] == 'a' && p[2] == 'r' && p[3] == 'g' && p[4] == 'e' && p[5] == 't' && p[6] == '=') {
            double value = 0.0, scale = 0.0;
            for (p += 7; *p; p++) {
                if (*p >= '0' && *p <= '9') {
                    value = value * 10.0 + (*p - '0');
                    if (scale > 0.0) scale *= 10.0;
                } else if (*p == '.' && scale == 0.0) {
                    scale = 1.0;
                } else {
                    break;
                }
            }
            return scale > 0.0 ? value / scale : value;
        }
    }
    return fallback;
}

int ts_init(const ts_site *site, const char *config) {
    s.target = parse_target(config, site->target_apogee_agl_m);
    s.p0_sum = s.t0_sum = 0.0;
    s.pad_samples = 0;
    s.phase = TS_PAD;
    s.h = s.v = s.ax = s.k = s.command = 0.0;
    s.last_t = NAN;
    s.decided_at = -1e9;
    return s.target > 0.0 ? 0 : 1;
}

static double baro_height(double p) {
    return s.t0 / LAPSE * (1.0 - pow(p / s.p0, R_AIR * LAPSE / G0));
}

void ts_feed(double t_s, int kind, int id, const double *values, int n_values) {
    if (kind == TS_ACCELEROMETER && n_values >= 1) {
        s.ax = values[0];
    } else if (kind == TS_BAROMETER && id == 0 && n_values >= 2) {
        if (t_s < 0.0) {
            s.p0_sum += values[0];
            s.t0_sum += values[1];
            s.pad_samples++;
        } else {
            if (s.pad_samples > 0 && s.p0 == 0.0) {
                s.p0 = s.p0_sum / s.pad_samples;
                s.t0 = s.t0_sum / s.pad_samples;
            }
            if (s.p0 > 0.0) {
                double r = baro_height(values[0]) - s.h;
                s.h += ALPHA * r;
                s.v += BETA * r / 0.001;
            }
        }
    }
}

void ts_step(double t_s) {
    double dt = isnan(s.last_t) ? 0.0 : t_s - s.last_t;
    s.last_t = t_s;
    if (t_s < 0.0) return;
    if (s.phase == TS_PAD && s.ax > 3.0 * G0) s.phase = TS_BOOST;
    if (s.phase == TS_BOOST && s.ax < 0.0) s.phase = TS_COAST;
    if (s.phase == TS_COAST && s.v < 0.0) s.phase = TS_DESCENT;
    if (s.phase != TS_PAD) {
        s.v += (s.ax - G0) * dt;
        s.h += s.v * dt;
    }
    if (s.phase == TS_COAST && s.v > 1.0) s.k = -s.ax / (s.v * s.v);
}

static double predicted_apogee(void) {
    if (s.phase != TS_COAST || s.k <= 0.0) return NAN;
    return s.h + log(1.0 + s.k * s.v * s.v / G0) / (2.0 * s.k);
}

double ts_airbrake_command(void) {
    double apogee = predicted_apogee();
    if (s.phase != TS_COAST || isnan(apogee) || s.v > MAX_SPEED || s.v < 60.0) {
        s.command = 0.0;
    } else if (s.last_t - s.decided_at >= HOLD_S) {
        double wanted = apogee > s.target ? 1.0 : 0.0;
        if (wanted != s.command) {
            s.command = wanted;
            s.decided_at = s.last_t;
        }
    }
    return s.command;
}

void ts_telemetry(ts_telemetry_state *out) {
    out->height_agl_m = s.h;
    out->vertical_speed_mps = s.v;
    out->predicted_apogee_agl_m = predicted_apogee();
    out->phase = s.phase;
}
