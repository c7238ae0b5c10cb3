/* tellsim flight computer: apogee prediction and the predictive airbrake decision
 * (airbrake/predictor.py, airbrake/computer.py; the equations and their sources are there).
 *
 * The vehicle's drag travels in one table array (ts_tables layout below), its other numbers and the
 * air in ts_air. No heap; a Mach grid has at most TS_MAX_GRID points. */
#ifndef TS_PREDICT_H
#define TS_PREDICT_H

#include "ts_real.h"

#define TS_MAX_GRID 512
#define TS_PRED_G0 R(9.80665)                          /* m/s^2 */
#define TS_PRED_R_AIR R(8.31446261815324 / 0.0289644)   /* J/(kg K): CODATA 2018 R over the ISA molar mass */
#define TS_PRED_GAMMA R(1.4)
#define TS_PRED_EARTH_RADIUS_M R(6371000.0)

/* The drag tables: [n_mach, n_dep, n_brake_mach, n_grid] then the clean Cd(M) (mach, cd: n_mach each),
 * the brakes' deployments (n_dep), their Mach grid (n_brake_mach) and dCd rows (n_dep x n_brake_mach),
 * and the same on the union grid for the RK4 (grid, clean Cd on it, dCd rows: n_grid, n_grid,
 * n_dep x n_grid). */
enum ts_table_head { TS_T_N_MACH, TS_T_N_DEP, TS_T_N_BRAKE_MACH, TS_T_N_GRID, TS_T_HEAD };

/* The air and the vehicle: reference area, coast mass, the pad's pressure and temperature, the lapse
 * rate and gravity at the pad. */
enum ts_air { TS_A_AREA_M2, TS_A_MASS_KG, TS_A_P0, TS_A_T0, TS_A_LAPSE, TS_A_G_PAD, TS_N_AIR };

/* The closed form's state-only first point (airbrake/predictor.py ClosedForm): h, v_z, cos(pitch),
 * the representative speed, gravity, density and Mach of the first iteration. */
enum ts_first { TS_F_H, TS_F_VZ, TS_F_SLANT, TS_F_V_REP, TS_F_G, TS_F_RHO, TS_F_MACH, TS_N_FIRST };

/* The predictive decision's inputs (one array) */
enum ts_decision_in { TS_D_H, TS_D_VZ, TS_D_VH, TS_D_BURNOUT, TS_D_MACH_LIMIT, TS_D_RETRACT_S, TS_D_TARGET,
                      TS_D_EVERY, TS_D_HOLD_DEADBAND, TS_D_HOLD_AUTHORITY, TS_D_AIR,
                      TS_N_DECISION_IN = TS_D_AIR + TS_N_AIR };   /* the air (TS_N_AIR) from TS_D_AIR on */
/* and its state (kept between calls) */
enum ts_decision_state { TS_DS_COMMANDED, TS_DS_LAST_STATE, TS_DS_CALLS, TS_DS_BIAS, TS_DS_CLOSED_CALLS,
                         TS_DS_CLOSED_BIAS, TS_N_DECISION_STATE };
/* the controller's state codes (control.csv) */
enum ts_code { TS_S_OFF, TS_S_BOOST, TS_S_MACH_LIMIT, TS_S_CONTROL, TS_S_RETRACT, TS_S_NO_DATA };

ts_real ts_interp(ts_real x, const ts_real *xs, const ts_real *ys, long n);
/* RK4 apogee of (h, v_z, v_h) with Cd(M) on (mach_grid, cd_grid); area_over_2m = A / (2 m) */
ts_real ts_apogee_rk4(ts_real h, ts_real vz, ts_real vh, long steps, const ts_real *mach_grid,
                      const ts_real *cd_grid, long n_grid, ts_real area_over_2m, ts_real p0, ts_real t0,
                      ts_real lapse, ts_real g_pad);
/* the closed form's first point into first (TS_N_FIRST) from h, v_z, v_h */
void ts_closed_form_first(ts_real h, ts_real vz, ts_real vh, const ts_real *air, ts_real *first);
/* the closed form's apogee at `deployment` */
ts_real ts_closed_form_apogee(ts_real deployment, const ts_real *first, const ts_real *tables, const ts_real *air);
/* the deployment in [0, 1] whose closed-form apogee is goal, by bisection */
ts_real ts_closed_form_deployment(ts_real goal, long bisections, const ts_real *first, const ts_real *tables,
                                  const ts_real *air);
/* the predictive controller's decision: the rules, the refreshed prediction and the bisection;
 * state (TS_N_DECISION_STATE) is updated in place; out[0] the command, out[1] the predicted apogee;
 * returns the state code */
long ts_predictive_decision(ts_real *state, const ts_real *in, const ts_real *tables, ts_real *out);

#endif
