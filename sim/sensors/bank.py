"""The closed loop's IMUs, barometers and GPS, emitted together: one compiled call per controller period.

What an accelerometer, gyroscope, barometer or GPS emits depends only on the truth rows (the GPS: on
every row since its last sample, for its acceleration limit), on the error its SensorStream drew up
front and on its faults, planned up front as data (sim.sensors.fault_plan). SensorStream.emit does
that one sensor at a time in some twenty numpy and numba calls; at five sensors and 100 periods a
second, the calls, not the arithmetic, were a fifth of the closed loop's cost. `emit` runs the same
arithmetic (sim.sensors.kernels, in the same order on the same inputs, and the same fault rule,
fault_plan.fault_sample) for all of them in one compiled function, so every sample is the same to
the last bit as the stream's
(tests/test_closed_loop.py::test_the_loop_in_open_mode_gives_the_post_hoc_samples holds both to
that, with and without faults):

    t_k in (previous t_until, t_until]          the sample times the stream planned
    truth time  t_k - latency (not before the window's first row)
    y = add_planned_error(ideal(truth rows at the truth time), the stream's plan)
    the faults active at t_k (fault_plan.fault_sample); a dropped sample is marked as not existing

The samples go into one preallocated (channels x samples) array shared by all of them, which is
also the flight's sample record (`samples()`). A magnetometer stays a SensorStream (sim.sensor_feed
emits it from Python).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from sim.sensors.fault_plan import FAULT_PLAN, fault_sample
from sim.sensors.models import CHANNEL_ORDER, G0, M_PER_DEG_LAT, R_AIR, Accelerometer, Barometer, Gps, Gyroscope
from sim.sensors.stream import SensorStream
from sim.truth import SENSOR_COLUMNS

ACCEL, GYRO, BARO, GPS = 0, 1, 2, 3
_KIND = {Accelerometer: ACCEL, Gyroscope: GYRO, Barometer: BARO, Gps: GPS}
MAX_CHANNELS = 6  # the GPS's
# the rows of sim.truth.SENSOR_COLUMNS the kernels read
(_T, _FX, _FY, _FZ, _P, _Q, _R, _CG, _PRESSURE, _TEMPERATURE, _MACH, _QBAR, _PITCH) = (
    SENSOR_COLUMNS.index(name)
    for name in (
        "time_s",
        "specific_force_x_mps2",
        "specific_force_y_mps2",
        "specific_force_z_mps2",
        "p_rad_s",
        "q_rad_s",
        "r_rad_s",
        "cg_x_m",
        "pressure_pa",
        "temperature_k",
        "mach",
        "dynamic_pressure_pa",
        "pitch_from_vertical_deg",
    )
)
_LAT, _LON, _H_MSL, _V_NORTH, _V_EAST, _V_DOWN = (
    SENSOR_COLUMNS.index(name)
    for name in ("latitude_deg", "longitude_deg", "altitude_msl_m", "v_north_mps", "v_east_mps", "v_down_mps")
)


def bank_takes(stream: SensorStream) -> bool:
    """A sensor the bank can emit: an IMU, a barometer or a GPS (with its faults planned, or none),
    of at most MAX_CHANNELS channels (a GPS's in the estimator's order, CHANNEL_ORDER)."""
    spec = stream.sensor.spec
    if type(stream.sensor) not in _KIND or len(spec.channels) > MAX_CHANNELS:
        return False
    return _KIND[type(stream.sensor)] != GPS or tuple(ch.name for ch in spec.channels) == CHANNEL_ORDER["gps"]


# SensorBank.params: one record per sensor (a misspelt field is a typing error when the kernels compile)
SENSOR_PARAMS = np.dtype(
    [
        ("kind", np.int64),  # ACCEL, GYRO, BARO, GPS
        ("latency", np.float64),  # s
        ("mount", np.float64, (3,)),  # position in the body, m
        ("channels", np.int64),
        ("offset", np.int64),  # the first of its samples in the memory's rows
        ("samples", np.int64),
        ("has_coloured", np.float64, (3,)),  # per phase (pad, boost, coast): 1 if it has coloured noise
        ("range_min", np.float64, (MAX_CHANNELS,)),  # per channel
        ("range_max", np.float64, (MAX_CHANNELS,)),
        ("quantised", np.float64, (MAX_CHANNELS,)),
        ("resolution", np.float64, (MAX_CHANNELS,)),
        ("port_offset", np.int64),  # its static port's Cp(Mach) table in `ports` (barometers)
        ("port_len", np.int64),
        ("fault_offset", np.int64),  # its FAULT_PLAN records in `faults`
        ("fault_count", np.int64),
        ("limit", np.float64),  # GPS: no fix above this specific force, m/s^2 (models.Gps)
        ("reacquire", np.float64),  # GPS: nor for this long after it, s
    ],
    align=True,
)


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


class BankArrays(NamedTuple):
    """What the compiled sensor side reads and writes of a SensorBank, with the feed's roles of its
    sensors for the estimator's steps (sim.sensor_feed)."""

    params: np.ndarray
    ports: np.ndarray
    memory: np.ndarray
    next_index: np.ndarray
    offsets: np.ndarray
    roles: np.ndarray
    channel_rows: np.ndarray
    n_baro: int
    faults: np.ndarray  # FAULT_PLAN records, sensor s's at params[s].fault_offset
    spikes: np.ndarray  # the spikes faults' rows (sim.sensors.fault_plan), columns as the memory's
    held: np.ndarray  # per sensor and channel: what "stuck" holds
    fix: np.ndarray  # per sensor (a GPS's): the last time over its limit, and the rows scanned up to (s)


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
    coloured noise); next_index is advanced in place. Returns each sensor's first new sample index.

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
    starts = np.empty(n_sensors, dtype=np.int64)
    # each column's view made once (a view costs numba a reference count, about 20 ns)
    t, fx, fy, fz = columns[_T], columns[_FX], columns[_FY], columns[_FZ]
    rate_p, rate_q, rate_r, cg = columns[_P], columns[_Q], columns[_R], columns[_CG]
    pressure_col, temperature_col, pitch_col = columns[_PRESSURE], columns[_TEMPERATURE], columns[_PITCH]
    mach_col, qbar_col = columns[_MACH], columns[_QBAR]
    lat_col, lon_col, h_col = columns[_LAT], columns[_LON], columns[_H_MSL]
    vn_col, ve_col, vd_col = columns[_V_NORTH], columns[_V_EAST], columns[_V_DOWN]
    t_first = t[0]
    ideal, y, beneath = np.empty(MAX_CHANNELS), np.empty(MAX_CHANNELS), np.empty(MAX_CHANNELS)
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
        j = 0
        r = 0  # a GPS's next row to scan for its acceleration limit
        for k in range(start, stop):
            tt = max(times[off + k] - p.latency, t_first)
            j, case = _bracket(tt, t, j)
            valid = True
            if kind == GPS:
                r = _scan_limit(t, fx, fy, fz, r, tt, p.limit, fix[s])
                valid = not (fix[s, 0] > -math.inf and tt - fix[s, 0] < p.reacquire)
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
                r1, r2 = p.mount[1], -p.mount[2]
                rk = _lerp(tt, t, cg, j, case) - p.mount[0]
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
                dh = (_lerp(tt, t, cg, j, case) - p.mount[0]) * up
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
            has = p.has_coloured[phase] != 0.0
            for i in range(ch):
                v = ideal[i] + error[i, off + k]
                if has:
                    v = v + coloured[phase_row + i, off + k]
                if not math.isnan(v):
                    v = min(max(v, p.range_min[i]), p.range_max[i])
                if p.quantised[i]:
                    v = np.rint(v / p.resolution[i]) * p.resolution[i]
                y[i] = v
            # the faults (sim.sensors.fault_plan), sample by sample
            here = True
            if plan.shape[0] > 0:
                here = fault_sample(times[off + k], y, beneath, ch, plan, spikes, off + k, held[s], p.range_max)
            for i in range(ch):
                out[i, off + k] = y[i]
            exists[off + k] = 1.0 if here and valid else 0.0
        if kind == GPS:  # the rest of the rows, up to where the next sample's truth time can be
            upto = t_until if stop >= n_s else min(t_until, times[off + stop] - p.latency)
            _scan_limit(t, fx, fy, fz, r, upto, p.limit, fix[s])
    return starts


