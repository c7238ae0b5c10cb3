"""The sensor bank's compiled kernels (sim.sensors.bank holds the bank, its memory's layout and the
parameters' record): emit (every bank sensor's samples due by a time) and imu_step_samples (each
estimator step's IMU samples), with the interpolation helpers they inline."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.sensors.bank import (
    _CG,
    _FX,
    _FY,
    _FZ,
    _H_MSL,
    _LAT,
    _LON,
    _MACH,
    _P,
    _PITCH,
    _PRESSURE,
    _Q,
    _QBAR,
    _R,
    _T,
    _TEMPERATURE,
    _V_DOWN,
    _V_EAST,
    _V_NORTH,
    ACCEL,
    GPS,
    GYRO,
    M_COLOURED,
    M_ERROR,
    M_EXISTS,
    M_EXTRA,
    M_OUT,
    M_TIMES,
    MAX_CHANNELS,
)
from sim.sensors.fault_plan_kernels import fault_sample
from sim.sensors.models import G0, M_PER_DEG_LAT, R_AIR


@njit(cache=True, inline="always")
def _bracket(x, xp, j):
    """numpy.interp's bracket for x in increasing xp, searched from j (a sorted caller's last):
    (j, case) with case -1 below xp[0], 1 above xp[-1], 2 exactly on xp[j] (or at its end), 0
    inside [xp[j], xp[j + 1])."""
    m = len(xp)
    if x < xp[0]:
        return 0, -1
    if x > xp[m - 1]:
        return m - 1, 1
    if j >= m or xp[j] > x:
        j = 0
    while j + 1 < m and xp[j + 1] <= x:
        j += 1
    if j == m - 1 or xp[j] == x:
        return j, 2
    return j, 0


@njit(cache=True, inline="always")
def _at(x, xp, fp0, fp1, xj, xj1, case):
    """numpy.interp's value from the bracket: fp0 = fp[j], fp1 = fp[j + 1] (sim.sensors.kernels.interp)."""
    if case == -1 or case == 1 or case == 2:
        return fp0
    slope = (fp1 - fp0) / (xj1 - xj)
    f = slope * (x - xj) + fp0
    if math.isnan(f):
        f = slope * (x - xj1) + fp1
        if math.isnan(f) and fp0 == fp1:
            f = fp0
    return f


@njit(cache=True, inline="always")
def _lerp(x, t, y, j, case):
    """interp(x, t, y) at a bracket of t."""
    m = len(t)
    if case == -1:
        return y[0]
    if case == 1:
        return y[m - 1]
    return _at(x, t, y[j], y[j + 1] if j + 1 < m else y[j], t[j], t[j + 1] if j + 1 < m else t[j], case)


@njit(cache=True, inline="always")
def _rate(y, t, k):
    """kernels._backward_difference(y, t)[k]: (y[k] - y[k-1]) / (t[k] - t[k-1]), row 0 as row 1."""
    if len(y) < 2:
        return 0.0
    if k == 0:
        k = 1
    return (y[k] - y[k - 1]) / (t[k] - t[k - 1])


@njit(cache=True, inline="always")
def _lerp_rate(x, t, y, j, case):
    """interp(x, t, _backward_difference(y, t)) at a bracket of t."""
    m = len(t)
    if case == -1:
        return _rate(y, t, 0)
    if case == 1:
        return _rate(y, t, m - 1)
    if case == 2:
        return _rate(y, t, j)
    return _at(x, t, _rate(y, t, j), _rate(y, t, j + 1), t[j], t[j + 1], case)


@njit(cache=True, inline="always")
def _scan_limit(t, fx, fy, fz, r, upto, limit, fix):
    """The window's rows from r on with time up to `upto`, not scanned before (time after fix[1]):
    fix[0] becomes the last time the specific force |f| = sqrt(fx^2 + fy^2 + fz^2) was over
    `limit` (kernels.over_limit_times' rule). Returns the next row."""
    while r < len(t) and t[r] <= upto:
        if t[r] > fix[1]:
            if math.sqrt(fx[r] * fx[r] + fy[r] * fy[r] + fz[r] * fz[r]) > limit:
                fix[0] = t[r]
            fix[1] = t[r]
        r += 1
    return r


