"""The flight computer's apogee predictions, compiled with numba: the RK4 integration
(airbrake.predictor.apogee_rk4), the closed form's second iteration (ClosedForm.apogee) and the
predictive controller's bisection (ClosedForm.deployment_for).

The arithmetic of airbrake.predictor and airbrake.model (AirModel, interp, cd_total), in the same
order, so the compiled and the Python forms give the same apogee to the last bit; the equations
and their sources are documented there. RK4 runs once per refresh of the controller: 64 steps of
four drag evaluations, which in Python cost more than the rest of a controller decision.
"""

from __future__ import annotations

import math

from numba import njit

from airbrake.model import G0, GAMMA, R_AIR

EARTH_RADIUS_M = 6371000.0


@njit(cache=True, inline="always")
def _interp(x, xs, ys):
    """airbrake.model.interp on arrays: clamped at both ends, linear in between."""
    n = len(xs)
    if x <= xs[0]:
        return ys[0]
    if x >= xs[n - 1]:
        return ys[n - 1]
    i = 0
    while xs[i + 1] <= x:          # bisect_right(xs, x) - 1
        i += 1
    f = (x - xs[i]) / (xs[i + 1] - xs[i])
    return ys[i] + f * (ys[i + 1] - ys[i])


@njit(cache=True, inline="always")
def _gravity(h, g_pad):
    """AirModel.gravity: g_pad (r / (r + h))^2."""
    ratio = EARTH_RADIUS_M / (EARTH_RADIUS_M + h)
    return g_pad * (ratio * ratio)


@njit(cache=True, inline="always")
def _temperature(h, t0, lapse):
    """AirModel.temperature_k: T0 - L h, at least 150 K."""
    return max(t0 - lapse * h, 150.0)


@njit(cache=True, inline="always")
def _density_at(t, p0, t0, lapse):
    """AirModel._density_at: rho = p0 (T / T0)^(g0 / (R L)) / (R T)."""
    return p0 * (t / t0) ** (G0 / (R_AIR * lapse)) / (R_AIR * t)


@njit(cache=True, inline="always")
def _accel(h, vz, vh, mach_grid, cd_grid, area_over_2m, p0, t0, lapse, g_pad):
    """(dvz/dt, dvh/dt) of the point mass: gravity g(h) and drag along the velocity."""
    g = _gravity(h, g_pad)
    speed = math.hypot(vz, vh)
    if speed <= 0.0:
        return -g, 0.0
    t = _temperature(h, t0, lapse)
    rho = _density_at(t, p0, t0, lapse)
    speed_of_sound = math.sqrt(GAMMA * R_AIR * t)
    drag = rho * _interp(speed / speed_of_sound, mach_grid, cd_grid) * area_over_2m * speed
    return -g - drag * vz, -drag * vh


@njit(cache=True)
def apogee_rk4(h, vz, vh, steps, mach_grid, cd_grid, area_over_2m, p0, t0, lapse, g_pad):
    """Height where v_z reaches 0, from (h, v_z, v_h); see airbrake.predictor.apogee_rk4."""
    if vz <= 0.0:
        return h
    dt = vz / _gravity(h, g_pad) / steps
    for _ in range(4 * steps):
        az1, ax1 = _accel(h, vz, vh, mach_grid, cd_grid, area_over_2m, p0, t0, lapse, g_pad)
        az2, ax2 = _accel(h + 0.5 * dt * vz, vz + 0.5 * dt * az1, vh + 0.5 * dt * ax1,
                          mach_grid, cd_grid, area_over_2m, p0, t0, lapse, g_pad)
        vz2 = vz + 0.5 * dt * az1
        az3, ax3 = _accel(h + 0.5 * dt * vz2, vz + 0.5 * dt * az2, vh + 0.5 * dt * ax2,
                          mach_grid, cd_grid, area_over_2m, p0, t0, lapse, g_pad)
        vz3 = vz + 0.5 * dt * az2
        az4, ax4 = _accel(h + dt * vz3, vz + dt * az3, vh + dt * ax3,
                          mach_grid, cd_grid, area_over_2m, p0, t0, lapse, g_pad)
        vz4 = vz + dt * az3
        h_new = h + dt / 6.0 * (vz + 2.0 * vz2 + 2.0 * vz3 + vz4)
        vz_new = vz + dt / 6.0 * (az1 + 2.0 * az2 + 2.0 * az3 + az4)
        vh_new = vh + dt / 6.0 * (ax1 + 2.0 * ax2 + 2.0 * ax3 + ax4)
        if vz_new <= 0.0:
            tau = dt * vz / (vz - vz_new)
            return h + 0.5 * vz * tau
        h, vz, vh = h_new, vz_new, vh_new
    return h


