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
 * config: KEY=VALUE words, each optional: target (m, the height the barometer should read; default
 * the site's target), alpha and beta (the filter's gains, 0.02 and 0.0005) and hold (s, 0.5); e.g.
 * "target=3100 alpha=0.03". `tellsim tune --flight-code` searches them.
 * The arithmetic type is a build choice: -DTS_REAL_FLOAT for float (the Cortex-M4F's FPU is single
 * precision only), double by default.
 */
#include <math.h>
#include <stddef.h>
#include "../tellsim_flight.h"

#ifdef TS_REAL_FLOAT
typedef float real;
#define POW powf
#define LOG logf
#else
typedef double real;
#define POW pow
#define LOG log
#endif

#define R(x) ((real)(x))           /* a literal in the build's type: no hidden double arithmetic */
#define G0 R(9.80665)
#define R_AIR R(287.05287)
#define LAPSE R(0.0065)
#define ALPHA R(0.02)
#define BETA R(0.0005)
#define HOLD_S R(0.5)
#define MAX_SPEED R(250.0)

static struct {
    real target, p0_sum, t0_sum, p0, t0;
    int pad_samples, phase;
    real h, v, ax, last_t, k, command, decided_at;
    real alpha, beta, hold;
} s;

int ts_abi_version(void) { return TS_ABI_VERSION; }

/* the number after `name=` in config, a word of its own (at the start or after a space or comma), or
 * fallback: "target=3100 alpha=0.03" */
static double config_number(const char *config, const char *name, double fallback) {
    const char *p;
    if (config == NULL) return fallback;
    for (p = config; *p; p++) {
        const char *q = p, *n = name;
        if (p != config && p[-1] != ' ' && p[-1] != ',') continue;
        while (*n && *q == *n) q++, n++;
        if (*n == '\0' && *q == '=') {
            double value = 0.0, scale = 0.0;
            for (q++; *q; q++) {
                if (*q >= '0' && *q <= '9') {
                    value = value * 10.0 + (*q - '0');
                    if (scale > 0.0) scale *= 10.0;
                } else if (*q == '.' && scale == 0.0) {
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
    s.target = (real)config_number(config, "target", site->target_apogee_agl_m);
    s.alpha = (real)config_number(config, "alpha", (double)ALPHA);
    s.beta = (real)config_number(config, "beta", (double)BETA);
    s.hold = (real)config_number(config, "hold", (double)HOLD_S);
    s.p0_sum = s.t0_sum = 0.0;
    s.pad_samples = 0;
    s.phase = TS_PAD;
    s.h = s.v = s.ax = s.k = s.command = R(0.0);
    s.last_t = R(NAN);
    s.decided_at = R(-1e9);
    return s.target > R(0.0) && s.alpha > R(0.0) && s.alpha < R(1.0) && s.beta >= R(0.0) ? 0 : 1;
}

static real baro_height(real p) {
    return s.t0 / LAPSE * (R(1.0) - POW(p / s.p0, R_AIR * LAPSE / G0));
}

void ts_feed(double t_s, int kind, int id, const double *values, int n_values) {
    if (kind == TS_ACCELEROMETER && n_values >= 1) {
        s.ax = (real)values[0];
    } else if (kind == TS_BAROMETER && id == 0 && n_values >= 2) {
        if (t_s < 0.0) {
            s.p0_sum += (real)values[0];
            s.t0_sum += (real)values[1];
            s.pad_samples++;
        } else {
            if (s.pad_samples > 0 && s.p0 == R(0.0)) {
                s.p0 = s.p0_sum / (real)s.pad_samples;
                s.t0 = s.t0_sum / (real)s.pad_samples;
            }
            if (s.p0 > R(0.0)) {
                real r = baro_height((real)values[0]) - s.h;
                s.h += s.alpha * r;
                s.v += s.beta * r / R(0.001);
            }
        }
    }
}

void ts_step(double t_s) {
    real dt = isnan(s.last_t) ? R(0.0) : (real)t_s - s.last_t;
    s.last_t = (real)t_s;
    if (t_s < 0.0) return;
    if (s.phase == TS_PAD && s.ax > R(3.0) * G0) s.phase = TS_BOOST;
    if (s.phase == TS_BOOST && s.ax < R(0.0)) s.phase = TS_COAST;
    if (s.phase == TS_COAST && s.v < R(0.0)) s.phase = TS_DESCENT;
    if (s.phase != TS_PAD) {
        s.v += (s.ax - G0) * dt;
        s.h += s.v * dt;
    }
    if (s.phase == TS_COAST && s.v > R(1.0)) s.k = -s.ax / (s.v * s.v);
}

static real predicted_apogee(void) {
    if (s.phase != TS_COAST || s.k <= R(0.0)) return R(NAN);
    return s.h + LOG(R(1.0) + s.k * s.v * s.v / G0) / (R(2.0) * s.k);
}

double ts_airbrake_command(void) {
    real apogee = predicted_apogee();
    if (s.phase != TS_COAST || isnan(apogee) || s.v > MAX_SPEED || s.v < R(60.0)) {
        s.command = R(0.0);
    } else if (s.last_t - s.decided_at >= s.hold) {
        real wanted = apogee > s.target ? R(1.0) : R(0.0);
        if (wanted != s.command) {
            s.command = wanted;
            s.decided_at = s.last_t;
        }
    }
    return (double)s.command;
}

void ts_telemetry(ts_telemetry_state *out) {
    out->height_agl_m = (double)s.h;
    out->vertical_speed_mps = (double)s.v;
    out->predicted_apogee_agl_m = (double)predicted_apogee();
    out->phase = s.phase;
}
