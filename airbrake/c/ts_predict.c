/* Apogee prediction and the predictive decision: see ts_predict.h. The arithmetic and its order are
 * airbrake/predictor.py's and airbrake/computer.py's. */
#include "ts_predict.h"

/* bisect_right(xs, x) - 1 for sorted xs with xs[0] < x < xs[n - 1]: the i with xs[i] <= x < xs[i + 1],
 * by halving (log2 n comparisons: the drag tables have hundreds of points) */
static long bracket(const ts_real *xs, long n, ts_real x)
{
    long lo = 0, hi = n - 1;
    while (hi - lo > 1) {
        const long mid = lo + (hi - lo) / 2;
        if (xs[mid] <= x)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

ts_real ts_interp(ts_real x, const ts_real *xs, const ts_real *ys, long n)
{
    /* clamped at both ends, linear in between (airbrake.model.interp) */
    if (x <= xs[0])
        return ys[0];
    if (x >= xs[n - 1])
        return ys[n - 1];
    const long i = bracket(xs, n, x);
    const ts_real f = (x - xs[i]) / (xs[i + 1] - xs[i]);
    return ys[i] + f * (ys[i + 1] - ys[i]);
}

static ts_real gravity(ts_real h, ts_real g_pad)
{
    /* g_pad (r / (r + h))^2 */
    const ts_real ratio = TS_PRED_EARTH_RADIUS_M / (TS_PRED_EARTH_RADIUS_M + h);
    return g_pad * (ratio * ratio);
}

static ts_real temperature(ts_real h, ts_real t0, ts_real lapse) { return ts_max(t0 - lapse * h, R(150.0)); }

static ts_real density_at(ts_real t, ts_real p0, ts_real t0, ts_real lapse)
{
    /* rho = p0 (T / T0)^(g0 / (R L)) / (R T) */
    return p0 * TS_POW(t / t0, TS_PRED_G0 / (TS_PRED_R_AIR * lapse)) / (TS_PRED_R_AIR * t);
}

static void point_mass_accel(ts_real h, ts_real vz, ts_real vh, const ts_real *mach_grid, const ts_real *cd_grid,
                             long n_grid, ts_real area_over_2m, ts_real p0, ts_real t0, ts_real lapse, ts_real g_pad,
                             ts_real *az, ts_real *ah)
{
    const ts_real g = gravity(h, g_pad);
    const ts_real speed = TS_HYPOT(vz, vh);
    if (speed <= R(0.0)) {
        *az = -g, *ah = R(0.0);
        return;
    }
    const ts_real t = temperature(h, t0, lapse);
    const ts_real rho = density_at(t, p0, t0, lapse);
    const ts_real speed_of_sound = TS_SQRT(TS_PRED_GAMMA * TS_PRED_R_AIR * t);
    const ts_real drag = rho * ts_interp(speed / speed_of_sound, mach_grid, cd_grid, n_grid) * area_over_2m * speed;
    *az = -g - drag * vz, *ah = -drag * vh;
}

ts_real ts_apogee_rk4(ts_real h, ts_real vz, ts_real vh, long steps, const ts_real *mach_grid,
                      const ts_real *cd_grid, long n_grid, ts_real area_over_2m, ts_real p0, ts_real t0,
                      ts_real lapse, ts_real g_pad)
{
    if (vz <= R(0.0))
        return h;
    const ts_real dt = vz / gravity(h, g_pad) / (ts_real)steps;
    for (long k = 0; k < 4 * steps; k++) {
        ts_real az1, ax1, az2, ax2, az3, ax3, az4, ax4;
        point_mass_accel(h, vz, vh, mach_grid, cd_grid, n_grid, area_over_2m, p0, t0, lapse, g_pad, &az1, &ax1);
        point_mass_accel(h + R(0.5) * dt * vz, vz + R(0.5) * dt * az1, vh + R(0.5) * dt * ax1, mach_grid, cd_grid,
                         n_grid, area_over_2m, p0, t0, lapse, g_pad, &az2, &ax2);
        const ts_real vz2 = vz + R(0.5) * dt * az1;
        point_mass_accel(h + R(0.5) * dt * vz2, vz + R(0.5) * dt * az2, vh + R(0.5) * dt * ax2, mach_grid, cd_grid,
                         n_grid, area_over_2m, p0, t0, lapse, g_pad, &az3, &ax3);
        const ts_real vz3 = vz + R(0.5) * dt * az2;
        point_mass_accel(h + dt * vz3, vz + dt * az3, vh + dt * ax3, mach_grid, cd_grid, n_grid, area_over_2m, p0, t0,
                         lapse, g_pad, &az4, &ax4);
        const ts_real vz4 = vz + dt * az3;
        const ts_real h_new = h + dt / R(6.0) * (vz + R(2.0) * vz2 + R(2.0) * vz3 + vz4);
        const ts_real vz_new = vz + dt / R(6.0) * (az1 + R(2.0) * az2 + R(2.0) * az3 + az4);
        const ts_real vh_new = vh + dt / R(6.0) * (ax1 + R(2.0) * ax2 + R(2.0) * ax3 + ax4);
        if (vz_new <= R(0.0)) {
            const ts_real tau = dt * vz / (vz - vz_new);
            return h + R(0.5) * vz * tau;
        }
        h = h_new, vz = vz_new, vh = vh_new;
    }
    return h;
}

/* clean Cd(M) + dCd bilinear in (deployment, M) (airbrake.model.VehicleModel.cd_total) */
static ts_real cd_total(ts_real mach, ts_real deployment, const ts_real *tables)
{
    const long n_mach = (long)tables[TS_T_N_MACH], n_dep = (long)tables[TS_T_N_DEP];
    const long n_bm = (long)tables[TS_T_N_BRAKE_MACH];
    const ts_real *mach_tab = tables + TS_T_HEAD, *cd_tab = mach_tab + n_mach, *dep = cd_tab + n_mach;
    const ts_real *brake_mach = dep + n_dep, *rows = brake_mach + n_bm;
    const ts_real clean = ts_interp(mach, mach_tab, cd_tab, n_mach);
    if (deployment <= dep[0])
        return clean + ts_interp(mach, brake_mach, rows, n_bm);
    if (deployment >= dep[n_dep - 1])
        return clean + ts_interp(mach, brake_mach, rows + (n_dep - 1) * n_bm, n_bm);
    const long i = bracket(dep, n_dep, deployment);
    const ts_real below = ts_interp(mach, brake_mach, rows + i * n_bm, n_bm);
    const ts_real above = ts_interp(mach, brake_mach, rows + (i + 1) * n_bm, n_bm);
    return clean + (below + (deployment - dep[i]) / (dep[i + 1] - dep[i]) * (above - below));
}

void ts_closed_form_first(ts_real h, ts_real vz, ts_real vh, const ts_real *air, ts_real *first)
{
    const ts_real g_pad = air[TS_A_G_PAD], t0 = air[TS_A_T0], lapse = air[TS_A_LAPSE];
    for (int i = 0; i < TS_N_FIRST; i++)
        first[i] = R(0.0);
    first[TS_F_H] = h, first[TS_F_VZ] = vz;
    if (vz <= R(0.0))
        return;
    const ts_real speed = TS_SQRT(vz * vz + vh * vh);
    first[TS_F_SLANT] = speed > R(0.0) ? vz / speed : R(1.0);
    first[TS_F_V_REP] = R(0.5) * speed;
    const ts_real dh = vz * vz / (R(2.0) * gravity(h, g_pad));        /* the vacuum climb */
    const ts_real h_rep = h + (R(1.0) / R(3.0)) * dh;
    first[TS_F_G] = gravity(h + R(0.5) * dh, g_pad);
    const ts_real t_rep = temperature(h_rep, t0, lapse);
    first[TS_F_RHO] = density_at(t_rep, air[TS_A_P0], t0, lapse);
    first[TS_F_MACH] = first[TS_F_V_REP] / TS_SQRT(TS_PRED_GAMMA * TS_PRED_R_AIR * t_rep);
}

ts_real ts_closed_form_apogee(ts_real deployment, const ts_real *first, const ts_real *tables, const ts_real *air)
{
    /* the second iteration of dh = ln(1 + k v^2 / g) / (2 k), k = rho Cd A / (2 m) / cos(pitch) */
    const ts_real h = first[TS_F_H], vz = first[TS_F_VZ], slant = first[TS_F_SLANT];
    const ts_real area = air[TS_A_AREA_M2], mass = air[TS_A_MASS_KG], g_pad = air[TS_A_G_PAD];
    const ts_real t0 = air[TS_A_T0], lapse = air[TS_A_LAPSE];
    if (vz <= R(0.0))
        return h;
    ts_real cd = cd_total(first[TS_F_MACH], deployment, tables);
    ts_real k = first[TS_F_RHO] * cd * area / (R(2.0) * mass) / slant;
    ts_real dh = TS_LOG1P(k * vz * vz / first[TS_F_G]) / (R(2.0) * k);
    const ts_real h_rep = h + (R(1.0) / R(3.0)) * dh;
    const ts_real g = gravity(h + R(0.5) * dh, g_pad);
    const ts_real t_rep = temperature(h_rep, t0, lapse);
    const ts_real rho = density_at(t_rep, air[TS_A_P0], t0, lapse);
    const ts_real mach = first[TS_F_V_REP] / TS_SQRT(TS_PRED_GAMMA * TS_PRED_R_AIR * t_rep);
    cd = cd_total(mach, deployment, tables);
    k = rho * cd * area / (R(2.0) * mass) / slant;
    dh = TS_LOG1P(k * vz * vz / g) / (R(2.0) * k);
    return h + dh;
}

ts_real ts_closed_form_deployment(ts_real goal, long bisections, const ts_real *first, const ts_real *tables,
                                  const ts_real *air)
{
    if (ts_closed_form_apogee(R(0.0), first, tables, air) <= goal)
        return R(0.0);
    if (ts_closed_form_apogee(R(1.0), first, tables, air) >= goal)
        return R(1.0);
    ts_real lo = R(0.0), hi = R(1.0);
    for (long i = 0; i < bisections; i++) {
        const ts_real mid = R(0.5) * (lo + hi);
        if (ts_closed_form_apogee(mid, first, tables, air) > goal)
            lo = mid;
        else
            hi = mid;
    }
    return R(0.5) * (lo + hi);
}

/* The closed form corrected by RK4 every `every` calls (airbrake.controllers.RefreshedPrediction):
 * returns the prediction; *calls and *bias are updated. */
static ts_real refreshed(ts_real deployment, ts_real *calls, ts_real *bias, long every, ts_real vh,
                         const ts_real *first, const ts_real *tables, const ts_real *air)
{
    const ts_real h = first[TS_F_H], vz = first[TS_F_VZ];
    const ts_real closed = vz <= R(0.0) ? h : ts_closed_form_apogee(deployment, first, tables, air);
    if ((long)*calls % every == 0) {
        const long n_dep = (long)tables[TS_T_N_DEP], n_grid = (long)tables[TS_T_N_GRID];
        const ts_real *dep = tables + TS_T_HEAD + 2 * (long)tables[TS_T_N_MACH];
        const ts_real *grid = dep + n_dep + (long)tables[TS_T_N_BRAKE_MACH] * (1 + n_dep);
        const ts_real *clean = grid + n_grid, *rows = clean + n_grid;
        ts_real cd_grid[TS_MAX_GRID];
        /* VehicleModel.cd_curve: clean + the rows interpolated in deployment */
        if (deployment <= dep[0]) {
            for (long j = 0; j < n_grid; j++)
                cd_grid[j] = clean[j] + rows[j];
        } else if (deployment >= dep[n_dep - 1]) {
            for (long j = 0; j < n_grid; j++)
                cd_grid[j] = clean[j] + rows[(n_dep - 1) * n_grid + j];
        } else {
            const long i = bracket(dep, n_dep, deployment);
            const ts_real f = (deployment - dep[i]) / (dep[i + 1] - dep[i]);
            for (long j = 0; j < n_grid; j++)
                cd_grid[j] = clean[j] + (rows[i * n_grid + j] + f * (rows[(i + 1) * n_grid + j] - rows[i * n_grid + j]));
        }
        *bias = ts_apogee_rk4(h, vz, vh, 16, grid, cd_grid, n_grid, air[TS_A_AREA_M2] / (R(2.0) * air[TS_A_MASS_KG]),
                              air[TS_A_P0], air[TS_A_T0], air[TS_A_LAPSE], air[TS_A_G_PAD]) - closed;
    }
    *calls = *calls + R(1.0);
    return closed + *bias;
}

long ts_predictive_decision(ts_real *state, const ts_real *in, const ts_real *tables, ts_real *out)
{
    const ts_real h = in[TS_D_H], vz = in[TS_D_VZ], vh = in[TS_D_VH];
    const ts_real *air = in + TS_D_AIR;
    const ts_real t0 = air[TS_A_T0], lapse = air[TS_A_LAPSE], g_pad = air[TS_A_G_PAD];
    const long every = (long)in[TS_D_EVERY];
    const ts_real target = in[TS_D_TARGET];
    if (in[TS_D_BURNOUT] == R(0.0)) {
        state[TS_DS_COMMANDED] = R(0.0), state[TS_DS_LAST_STATE] = (ts_real)TS_S_BOOST;
        out[0] = R(0.0), out[1] = (ts_real)NAN;
        return TS_S_BOOST;
    }
    ts_real first[TS_N_FIRST];
    ts_closed_form_first(h, vz, vh, air, first);
    const ts_real speed = TS_SQRT(vz * vz + vh * vh);
    long rule = TS_S_CONTROL;
    if (speed / TS_SQRT(TS_PRED_GAMMA * TS_PRED_R_AIR * temperature(h, t0, lapse)) > in[TS_D_MACH_LIMIT])
        rule = TS_S_MACH_LIMIT;
    else if (vz / gravity(h, g_pad) < in[TS_D_RETRACT_S])
        rule = TS_S_RETRACT;
    if (rule != TS_S_CONTROL) {
        ts_real calls = state[TS_DS_LAST_STATE] != (ts_real)rule ? R(0.0) : state[TS_DS_CLOSED_CALLS];
        ts_real bias = state[TS_DS_CLOSED_BIAS];
        out[1] = refreshed(R(0.0), &calls, &bias, every, vh, first, tables, air);
        state[TS_DS_CLOSED_CALLS] = calls, state[TS_DS_CLOSED_BIAS] = bias;
        state[TS_DS_COMMANDED] = R(0.0), state[TS_DS_LAST_STATE] = (ts_real)rule;
        out[0] = R(0.0);
        return rule;
    }
    const ts_real predicted = refreshed(state[TS_DS_COMMANDED], &state[TS_DS_CALLS], &state[TS_DS_BIAS], every, vh,
                                        first, tables, air);
    out[1] = predicted;
    const ts_real bias = state[TS_DS_BIAS];
    const ts_real deadband = in[TS_D_HOLD_DEADBAND], authority_m = in[TS_D_HOLD_AUTHORITY];
    if (deadband > R(0.0) && TS_FABS(predicted - target) < deadband) {
        state[TS_DS_LAST_STATE] = (ts_real)TS_S_CONTROL;       /* hold: the command stays what it was */
        out[0] = state[TS_DS_COMMANDED];
        return TS_S_CONTROL;
    }
    if (authority_m > R(0.0)) {
        ts_real authority = R(0.0);
        if (vz > R(0.0))
            authority = ts_closed_form_apogee(R(0.0), first, tables, air) - ts_closed_form_apogee(R(1.0), first, tables, air);
        if (authority < authority_m) {
            state[TS_DS_LAST_STATE] = (ts_real)TS_S_CONTROL;
            out[0] = state[TS_DS_COMMANDED];
            return TS_S_CONTROL;
        }
    }
    const ts_real goal = target - bias;
    ts_real command;
    if (vz <= R(0.0))
        command = h <= goal ? R(0.0) : R(1.0);
    else
        command = ts_closed_form_deployment(goal, 12, first, tables, air);
    state[TS_DS_COMMANDED] = command, state[TS_DS_LAST_STATE] = (ts_real)TS_S_CONTROL;
    out[0] = command;
    return TS_S_CONTROL;
}