@njit(cache=True, inline="always")
def _cd_total(mach, deployment, mach_tab, cd_tab, deployment_tab, brake_mach, brake_rows):
    """airbrake.model.VehicleModel.cd_total: clean Cd(M) + dCd bilinear in (deployment, M)."""
    clean = _interp(mach, mach_tab, cd_tab)
    n = len(deployment_tab)
    if deployment <= deployment_tab[0]:
        return clean + _interp(mach, brake_mach, brake_rows[0])
    if deployment >= deployment_tab[n - 1]:
        return clean + _interp(mach, brake_mach, brake_rows[n - 1])
    i = 0
    while deployment_tab[i + 1] <= deployment:
        i += 1
    below = _interp(mach, brake_mach, brake_rows[i])
    above = _interp(mach, brake_mach, brake_rows[i + 1])
    return clean + (below + (deployment - deployment_tab[i]) / (deployment_tab[i + 1] - deployment_tab[i])
                    * (above - below))


@njit(cache=True)
def closed_form_apogee(deployment, h, vz, slant, v_rep, g_first, rho_first, mach_first, mach_tab, cd_tab,
                       deployment_tab, brake_mach, brake_rows, area_m2, mass_kg, p0, t0, lapse, g_pad):
    """airbrake.predictor.ClosedForm.apogee: the second iteration of the quadratic-drag climb
    dh = ln(1 + k v^2 / g) / (2 k) from the state-only first point (slant ... mach_first)."""
    if vz <= 0.0:
        return h
    cd = _cd_total(mach_first, deployment, mach_tab, cd_tab, deployment_tab, brake_mach, brake_rows)
    k = rho_first * cd * area_m2 / (2.0 * mass_kg) / slant
    dh = math.log1p(k * vz * vz / g_first) / (2.0 * k)
    h_rep = h + (1.0 / 3.0) * dh
    g = _gravity(h + 0.5 * dh, g_pad)
    t_rep = _temperature(h_rep, t0, lapse)
    rho = _density_at(t_rep, p0, t0, lapse)
    mach = v_rep / math.sqrt(GAMMA * R_AIR * t_rep)
    cd = _cd_total(mach, deployment, mach_tab, cd_tab, deployment_tab, brake_mach, brake_rows)
    k = rho * cd * area_m2 / (2.0 * mass_kg) / slant
    dh = math.log1p(k * vz * vz / g) / (2.0 * k)
    return h + dh


