"""The RK4 apogee predictor's integration (airbrake.predictor.apogee_rk4), compiled with numba.

The arithmetic of airbrake.predictor.apogee_rk4 and airbrake.model (AirModel, interp), in the same
order, so the compiled and the Python forms give the same apogee to the last bit; the equations
and their sources are documented there. Called once per RK4 refresh of the controller: 64 steps of
four drag evaluations, which in Python cost more than the rest of a controller decision.
"""

from __future__ import annotations

import math

from numba import njit

from airbrake.model import G0, GAMMA, R_AIR

EARTH_RADIUS_M = 6371000.0


@njit(cache=True)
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


@njit(cache=True)
def _accel(h, vz, vh, mach_grid, cd_grid, area_over_2m, p0, t0, lapse, g_pad):
    """(dvz/dt, dvh/dt) of the point mass: gravity g(h) and drag along the velocity."""
    g = g_pad * (EARTH_RADIUS_M / (EARTH_RADIUS_M + h)) ** 2
    speed = math.hypot(vz, vh)
    if speed <= 0.0:
        return -g, 0.0
    t = max(t0 - lapse * h, 150.0)
    rho = p0 * (t / t0) ** (G0 / (R_AIR * lapse)) / (R_AIR * t)
    speed_of_sound = math.sqrt(GAMMA * R_AIR * t)
    drag = rho * _interp(speed / speed_of_sound, mach_grid, cd_grid) * area_over_2m * speed
    return -g - drag * vz, -drag * vh


@njit(cache=True)
def apogee_rk4(h, vz, vh, steps, mach_grid, cd_grid, area_over_2m, p0, t0, lapse, g_pad):
    """Height where v_z reaches 0, from (h, v_z, v_h); see airbrake.predictor.apogee_rk4."""
    if vz <= 0.0:
        return h
    g = g_pad * (EARTH_RADIUS_M / (EARTH_RADIUS_M + h)) ** 2
    dt = vz / g / steps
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
