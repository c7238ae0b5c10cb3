"""The descent's compiled integration (sim.descent holds the model, its constants and its
inputs): RK4 at DT_S from apogee to touchdown, the canopies opening as sim.recovery fires them.
Python reaches descent_kernel through sim.precompiled (ahead-of-time code, no numba to load).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.descent import (
    AIR_M,
    EARTH_RADIUS_M,
    G0,
    GAS_R,
    N_OUT,
    O_CDS,
    O_E,
    O_H,
    O_LOAD,
    O_N,
    O_T,
    O_VD,
    O_VE,
    O_VN,
    R_GEOPOTENTIAL_M,
)
from sim.wind import PROFILE_FLOOR_M, wind_profile_speed_mps


@njit(cache=True, inline="always")
def _density(h_agl, pad_msl, t_g, p_g, lapse):
    """rho of sim.atmosphere.Atmosphere at a height above the pad (geopotential, |L| >= 1e-6)."""
    h = pad_msl + h_agl
    dh = R_GEOPOTENTIAL_M * h / (R_GEOPOTENTIAL_M + h) - R_GEOPOTENTIAL_M * pad_msl / (R_GEOPOTENTIAL_M + pad_msl)
    t = t_g - lapse * dh
    p = p_g * (t / t_g) ** (G0 * AIR_M / (GAS_R * lapse))
    return p * AIR_M / (GAS_R * t)


_wind_speed = njit(cache=True, inline="always")(wind_profile_speed_mps)  # sim.wind's rule, compiled


@njit(cache=True, inline="always")
def _accel(h, vn, ve, vd, cds, body, air, wind):
    """(dvn, dve, dvd)/dt: gravity down, drag against the air-relative velocity."""
    speed = _wind_speed(h, wind.speed_mps, wind.reference_height_m, wind.exponent, PROFILE_FLOOR_M)
    an, ae = vn - speed * wind.towards_cos, ve - speed * wind.towards_sin
    v_air = math.sqrt(an * an + ae * ae + vd * vd)
    rho = _density(h, air.pad_msl_m, air.ground_temperature_k, air.ground_pressure_pa, air.lapse_k_per_m)
    k = 0.5 * rho * v_air * cds / body.mass_kg
    ratio = EARTH_RADIUS_M / (EARTH_RADIUS_M + h)
    return -k * an, -k * ae, body.g_pad_mps2 * ratio * ratio - k * vd


@njit(cache=True)
def descent_kernel(state, body, air, wind, chutes, dt, max_steps):
    """RK4 from state (t, north, east, height above pad, v_north, v_east, v_down) to touchdown.
    The main fires at the first step below chutes.main_height_m or at chutes.main_time_s (after
    the drogue). Returns (rows (N_OUT, n), main fire time or NaN)."""
    out = np.empty((N_OUT, max_steps + 1))
    t, n, e, h, vn, ve, vd = state[0], state[1], state[2], state[3], state[4], state[5], state[6]
    main_fired = math.nan
    k = 0
    while True:
        # the canopy now: the drogue from its firing, the main (replacing it) from its own
        if (
            math.isnan(main_fired)
            and t >= chutes.drogue_fire_s
            and (h <= chutes.main_height_m or t >= chutes.main_time_s)
        ):
            main_fired = t
        if not math.isnan(main_fired):
            cds = chutes.main_cds_m2 * min(1.0, (t - main_fired) / chutes.main_inflation_s)
        elif t >= chutes.drogue_fire_s:
            cds = chutes.drogue_cds_m2 * min(1.0, (t - chutes.drogue_fire_s) / chutes.drogue_inflation_s)
        else:
            cds = 0.0
        wind_here = _wind_speed(h, wind.speed_mps, wind.reference_height_m, wind.exponent, PROFILE_FLOOR_M)
        v2 = (vn - wind_here * wind.towards_cos) ** 2 + (ve - wind_here * wind.towards_sin) ** 2 + vd * vd
        out[O_T, k], out[O_N, k], out[O_E, k], out[O_H, k] = t, n, e, h
        out[O_VN, k], out[O_VE, k], out[O_VD, k], out[O_CDS, k] = vn, ve, vd, cds
        rho = _density(h, air.pad_msl_m, air.ground_temperature_k, air.ground_pressure_pa, air.lapse_k_per_m)
        out[O_LOAD, k] = 0.5 * rho * v2 * cds
        if h <= 0.0 or k == max_steps:
            break
        c = cds + body.cds_body_m2
        a1 = _accel(h, vn, ve, vd, c, body, air, wind)
        h2 = h - 0.5 * dt * vd
        a2 = _accel(h2, vn + 0.5 * dt * a1[0], ve + 0.5 * dt * a1[1], vd + 0.5 * dt * a1[2], c, body, air, wind)
        h3 = h - 0.5 * dt * (vd + 0.5 * dt * a1[2])
        a3 = _accel(h3, vn + 0.5 * dt * a2[0], ve + 0.5 * dt * a2[1], vd + 0.5 * dt * a2[2], c, body, air, wind)
        h4 = h - dt * (vd + 0.5 * dt * a2[2])
        a4 = _accel(h4, vn + dt * a3[0], ve + dt * a3[1], vd + dt * a3[2], c, body, air, wind)
        n += dt * (vn + dt / 6.0 * (a1[0] + a2[0] + a3[0]))
        e += dt * (ve + dt / 6.0 * (a1[1] + a2[1] + a3[1]))
        h -= dt * (vd + dt / 6.0 * (a1[2] + a2[2] + a3[2]))
        vn += dt / 6.0 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
        ve += dt / 6.0 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
        vd += dt / 6.0 * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2])
        t += dt
        k += 1
    return out[:, : k + 1], main_fired