@njit(cache=True)
def emit(columns, t_until, burnout_s, bank):
    """Every sensor's samples with time in (its previous t_until, t_until] into the bank's out rows
    (BankArrays; sensor s's samples sit at params[s].offset on in the memory's times, error,
    coloured, out, extra and exists rows; coloured row MAX_CHANNELS phase + channel is the phase's
    coloured noise); next_index is advanced in place. Returns each sensor's first new sample index
    (in bank.work.starts, which the next emit with this work memory overwrites).

    Sample by sample, with no arrays made: the arithmetic of sim.sensors.kernels (accelerometer,
    gyroscope, barometer, add_planned_error) and of sim.sensors.models.Gps (the interpolated
    position and velocity, its planned height error and horizontal noise, no fix while an
    over-limit acceleration is less than reacquire_s old) on one truth time at a time, which the
    stream path (SensorStream.emit) runs on arrays; tests hold the two to the same bits."""
    params, ports, next_index = bank.params, bank.ports, bank.next_index
    times, error = bank.memory[M_TIMES], bank.memory[M_ERROR : M_ERROR + MAX_CHANNELS]
    coloured = bank.memory[M_COLOURED : M_COLOURED + 3 * MAX_CHANNELS]
    out, extra = bank.memory[M_OUT : M_OUT + MAX_CHANNELS], bank.memory[M_EXTRA : M_EXTRA + 3]
    exists = bank.memory[M_EXISTS]
    faults, spikes, held, fix = bank.faults, bank.spikes, bank.held, bank.fix
    g0, r_air = G0, R_AIR
    n_sensors = params.shape[0]
    work = bank.work
    starts = work.starts
    # each column's view made once (a view costs numba a reference count, about 20 ns)
    t, fx, fy, fz = columns[_T], columns[_FX], columns[_FY], columns[_FZ]
    rate_p, rate_q, rate_r, cg = columns[_P], columns[_Q], columns[_R], columns[_CG]
    pressure_col, temperature_col, pitch_col = columns[_PRESSURE], columns[_TEMPERATURE], columns[_PITCH]
    mach_col, qbar_col = columns[_MACH], columns[_QBAR]
    lat_col, lon_col, h_col = columns[_LAT], columns[_LON], columns[_H_MSL]
    vn_col, ve_col, vd_col = columns[_V_NORTH], columns[_V_EAST], columns[_V_DOWN]
    t_first = t[0]
    ideal, y, beneath = work.channel[0], work.channel[1], work.channel[2]
    for s in range(n_sensors):
        p = params[s]
        off, n_s, ch = p.offset, p.samples, p.channels
        start = next_index[s]
        starts[s] = start
        stop = start
        while stop < n_s and times[off + stop] <= t_until + 1e-9:
            stop += 1
        kind = p.kind
        if stop == start and kind != GPS:
            continue
        next_index[s] = stop
        po, pn = p.port_offset, p.port_len
        port_mach, port_cp = ports[0, po : po + pn], ports[1, po : po + pn]
        plan = faults[p.fault_offset : p.fault_offset + p.fault_count]
        # the sensor's parameters read once, not at every sample (each nested field read makes an
        # array view, which the writes below keep the compiler from hoisting)
        latency, limit, reacquire = p.latency, p.limit, p.reacquire
        mount, has_coloured = p.mount, p.has_coloured
        range_min, range_max, quantised, resolution = p.range_min, p.range_max, p.quantised, p.resolution
        mount_x, mount_y, mount_z = mount[0], mount[1], mount[2]
        held_s, fix_s = held[s], fix[s]
        j = 0
        r = 0  # a GPS's next row to scan for its acceleration limit
        for k in range(start, stop):
            tt = max(times[off + k] - latency, t_first)
            j, case = _bracket(tt, t, j)
            valid = True
            if kind == GPS:
                r = _scan_limit(t, fx, fy, fz, r, tt, limit, fix_s)
                valid = not (fix_s[0] > -math.inf and tt - fix_s[0] < reacquire)
                lat = _lerp(tt, t, lat_col, j, case)
                ideal[0] = lat + extra[1, off + k] / M_PER_DEG_LAT
                ideal[1] = _lerp(tt, t, lon_col, j, case) + extra[2, off + k] / (
                    M_PER_DEG_LAT * math.cos(lat * (math.pi / 180.0))  # numpy.radians(x) is x * (pi / 180)
                )
                ideal[2] = _lerp(tt, t, h_col, j, case) + extra[0, off + k]
                ideal[3] = _lerp(tt, t, vn_col, j, case)
                ideal[4] = _lerp(tt, t, ve_col, j, case)
                ideal[5] = _lerp(tt, t, vd_col, j, case)
            elif kind == ACCEL:
                r1, r2 = mount_y, -mount_z
                rk = _lerp(tt, t, cg, j, case) - mount_x
                w0, w1, w2 = (
                    _lerp(tt, t, rate_p, j, case),
                    _lerp(tt, t, rate_q, j, case),
                    _lerp(tt, t, rate_r, j, case),
                )
                a0, a1, a2 = (
                    _lerp_rate(tt, t, rate_p, j, case),
                    _lerp_rate(tt, t, rate_q, j, case),
                    _lerp_rate(tt, t, rate_r, j, case),
                )
                t0, t1, t2 = a1 * r2 - a2 * r1, a2 * rk - a0 * r2, a0 * r1 - a1 * rk
                c0, c1, c2 = w1 * r2 - w2 * r1, w2 * rk - w0 * r2, w0 * r1 - w1 * rk
                ideal[0] = _lerp(tt, t, fx, j, case) + t0 + (w1 * c2 - w2 * c1)
                ideal[1] = _lerp(tt, t, fy, j, case) + t1 + (w2 * c0 - w0 * c2)
                ideal[2] = _lerp(tt, t, fz, j, case) + t2 + (w0 * c1 - w1 * c0)
            elif kind == GYRO:
                ideal[0] = _lerp(tt, t, rate_p, j, case)
                ideal[1] = _lerp(tt, t, rate_q, j, case)
                ideal[2] = _lerp(tt, t, rate_r, j, case)
            else:  # BARO
                temp = _lerp(tt, t, temperature_col, j, case)
                pressure = _lerp(tt, t, pressure_col, j, case)
                up = np.cos(np.radians(_lerp(tt, t, pitch_col, j, case)))
                dh = (_lerp(tt, t, cg, j, case) - mount_x) * up
                pressure = pressure * np.exp(-g0 * dh / (r_air * temp))
                if pn > 0:
                    mach = _lerp(tt, t, mach_col, j, case)
                    pj, pcase = _bracket(mach, port_mach, 0)
                    cp = _lerp(mach, port_mach, port_cp, pj, pcase)
                    pressure = pressure + cp * _lerp(tt, t, qbar_col, j, case)
                ideal[0], ideal[1] = pressure, temp
            # the planned error (kernels.add_planned_error)
            phase = 0 if tt < 0.0 else 1 if tt < burnout_s else 2
            phase_row = MAX_CHANNELS * phase
            has = has_coloured[phase] != 0.0
            for i in range(ch):
                v = ideal[i] + error[i, off + k]
                if has:
                    v = v + coloured[phase_row + i, off + k]
                if not math.isnan(v):
                    v = min(max(v, range_min[i]), range_max[i])
                if quantised[i]:
                    v = np.rint(v / resolution[i]) * resolution[i]
                y[i] = v
            # the faults (sim.sensors.fault_plan), sample by sample
            here = True
            if plan.shape[0] > 0:
                here = fault_sample(times[off + k], y, beneath, ch, plan, spikes, off + k, held_s, range_max)
            for i in range(ch):
                out[i, off + k] = y[i]
            exists[off + k] = 1.0 if here and valid else 0.0
        if kind == GPS:  # the rest of the rows, up to where the next sample's truth time can be
            upto = t_until if stop >= n_s else min(t_until, times[off + stop] - latency)
            _scan_limit(t, fx, fy, fz, r, upto, limit, fix_s)
    return starts


