"""The truth flight's compiled kernels (sim.truth): the raw rows' conversion to the sensors'
columns, the scan of new rows for the events, the attitude quaternion and the brake command queue.

Python callers reach them through sim.precompiled (ahead-of-time code where the arguments are of
its compiled types, so a truth flight loads no numba); compiled callers (sim.compiled_periods)
import them from here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.truth import _H_SL, _SIM_TIME, _THRUST, _V_DOWN, BURNOUT_THRUST_N


@njit(cache=True)
def sensor_columns_into(raw, first, stop, out, columns, ignition_sim_time_s, m_per_ft, kg_per_slug, n_per_lbf):
    """The columns every sensor reads, from raw JSBSim rows first..stop-1 into out[:, first:stop],
    in one pass (numpy took a call per column; the closed loop converts each row once, as it is
    flown: TruthFlight.sensor_columns). `columns` are
    the raw indices of sim time, fbx, fby, fbz, mass, p, q, r, cg x, thrust, pressure,
    temperature, Mach, qbar, theta, latitude, longitude, height above sea level and the NED
    velocity; the rows out, in _FAST_COLUMNS order, are the columns of a TruthRecord (the
    _Conversion groups take them from here): f / m * m_per_ft, m * kg_per_slug,
    90 - degrees(theta), degrees(latitude), ..."""
    cg_scale = m_per_ft / 12.0
    degrees = 180.0 / math.pi  # numpy.degrees(x) is x * (180 / pi)
    for k in range(first, stop):
        row = raw[k]
        mass_slug = row[columns[4]]
        out[0, k] = row[columns[0]] - ignition_sim_time_s
        out[1, k] = row[columns[1]] / mass_slug * m_per_ft
        out[2, k] = row[columns[2]] / mass_slug * m_per_ft
        out[3, k] = row[columns[3]] / mass_slug * m_per_ft
        out[4, k] = row[columns[5]]
        out[5, k] = row[columns[6]]
        out[6, k] = row[columns[7]]
        out[7, k] = mass_slug * kg_per_slug
        out[8, k] = row[columns[8]] * cg_scale
        out[9, k] = row[columns[9]] * n_per_lbf
        out[10, k] = row[columns[10]]
        out[11, k] = row[columns[11]]
        out[12, k] = row[columns[12]]
        out[13, k] = row[columns[13]]
        out[14, k] = 90.0 - row[columns[14]] * (180.0 / math.pi)
        out[15, k] = row[columns[15]] * degrees
        out[16, k] = row[columns[16]] * degrees
        out[17, k] = row[columns[17]]
        out[18, k] = row[columns[18]] * m_per_ft
        out[19, k] = row[columns[19]] * m_per_ft
        out[20, k] = row[columns[20]] * m_per_ft
    return out


@njit(cache=True)
def scan_events(raw, first, stop, ignition_sim_time_s, n_per_lbf, thrust_seen, burnt_out, apogee_s, end_after_apogee_s):
    """TruthFlight.step's per-step checks over rows first..stop-1 of raw, in one pass: a NaN height
    stops the scan; thrust at or above BURNOUT_THRUST_N is seen, and the first row below it after
    that is burnout; the first row after burnout with v_down >= 0 is apogee; the flight ends at
    the first row with t >= apogee + end_after_apogee_s. Returns (rows kept, NaN row or -1,
    thrust_seen, burnt_out, burnout time or NaN, apogee time or NaN)."""
    burnout_s = math.nan
    for k in range(first, stop):
        row = raw[k]
        t = row[_SIM_TIME] - ignition_sim_time_s
        if not math.isfinite(row[_H_SL]):
            return k + 1 - first, k, thrust_seen, burnt_out, burnout_s, apogee_s
        if not burnt_out:
            if row[_THRUST] * n_per_lbf >= BURNOUT_THRUST_N:
                thrust_seen = True
            elif thrust_seen:
                burnt_out = True
                burnout_s = t
        if burnt_out and math.isnan(apogee_s) and row[_V_DOWN] >= 0.0:
            apogee_s = t
        if not math.isnan(apogee_s) and t >= apogee_s + end_after_apogee_s:
            return k + 1 - first, -1, thrust_seen, burnt_out, burnout_s, apogee_s
    return stop - first, -1, thrust_seen, burnt_out, burnout_s, apogee_s


@njit(cache=True)
def euler_zyx_to_quaternion(phi, theta, psi):
    """Rows (w, x, y, z) of the attitude quaternion, body -> NED, from JSBSim's Euler angles:
    q = qz(psi) (x) qy(theta) (x) qx(phi) with q_axis(a) = (cos a/2, sin a/2 axis), multiplied out;
    the sign is chosen so that w >= 0. (scipy's Rotation.from_euler("ZYX") gives the same bits;
    tests/test_truth_physics.py holds it to that. It cost more than a third of a flight.)"""
    n = len(phi)
    out = np.empty((4, n))
    for k in range(n):
        cr, sr = math.cos(0.5 * phi[k]), math.sin(0.5 * phi[k])
        cp, sp = math.cos(0.5 * theta[k]), math.sin(0.5 * theta[k])
        cy, sy = math.cos(0.5 * psi[k]), math.sin(0.5 * psi[k])
        w = cy * cp * cr + sy * sp * sr
        x = cy * cp * sr - sy * sp * cr
        y = cy * sp * cr + sy * cp * sr
        z = sy * cp * cr - cy * sp * sr
        if w < 0.0:
            w, x, y, z = -w, -x, -y, -z
        out[0, k], out[1, k], out[2, k], out[3, k] = w, x, y, z
    return out


@njit(cache=True)
def pop_due_commands(ring, head_count, time_s, half_step, command):
    """The brake command in force for the step that starts at time_s: every queued (time,
    command) due by time_s + half_step (a command acts from the first step that starts at or
    after its time, within half a step) is taken off the ring, and the last one taken is in force
    (`command`, the one before, if none is due). head_count = [head, count], changed in place.
    The one rule for TruthFlight's stepping and the compiled stretches (sim.compiled_periods)."""
    cap = ring.shape[1]
    head, count = head_count[0], head_count[1]
    while count > 0 and ring[0, head] <= time_s + half_step:
        command = ring[1, head]
        head = (head + 1) % cap
        count -= 1
    head_count[0], head_count[1] = head, count
    return command