@njit(cache=True)
def imu_step_samples(step_times, times, out, exists, offsets, starts, stops, roles, channel_rows, n_baro):
    """The period's samples per estimator step (each to the first step at or after its time, as
    sim.estimation.add_samples): (ok, accel, accel_t, gyro, gyro_t, baro, baro_t, present, gps, gps_t),
    accel_t, gyro_t and gps_t NaN in a step without a sample of it: samples a fault dropped (or a GPS
    without a fix) are not there.
    roles[s] is -1 for the accelerometer, -2 for the gyro, -4 for the GPS, j >= 0 for barometer
    column j, and -3 for a sensor the compiled steps cannot take (of n_baro barometer columns);
    channel_rows[s] are the rows of sensor s's samples in out in the estimator's channel order. ok
    is False unless every step has at most one sample of the accelerometer, of the gyro, of each
    barometer and of the GPS, and nothing else."""
    n = len(step_times)
    accel, accel_t = np.zeros((n, 3)), np.full(n, np.nan)
    gyro, gyro_t = np.zeros((n, 3)), np.full(n, np.nan)
    baro, baro_t = np.zeros((n, n_baro, 2)), np.zeros((n, n_baro))
    present = np.zeros((n, n_baro), dtype=np.bool_)
    gps, gps_t = np.zeros((n, 6)), np.full(n, np.nan)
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


