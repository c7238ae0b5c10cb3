"""The closed loop's plain sensors, emitted together: one compiled call per controller period.

A *plain* sensor is an accelerometer, gyroscope or barometer with no faults planned for the
flight: what it emits depends only on the truth rows and on the error its SensorStream drew up
front. SensorStream.emit does that one sensor at a time in some twenty numpy and numba calls; at
five sensors and 100 periods a second, the calls, not the arithmetic, were a fifth of the closed
loop's cost. `SensorBank.emit` runs the same kernels (sim.sensors.kernels, in the same order on
the same inputs) for all of them in one compiled function, so every sample is the same to the
last bit as the stream's (tests/test_sensor_bank.py holds both to that):

    t_k in (previous t_until, t_until]          the sample times the stream planned
    truth time  t_k - latency (not before the window's first row)
    y = add_planned_error(ideal(truth rows at the truth time), the stream's plan)

The samples go into one preallocated (channels x samples) array per sensor, which is also the
flight's sample record (`samples()`). The GPS and faulted sensors stay SensorStreams: they need
the flight's history (the acceleration limit, what a stuck sensor holds), not just its rows.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sim.sensors import kernels
from sim.sensors.models import G0, R_AIR, Accelerometer, Barometer, Gyroscope
from sim.sensors.stream import SensorStream
from sim.truth import SENSOR_COLUMNS

ACCEL, GYRO, BARO = 0, 1, 2
_KIND = {Accelerometer: ACCEL, Gyroscope: GYRO, Barometer: BARO}
# the rows of TruthFlight.sensor_columns the kernels read
(_T, _FX, _FY, _FZ, _P, _Q, _R, _CG, _PRESSURE, _TEMPERATURE, _MACH, _QBAR, _PITCH) = (SENSOR_COLUMNS.index(name) for name in (
    "time_s", "specific_force_x_mps2", "specific_force_y_mps2", "specific_force_z_mps2", "p_rad_s", "q_rad_s",
    "r_rad_s", "cg_x_m", "pressure_pa", "temperature_k", "mach", "dynamic_pressure_pa", "pitch_from_vertical_deg"))
_NO_PORT = np.empty(0)


def is_plain(stream: SensorStream) -> bool:
    """A sensor the bank can emit: an IMU or a barometer with no faults planned."""
    return type(stream.sensor) in _KIND and not stream.faults


@njit(cache=True)
def _emit(columns, t_until, burnout_s, kinds, latency, mount, port_mach, port_cp, times, error_rows,
          coloured_pad, coloured_boost, coloured_coast, range_min, range_max, quantised, resolution,
          next_index, out, g0, r_air):
    """Every sensor's samples with time in (its previous t_until, t_until] into out[s][:, k];
    next_index is advanced in place. Returns each sensor's first new sample index."""
    n_sensors = len(kinds)
    starts = np.empty(n_sensors, dtype=np.int64)
    t = columns[_T]
    t_first = t[0]
    for s in range(n_sensors):
        ts = times[s]
        start = next_index[s]
        starts[s] = start
        stop = start
        while stop < len(ts) and ts[stop] <= t_until + 1e-9:
            stop += 1
        if stop == start:
            continue
        next_index[s] = stop
        truth_times = np.empty(stop - start)
        for k in range(stop - start):
            truth_times[k] = max(ts[start + k] - latency[s], t_first)
        kind = kinds[s]
        if kind == ACCEL:
            ideal = kernels.accelerometer(truth_times, t, columns[_FX], columns[_FY], columns[_FZ], columns[_P],
                                          columns[_Q], columns[_R], columns[_CG], mount[s, 0], mount[s, 1],
                                          mount[s, 2])
        elif kind == GYRO:
            ideal = kernels.gyroscope(truth_times, t, columns[_P], columns[_Q], columns[_R])
        else:
            ideal = kernels.barometer(truth_times, t, columns[_PRESSURE], columns[_TEMPERATURE], columns[_PITCH],
                                      columns[_CG], mount[s, 0], g0, r_air, port_mach[s], port_cp[s],
                                      columns[_MACH], columns[_QBAR])
        y = kernels.add_planned_error(ideal, error_rows[s], start, truth_times, burnout_s, coloured_pad[s],
                                      coloured_boost[s], coloured_coast[s], range_min[s], range_max[s],
                                      quantised[s], resolution[s])
        o = out[s]
        for i in range(y.shape[0]):
            for k in range(y.shape[1]):
                o[i, start + k] = y[i, k]
    return starts


