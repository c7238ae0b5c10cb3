"""Compiled (numba) inner loops of the sensor chain: the ideal readings of the IMU and the
barometers from truth columns, and the planned error added to them.

The closed loop emits every sensor once per 10 ms controller period. Done with numpy, each emission
is some thirty calls on arrays of one to ten samples, and the call overhead, not the arithmetic,
was most of the co-simulation's cost (scripts/bench_closed_loop.py). Each function here does the
same arithmetic, in the same order, as the numpy expressions it replaced, so the samples are the
same to the last bit:

- `interp` is numpy.interp (numpy/_core/src/multiarray/compiled_base.c, arr_interp): the bracket
  j with xp[j] <= x < xp[j+1], slope (fp[j+1] - fp[j]) / (xp[j+1] - xp[j]),
  f = slope (x - xp[j]) + fp[j], and fp[j] exactly where x == xp[j]; clamped at both ends.
- `accelerometer` is the specific force at the CG plus the lever-arm terms a x r + w x (w x r).
- `barometer` is the hydrostatic mounting offset and the static-port error.
- `add_planned_error` is y = ideal + error + coloured(phase), clipped to the range, quantised.

The sensor models (sim.sensors.models) hold the physics and its documentation; this module is
only their arithmetic. NUMBA_DISABLE_JIT=1 runs it as plain Python, for debugging.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

PAD, BOOST, COAST = 0, 1, 2


@njit(cache=True)
def interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """numpy.interp(x, xp, fp) for increasing xp, bit for bit."""
    n, m = len(x), len(xp)
    out = np.empty(n)
    j = 0
    for i in range(n):
        v = x[i]
        if math.isnan(v):
            out[i] = v
            continue
        if v < xp[0]:
            out[i] = fp[0]
            continue
        if v > xp[m - 1]:
            out[i] = fp[m - 1]
            continue
        if j >= m or xp[j] > v:
            j = 0
        while j + 1 < m and xp[j + 1] <= v:
            j += 1
        if j == m - 1 or xp[j] == v:
            out[i] = fp[j]
            continue
        slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
        f = slope * (v - xp[j]) + fp[j]
        if math.isnan(f):
            f = slope * (v - xp[j + 1]) + fp[j + 1]
            if math.isnan(f) and fp[j] == fp[j + 1]:
                f = fp[j]
        out[i] = f
    return out


@njit(cache=True)
def _backward_difference(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """dy/dt by backward differences (the first sample takes the second's)."""
    d = np.zeros(len(y))
    if len(y) > 1:
        for k in range(1, len(y)):
            d[k] = (y[k] - y[k - 1]) / (t[k] - t[k - 1])
        d[0] = d[1]
    return d


@njit(cache=True)
def accelerometer(times, t, force, rates, cg_x, mount) -> np.ndarray:
    """Rows (x, y, z) of specific force at the mounting point, body axes, at `times`, from the truth's
    columns at t of force (f_x, f_y, f_z at the CG), rates (p, q, r) and cg_x, the mount (x, y, z):
    f = f_cg + alpha x r + w x (w x r), with r = (cg_x - mount_x, mount_y, -mount_z) and alpha the
    rates' backward difference (causal: a window gives what the whole record gives)."""
    fx, fy, fz = force
    p, q, r = rates
    mount_x, mount_y, mount_z = mount
    n = len(times)
    f0, f1, f2 = interp(times, t, fx), interp(times, t, fy), interp(times, t, fz)
    w0, w1, w2 = interp(times, t, p), interp(times, t, q), interp(times, t, r)
    a0 = interp(times, t, _backward_difference(p, t))
    a1 = interp(times, t, _backward_difference(q, t))
    a2 = interp(times, t, _backward_difference(r, t))
    r0 = interp(times, t, cg_x)
    out = np.empty((3, n))
    r1, r2 = mount_y, -mount_z
    for k in range(n):
        rk = r0[k] - mount_x
        # tangential a x r and centripetal w x (w x r), component by component
        t0 = a1[k] * r2 - a2[k] * r1
        t1 = a2[k] * rk - a0[k] * r2
        t2 = a0[k] * r1 - a1[k] * rk
        c0 = w1[k] * r2 - w2[k] * r1
        c1 = w2[k] * rk - w0[k] * r2
        c2 = w0[k] * r1 - w1[k] * rk
        out[0, k] = f0[k] + t0 + (w1[k] * c2 - w2[k] * c1)
        out[1, k] = f1[k] + t1 + (w2[k] * c0 - w0[k] * c2)
        out[2, k] = f2[k] + t2 + (w0[k] * c1 - w1[k] * c0)
    return out


@njit(cache=True)
def gyroscope(times, t, p, q, r) -> np.ndarray:
    """Rows (x, y, z) of body rates at `times` (a rigid body turns at one rate everywhere)."""
    out = np.empty((3, len(times)))
    out[0], out[1], out[2] = interp(times, t, p), interp(times, t, q), interp(times, t, r)
    return out


@njit(cache=True)
def barometer(times, t, air, attitude, mount_x, gas, port) -> np.ndarray:
    """Rows (pressure, temperature) at the sensor: p_cg exp(-g0 dh / (R T)) with dh the mounting
    offset's height above the CG, plus cp(Mach) q when a static-port table is given (len > 0).
    From the truth's columns at t: air (pressure, temperature, Mach, qbar), attitude (pitch from
    vertical in degrees, cg_x); gas (g0, R); port (Mach grid, cp)."""
    pressure, temperature, mach, qbar = air
    pitch_from_vertical_deg, cg_x = attitude
    g0, r_air = gas
    port_mach, port_cp = port
    temp = interp(times, t, temperature)
    p = interp(times, t, pressure)
    up = np.cos(np.radians(interp(times, t, pitch_from_vertical_deg)))
    dh = (interp(times, t, cg_x) - mount_x) * up
    p = p * np.exp(-g0 * dh / (r_air * temp))
    if len(port_mach) > 0:
        p = p + interp(interp(times, t, mach), port_mach, port_cp) * interp(times, t, qbar)
    out = np.empty((2, len(times)))
    out[0], out[1] = p, temp
    return out


@njit(cache=True)
def add_planned_error(ideal, error_rows, start, truth_times, burnout_s, coloured_by_phase, limits) -> np.ndarray:
    """y = ideal + error[:, start + k] + coloured noise of the sample's flight phase
    (coloured_by_phase: pad before ignition, t < 0; boost until burnout; then coast; a coloured
    array with no rows: no model for that phase), clipped to [range_min, range_max] per channel
    and rounded to `resolution` on the channels flagged in `quantised` (limits: range_min,
    range_max, quantised, resolution)."""
    coloured_pad, coloured_boost, coloured_coast = coloured_by_phase
    range_min, range_max, quantised, resolution = limits
    channels, n = ideal.shape
    y = np.empty((channels, n))
    for k in range(n):
        tt = truth_times[k]
        phase = PAD if tt < 0.0 else BOOST if tt < burnout_s else COAST
        coloured = coloured_pad if phase == PAD else coloured_boost if phase == BOOST else coloured_coast
        for i in range(channels):
            v = ideal[i, k] + error_rows[i, start + k]
            if coloured.shape[0] > 0:
                v = v + coloured[i, start + k]
            if not math.isnan(v):  # np.clip keeps NaN
                v = min(max(v, range_min[i]), range_max[i])
            if quantised[i]:
                v = np.rint(v / resolution[i]) * resolution[i]
            y[i, k] = v
    return y


@njit(cache=True)
def over_limit_times(t, fx, fy, fz, after_s, limit):
    """Times after `after_s` where |f| = sqrt(fx^2 + fy^2 + fz^2) exceeds `limit` (the GPS's
    acceleration limit, sim.sensors.models.Gps)."""
    out = np.empty(len(t))
    n = 0
    for k in range(len(t)):
        if t[k] > after_s and math.sqrt(fx[k] * fx[k] + fy[k] * fy[k] + fz[k] * fz[k]) > limit:
            out[n] = t[k]
            n += 1
    return out[:n]


@njit(cache=True)
def first_order_lag(x: np.ndarray, alpha: float) -> np.ndarray:
    """y_k = y_{k-1} + alpha (x_k - y_{k-1}), y_0 = x_0: a first-order lag of time constant tau at step
    dt with alpha = 1 - exp(-dt / tau) (exact for an input held constant over each step)."""
    y = np.empty_like(x)
    acc = x[0]
    for k in range(len(x)):
        acc += alpha * (x[k] - acc)
        y[k] = acc
    return y
