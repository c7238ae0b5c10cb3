/*
 * A deliberately broken flight computer for tellsim's tests of the flight-code ABI: config
 * "crash" dereferences NULL at 3 s, "nan" commands NaN after 3 s, "hang" loops forever at 3 s,
 * "refuse" fails ts_init.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>
#include "../tellsim_flight.h"

static char mode[16];

int ts_abi_version(void) { return TS_ABI_VERSION; }

int ts_init(const ts_site *site, const char *config) {
    (void)site;
    strncpy(mode, config ? config : "", sizeof mode - 1);
    return strcmp(mode, "refuse") == 0;
}

void ts_feed(double t_s, int kind, int id, const double *values, int n_values) {
    (void)t_s; (void)kind; (void)id; (void)values; (void)n_values;
}

void ts_step(double t_s) {
    if (t_s > 3.0 && strcmp(mode, "crash") == 0) {
        volatile int *nowhere = NULL;
        *nowhere = 1;
    }
    if (t_s > 3.0 && strcmp(mode, "hang") == 0) {
        volatile unsigned long spin = 0;
        for (;;) spin++;             /* volatile: the loop may not be assumed to end */
    }
}

double ts_airbrake_command(void) { return strcmp(mode, "nan") == 0 ? NAN : 0.0; }

void ts_telemetry(ts_telemetry_state *out) {
    out->height_agl_m = 0.0;
    out->vertical_speed_mps = 0.0;
    out->predicted_apogee_agl_m = NAN;
    out->phase = TS_PAD;
}