@njit(cache=True)
def closed_form_deployment(goal, bisections, h, vz, slant, v_rep, g_first, rho_first, mach_first, mach_tab,
                           cd_tab, deployment_tab, brake_mach, brake_rows, area_m2, mass_kg, p0, t0, lapse, g_pad):
    """The deployment in [0, 1] whose closed-form apogee is `goal`, by bisection (0 when even
    closed brakes stay under it, 1 when full brakes stay over it)."""
    if closed_form_apogee(0.0, h, vz, slant, v_rep, g_first, rho_first, mach_first, mach_tab, cd_tab,
                          deployment_tab, brake_mach, brake_rows, area_m2, mass_kg, p0, t0, lapse, g_pad) <= goal:
        return 0.0
    if closed_form_apogee(1.0, h, vz, slant, v_rep, g_first, rho_first, mach_first, mach_tab, cd_tab,
                          deployment_tab, brake_mach, brake_rows, area_m2, mass_kg, p0, t0, lapse, g_pad) >= goal:
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(bisections):
        mid = 0.5 * (lo + hi)
        if closed_form_apogee(mid, h, vz, slant, v_rep, g_first, rho_first, mach_first, mach_tab, cd_tab,
                              deployment_tab, brake_mach, brake_rows, area_m2, mass_kg, p0, t0, lapse,
                              g_pad) > goal:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# -- the whole predictive decision (airbrake.computer.AirbrakeComputer.decide) -------------------
# rows of its state array
(D_COMMANDED, D_LAST_STATE, D_CALLS, D_BIAS, D_CLOSED_CALLS, D_CLOSED_BIAS, N_DECISION_STATE) = range(7)
# state codes (sim.loop's control.csv codes)
S_OFF, S_BOOST, S_MACH_LIMIT, S_CONTROL, S_RETRACT, S_NO_DATA = 0, 1, 2, 3, 4, 5


@njit(cache=True, inline="always")
def _cd_curve(deployment, clean, rows, deployment_tab):
    """VehicleModel.cd_curve's Cd on its Mach grid: clean + the rows interpolated in deployment."""
    n = len(deployment_tab)
    if deployment <= deployment_tab[0]:
        return clean + rows[0]
    if deployment >= deployment_tab[n - 1]:
        return clean + rows[n - 1]
    i = 0
    while deployment_tab[i + 1] <= deployment:      # bisect_right - 1
        i += 1
    f = (deployment - deployment_tab[i]) / (deployment_tab[i + 1] - deployment_tab[i])
    return clean + (rows[i] + f * (rows[i + 1] - rows[i]))


@njit(cache=True)
def _refreshed(deployment, calls, bias, every, h, vz, vh, slant, v_rep, g_first, rho_first, mach_first, mach_tab,
               cd_tab, deployment_tab, brake_mach, brake_rows, grid, clean, grid_rows, area_m2, mass_kg, p0, t0,
               lapse, g_pad):
    """airbrake.controllers.RefreshedPrediction: the closed form, corrected by RK4 every `every`
    calls; returns (prediction, calls, bias)."""
    if vz <= 0.0:
        closed = h
    else:
        closed = closed_form_apogee(deployment, h, vz, slant, v_rep, g_first, rho_first, mach_first, mach_tab,
                                    cd_tab, deployment_tab, brake_mach, brake_rows, area_m2, mass_kg, p0, t0, lapse,
                                    g_pad)
    if calls % every == 0:
        cd_grid = _cd_curve(deployment, clean, grid_rows, deployment_tab)
        bias = apogee_rk4(h, vz, vh, 16, grid, cd_grid, area_m2 / (2.0 * mass_kg), p0, t0, lapse, g_pad) - closed
    return closed + bias, calls + 1, bias