@njit(cache=True)
def _imu_step_samples(step_times, times, out, starts, stops, roles, channel_rows):
    """The period's samples per estimator step (each to the first step at or after its time, as
    sim.estimation.add_samples): (ok, accel, accel_t, gyro, gyro_t, baro, baro_t, present).
    roles[s] is -1 for the accelerometer, -2 for the gyro, j >= 0 for barometer column j, and
    -3 for a sensor the compiled steps cannot take; channel_rows[s] are the rows of out[s] in
    the estimator's channel order. ok is False unless every step has exactly one accelerometer
    and one gyro sample, at most one of each barometer and nothing else."""
    n = len(step_times)
    n_baro = 0
    for s in range(len(roles)):
        n_baro = max(n_baro, roles[s] + 1)
    accel, accel_t = np.empty((n, 3)), np.empty(n)
    gyro, gyro_t = np.empty((n, 3)), np.empty(n)
    baro, baro_t = np.zeros((n, n_baro, 2)), np.zeros((n, n_baro))
    present = np.zeros((n, n_baro), dtype=np.bool_)
    n_accel = np.zeros(n, dtype=np.int64)
    n_gyro = np.zeros(n, dtype=np.int64)
    ok = True
    for s in range(len(roles)):
        role = roles[s]
        i = 0
        for k in range(starts[s], stops[s]):
            t = times[s][k]
            while i < n and step_times[i] < t - 1e-9:
                i += 1
            if i >= n or role == -3:
                ok = False
                break
            o, rows = out[s], channel_rows[s]
            if role == -1:
                n_accel[i] += 1
                accel_t[i] = t
                for c in range(3):
                    accel[i, c] = o[rows[c], k]
            elif role == -2:
                n_gyro[i] += 1
                gyro_t[i] = t
                for c in range(3):
                    gyro[i, c] = o[rows[c], k]
            else:
                if present[i, role]:
                    ok = False
                    break
                present[i, role] = True
                baro_t[i, role] = t
                baro[i, role, 0] = o[rows[0], k]
                baro[i, role, 1] = o[rows[1], k]
        if not ok:
            break
    for i in range(n):
        if n_accel[i] != 1 or n_gyro[i] != 1:
            ok = False
    return ok, accel, accel_t, gyro, gyro_t, baro, baro_t, present


class SensorBank:
    """The plain sensors of a flight (is_plain), from their SensorStreams' plans."""

    def __init__(self, streams: list[SensorStream]):
        if not all(is_plain(s) for s in streams):
            raise ValueError("SensorBank takes plain sensors only (sim.sensors.bank.is_plain)")
        self.streams = list(streams)
        self.ids = [s.sensor.spec.id for s in streams]
        self.channels = [tuple(ch.name for ch in s.sensor.spec.channels) for s in streams]
        self._kinds = np.array([_KIND[type(s.sensor)] for s in streams], dtype=np.int64)
        self._latency = np.array([s.sensor.spec.latency_s for s in streams], dtype=float)
        self._mount = np.array([[float(v) for v in s.sensor.spec.position_m] for s in streams], dtype=float)
        mach, cp = [], []
        for s in streams:
            port = s.sensor.spec.options.get("static_port") if self._kinds[len(mach)] == BARO else None
            mach.append(np.asarray(port["mach"], dtype=float) if port is not None else _NO_PORT)
            cp.append(np.asarray(port["cp"], dtype=float) if port is not None else _NO_PORT)
        self._port = (tuple(mach), tuple(cp))
        self._plans = (tuple(s.times for s in streams), tuple(s._error_rows for s in streams),
                       *(tuple(s._coloured_by_phase[p] for s in streams) for p in range(3)),
                       tuple(s._range_min for s in streams), tuple(s._range_max for s in streams),
                       tuple(s._quantised for s in streams), tuple(s._resolution for s in streams))
        self.next_index = np.zeros(len(streams), dtype=np.int64)
        self.out = tuple(np.empty((len(ch), len(s.times))) for ch, s in zip(self.channels, streams))

    def emit(self, columns: np.ndarray, t_until_s: float, burnout_s: float) -> np.ndarray:
        """The samples up to t_until_s from the truth columns of a window (sim.truth's sensor
        columns: rows time_s, specific force, rates, ...). Returns each sensor's first new sample;
        its samples are now out[s][:, start:next_index[s]]."""
        return _emit(columns, t_until_s, burnout_s, self._kinds, self._latency, self._mount, *self._port,
                     *self._plans, self.next_index, self.out, G0, R_AIR)

    def imu_step_samples(self, step_times: np.ndarray, starts: np.ndarray, roles: np.ndarray,
                         channel_rows: np.ndarray) -> tuple:
        """The samples emitted from `starts` on, per estimator step (see _imu_step_samples)."""
        return _imu_step_samples(step_times, self._plans[0], self.out, starts, self.next_index, roles, channel_rows)

    def window(self, s: int, start: int) -> dict[str, np.ndarray]:
        """Sensor s's samples from index `start` to the last emitted, as SensorStream.emit gives them."""
        stop = int(self.next_index[s])
        out = {"time_s": self.streams[s].times[start:stop]}
        for i, name in enumerate(self.channels[s]):
            out[name] = self.out[s][i, start:stop]
        return out

    def samples(self) -> dict[str, dict[str, np.ndarray]]:
        """Every sensor's samples so far: the flight's sample record."""
        return {sid: self.window(s, 0) for s, sid in enumerate(self.ids)}
