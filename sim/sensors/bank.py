"""The closed loop's IMUs, barometers and GPS, emitted together: one compiled call per controller period.

What an accelerometer, gyroscope, barometer or GPS emits depends only on the truth rows (the GPS: on
every row since its last sample, for its acceleration limit), on the error its SensorStream drew up
front and on its faults, planned up front as data (sim.sensors.fault_plan). SensorStream.emit does
that one sensor at a time in some twenty numpy and numba calls; at five sensors and 100 periods a
second, the calls, not the arithmetic, were a fifth of the closed loop's cost. `emit`
(sim/sensors/bank_kernels.py, with the interpolation it inlines) runs the same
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

from typing import NamedTuple

import numpy as np

from sim.sensors.fault_plan import FAULT_PLAN
from sim.sensors.models import CHANNEL_ORDER, G0, Accelerometer, Barometer, Gps, Gyroscope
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


class PeriodWork(NamedTuple):
    """The memory a period's compiled sensor side works in (bank_kernels.emit, imu_step_samples),
    made once for many periods: a period then makes no array (each cost numba an allocation and
    its reference counts, about 16 a period). `steps` rows hold up to that many estimator steps
    (a period with more gets arrays of its own)."""

    starts: np.ndarray  # int64, per sensor: its first new sample of the period
    channel: np.ndarray  # (3, MAX_CHANNELS): a sample's ideal reading, its value, a fault's value beneath
    accel: np.ndarray  # (steps, 3)
    accel_t: np.ndarray  # (steps,)
    gyro: np.ndarray  # (steps, 3)
    gyro_t: np.ndarray  # (steps,)
    baro: np.ndarray  # (steps, n_baro, 2)
    baro_t: np.ndarray  # (steps, n_baro)
    present: np.ndarray  # (steps, n_baro), bool
    gps: np.ndarray  # (steps, 6)
    gps_t: np.ndarray  # (steps,)


def period_work(n_sensors: int, steps: int, n_baro: int) -> PeriodWork:
    """Work memory for periods of up to `steps` estimator steps (its contents are set where used)."""
    return PeriodWork(
        np.empty(n_sensors, dtype=np.int64),
        np.empty((3, MAX_CHANNELS)),
        np.empty((steps, 3)),
        np.empty(steps),
        np.empty((steps, 3)),
        np.empty(steps),
        np.empty((steps, n_baro, 2)),
        np.empty((steps, n_baro)),
        np.empty((steps, n_baro), dtype=np.bool_),
        np.empty((steps, 6)),
        np.empty(steps),
    )


class BankArrays(NamedTuple):
    """What the compiled sensor side reads and writes of a SensorBank, with the feed's roles of its
    sensors for the estimator's steps (sim.sensor_feed), and the memory a period works in."""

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
    work: PeriodWork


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


def new_memory(rows: int, columns: int) -> np.ndarray:
    """The bank's memory, not zeroed (20 MB for a flight's six sensors): every cell a kernel or a
    window reads is written first. A sensor's times, error and extra rows and each of its phases'
    coloured rows are filled below for its channels (a phase without a model is flagged and not
    read); its out and exists cells are written by emit before next_index passes them."""
    return np.empty((rows, columns))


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
        self.memory = new_memory(N_MEMORY_ROWS, total)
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