@njit(cache=True)
def predictive_decision(state, h, vz, vh, burnout, mach_limit, retract_s, target, every, hold_deadband_m,
                        hold_authority_m, mach_tab, cd_tab, deployment_tab, brake_mach, brake_rows, grid, clean,
                        grid_rows, area_m2, mass_kg, p0, t0, lapse, g_pad):
    """AirbrakeComputer.decide for the predictive controller, compiled: the rules (boost, the Mach
    limit, retract before apogee), the refreshed predictions and the bisection for the deployment.
    `state` (D_* rows) is updated in place; returns (command, predicted apogee, state code)."""
    if not burnout:
        state[D_COMMANDED], state[D_LAST_STATE] = 0.0, S_BOOST
        return 0.0, math.nan, S_BOOST
    # ClosedForm's state-only first point (airbrake.predictor)
    slant = v_rep = g_first = rho_first = mach_first = 0.0
    if vz > 0.0:
        speed_h = math.sqrt(vz * vz + vh * vh)       # as ClosedForm
        slant = vz / speed_h if speed_h > 0 else 1.0
        v_rep = 0.5 * speed_h
        dh = vz * vz / (2.0 * _gravity(h, g_pad))
        h_rep = h + (1.0 / 3.0) * dh
        g_first = _gravity(h + 0.5 * dh, g_pad)
        t_rep = _temperature(h_rep, t0, lapse)
        rho_first = _density_at(t_rep, p0, t0, lapse)
        mach_first = v_rep / math.sqrt(GAMMA * R_AIR * t_rep)
    speed = math.sqrt(vz * vz + vh * vh)
    rule = S_CONTROL
    if speed / math.sqrt(GAMMA * R_AIR * _temperature(h, t0, lapse)) > mach_limit:
        rule = S_MACH_LIMIT
    elif vz / _gravity(h, g_pad) < retract_s:
        rule = S_RETRACT
    if rule != S_CONTROL:
        calls = 0.0 if state[D_LAST_STATE] != rule else state[D_CLOSED_CALLS]
        predicted, calls, bias = _refreshed(0.0, calls, state[D_CLOSED_BIAS], every, h, vz, vh, slant, v_rep, g_first,
                                            rho_first, mach_first, mach_tab, cd_tab, deployment_tab, brake_mach,
                                            brake_rows, grid, clean, grid_rows, area_m2, mass_kg, p0, t0, lapse, g_pad)
        state[D_CLOSED_CALLS], state[D_CLOSED_BIAS] = calls, bias
        state[D_COMMANDED], state[D_LAST_STATE] = 0.0, rule
        return 0.0, predicted, rule
    predicted, calls, bias = _refreshed(state[D_COMMANDED], state[D_CALLS], state[D_BIAS], every, h, vz, vh, slant,
                                        v_rep, g_first, rho_first, mach_first, mach_tab, cd_tab, deployment_tab,
                                        brake_mach, brake_rows, grid, clean, grid_rows, area_m2, mass_kg, p0, t0, lapse,
                                        g_pad)
    state[D_CALLS], state[D_BIAS] = calls, bias
    if hold_deadband_m > 0.0 and abs(predicted - target) < hold_deadband_m:
        state[D_LAST_STATE] = S_CONTROL                 # hold: the command stays what it was
        return state[D_COMMANDED], predicted, S_CONTROL
    if hold_authority_m > 0.0:
        authority = 0.0
        if vz > 0.0:
            authority = (closed_form_apogee(0.0, h, vz, slant, v_rep, g_first, rho_first, mach_first, mach_tab,
                                            cd_tab, deployment_tab, brake_mach, brake_rows, area_m2, mass_kg, p0, t0,
                                            lapse, g_pad)
                         - closed_form_apogee(1.0, h, vz, slant, v_rep, g_first, rho_first, mach_first, mach_tab,
                                              cd_tab, deployment_tab, brake_mach, brake_rows, area_m2, mass_kg, p0,
                                              t0, lapse, g_pad))
        if authority < hold_authority_m:
            state[D_LAST_STATE] = S_CONTROL
            return state[D_COMMANDED], predicted, S_CONTROL
    goal = target - bias
    if vz <= 0.0:
        command = 0.0 if h <= goal else 1.0
    else:
        command = closed_form_deployment(goal, 12, h, vz, slant, v_rep, g_first, rho_first, mach_first, mach_tab,
                                         cd_tab, deployment_tab, brake_mach, brake_rows, area_m2, mass_kg, p0, t0,
                                         lapse, g_pad)
    state[D_COMMANDED], state[D_LAST_STATE] = command, S_CONTROL
    return command, predicted, S_CONTROL