@njit(cache=True, inline="always")
def _step_rows(rows, n):
    """The first n rows of a work array (sim.sensors.bank.PeriodWork), or new ones if it has fewer."""
    if n <= rows.shape[0]:
        return rows[:n]
    return np.empty((n,) + rows.shape[1:], dtype=rows.dtype)[:n]


@njit(cache=True)
def imu_step_samples(step_times, starts, bank):
    """The period's samples per estimator step (each to the first step at or after its time, as
    sim.estimation.add_samples), of the bank's samples from each sensor's `starts` to its next
    index (BankArrays, with the feed's roles and channel rows and the period's work memory):
    (ok, accel, accel_t, gyro, gyro_t, baro, baro_t, present, gps, gps_t),
    accel_t, gyro_t and gps_t NaN in a step without a sample of it: samples a fault dropped (or a GPS
    without a fix) are not there.
    roles[s] is -1 for the accelerometer, -2 for the gyro, -4 for the GPS, j >= 0 for barometer
    column j, and -3 for a sensor the compiled steps cannot take (of the bank's n_baro barometer columns);
    channel_rows[s] are the rows of sensor s's samples in out in the estimator's channel order. ok
    is False unless every step has at most one sample of the accelerometer, of the gyro, of each
    barometer and of the GPS, and nothing else. The arrays are rows of bank.work (PeriodWork), which
    the next call with it overwrites."""
    times, out, exists = bank.memory[M_TIMES], bank.memory[M_OUT : M_OUT + MAX_CHANNELS], bank.memory[M_EXISTS]
    offsets, stops, roles, channel_rows, work = bank.offsets, bank.next_index, bank.roles, bank.channel_rows, bank.work
    n = len(step_times)
    accel, accel_t = _step_rows(work.accel, n), _step_rows(work.accel_t, n)
    gyro, gyro_t = _step_rows(work.gyro, n), _step_rows(work.gyro_t, n)
    baro, baro_t = _step_rows(work.baro, n), _step_rows(work.baro_t, n)
    present = _step_rows(work.present, n)
    gps, gps_t = _step_rows(work.gps, n), _step_rows(work.gps_t, n)
    accel[:], accel_t[:], gyro[:], gyro_t[:] = 0.0, np.nan, 0.0, np.nan
    baro[:], baro_t[:], present[:], gps[:], gps_t[:] = 0.0, 0.0, False, 0.0, np.nan
    ok = True
    for s in range(len(roles)):
        role = roles[s]
        i = 0
        off = offsets[s]
        for k in range(starts[s], stops[s]):
            if exists[off + k] == 0.0:
                continue  # dropped (a fault)
            t = times[off + k]
            while i < n and step_times[i] < t - 1e-9:
                i += 1
            if i >= n or role == -3:
                ok = False
                break
            rows = channel_rows[s]
            if role >= 0:  # a barometer column
                if present[i, role]:
                    ok = False  # two samples of one sensor in a step
                    break
                present[i, role] = True
                baro_t[i, role] = t
                baro[i, role, 0] = out[rows[0], off + k]
                baro[i, role, 1] = out[rows[1], off + k]
                continue
            values, values_t, width = (
                (accel, accel_t, 3) if role == -1 else (gyro, gyro_t, 3) if role == -2 else (gps, gps_t, 6)
            )
            if not math.isnan(values_t[i]):
                ok = False  # two samples of one sensor in a step
                break
            values_t[i] = t
            for c in range(width):
                values[i, c] = out[rows[c], off + k]
        if not ok:
            break
    return ok, accel, accel_t, gyro, gyro_t, baro, baro_t, present, gps, gps_t