# the blocks of rows of SensorBank.memory, in order, and how many rows each: the sample times, the
# planned error per channel, the coloured noise per phase and channel, the samples per channel, a
# GPS's planned height error and north and east noise (models.Gps.plan_extra), and whether each
# sample exists (1) or a fault dropped it or the GPS had no fix (0)
MEMORY_BLOCKS = (
    ("times", 1),
    ("error", MAX_CHANNELS),
    ("coloured", 3 * MAX_CHANNELS),
    ("out", MAX_CHANNELS),
    ("extra", 3),
    ("exists", 1),
)
M_TIMES, M_ERROR, M_COLOURED, M_OUT, M_EXTRA, M_EXISTS, N_MEMORY_ROWS = (
    sum(rows for _, rows in MEMORY_BLOCKS[:k]) for k in range(len(MEMORY_BLOCKS) + 1)
)


class SensorBank:
    """The IMUs, barometers and GPS of a flight (bank_takes), from their SensorStreams' plans, laid
    out flat (a numba call costs about half a microsecond per array it is given): sensor s's
    samples are columns params[s].offset on of `times`, `error`, `coloured`, `out`, `extra` and
    `exists`, which are rows of one array, `memory` (M_TIMES, M_ERROR.., M_COLOURED.., M_OUT..,
    M_EXTRA.., M_EXISTS)."""

    def __init__(self, streams: list[SensorStream]):
        if not all(bank_takes(s) for s in streams):
            raise ValueError("SensorBank takes IMUs, barometers and GPS only (sim.sensors.bank.bank_takes)")
        self.streams = list(streams)
        self.ids = [s.sensor.spec.id for s in streams]
        self.channels = [tuple(ch.name for ch in s.sensor.spec.channels) for s in streams]
        sizes = [len(s.times) for s in streams]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        total = int(self.offsets[-1])
        self.memory = np.zeros((N_MEMORY_ROWS, total))
        self.times = self.memory[M_TIMES]
        self.error = self.memory[M_ERROR : M_ERROR + MAX_CHANNELS]
        self.coloured = self.memory[M_COLOURED : M_COLOURED + 3 * MAX_CHANNELS]
        self.out = self.memory[M_OUT : M_OUT + MAX_CHANNELS]
        extra = self.memory[M_EXTRA : M_EXTRA + 3]
        self.fix = np.full((len(streams), 2), -np.inf)  # a GPS's last time over its limit, rows scanned to
        self.params = np.zeros(len(streams), dtype=SENSOR_PARAMS)
        prm = self.params  # its fields are views: prm["offset"][s] is sensor s's offset
        port_mach, port_cp = [], []
        plans, spike_rows = [], []
        for s, stream in enumerate(streams):
            spec, off, n = stream.sensor.spec, int(self.offsets[s]), sizes[s]
            ch = len(self.channels[s])
            prm["kind"][s], prm["latency"][s] = _KIND[type(stream.sensor)], spec.latency_s
            prm["mount"][s] = [float(v) for v in spec.position_m]
            prm["channels"][s], prm["offset"][s], prm["samples"][s] = ch, off, n
            self.times[off : off + n] = stream.times
            self.error[:ch, off : off + n] = stream._error_rows
            for phase, rows in enumerate(stream._coloured_by_phase):
                if rows.shape[0] > 0:
                    prm["has_coloured"][s, phase] = 1.0
                    self.coloured[MAX_CHANNELS * phase : MAX_CHANNELS * phase + ch, off : off + n] = rows
            prm["range_min"][s, :ch] = stream._range_min
            prm["range_max"][s, :ch] = stream._range_max
            prm["quantised"][s, :ch] = stream._quantised
            prm["resolution"][s, :ch] = stream._resolution
            if prm["kind"][s] == GPS:
                prm["limit"][s] = spec.options.get("max_acceleration_g", 4.0) * G0
                prm["reacquire"][s] = spec.options.get("reacquire_s", 1.0)
                for row, name in enumerate(("height_m", "north_m", "east_m")):
                    extra[row, off : off + n] = stream.extra[name]
                if stream.over_limit_times:
                    self.fix[s, 0] = stream.over_limit_times[-1]
                self.fix[s, 1] = stream._rows_seen_until
            port = spec.options.get("static_port") if prm["kind"][s] == BARO else None
            if port is not None:
                prm["port_offset"][s], prm["port_len"][s] = sum(len(m) for m in port_mach), len(port["mach"])
                port_mach.append(np.asarray(port["mach"], dtype=float))
                port_cp.append(np.asarray(port["cp"], dtype=float))
            plan = stream.fault_plan.copy()
            plan["spike_row"][plan["spike_row"] >= 0] += sum(len(rows) for rows in spike_rows)
            prm["fault_offset"][s], prm["fault_count"][s] = sum(len(p) for p in plans), len(plan)
            plans.append(plan)
            rows = np.zeros((len(stream.spike_rows), total))
            rows[:, off : off + n] = stream.spike_rows
            spike_rows.append(rows)
        self.ports = np.array([np.concatenate(port_mach), np.concatenate(port_cp)]) if port_mach else np.zeros((2, 0))
        self.next_index = np.zeros(len(streams), dtype=np.int64)
        self.faults = np.concatenate(plans) if plans else np.zeros(0, dtype=FAULT_PLAN)
        self.spikes = np.concatenate(spike_rows) if spike_rows else np.zeros((0, total))
        self.held = np.full((len(streams), MAX_CHANNELS), np.nan)
        for s, stream in enumerate(streams):
            self.held[s, : len(stream.held)] = stream.held

    def window(self, s: int, start: int) -> dict[str, np.ndarray]:
        """Sensor s's samples from index `start` to the last emitted, as SensorStream.emit gives them."""
        off = int(self.offsets[s])
        a, b = off + start, off + int(self.next_index[s])
        out = {"time_s": self.times[a:b]}
        for i, name in enumerate(self.channels[s]):
            out[name] = self.out[i, a:b]
        if self.params["fault_count"][s] == 0 and self.params["kind"][s] != GPS:
            return out
        exists = self.memory[M_EXISTS, a:b] != 0.0  # without the samples a fault dropped (or with no fix)
        return {name: v[exists] for name, v in out.items()}

    def samples(self) -> dict[str, dict[str, np.ndarray]]:
        """Every sensor's samples so far: the flight's sample record."""
        return {sid: self.window(s, 0) for s, sid in enumerate(self.ids)}
