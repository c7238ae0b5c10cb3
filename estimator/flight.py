"""The flight computer's estimator loop: one `step(t_s, samples)` per 1 ms.

Per step (the thesis's loop, listing 3.2, with what a flight needs around it):

1. **Pad** (before lift-off): every sample feeds the calibration (accelerometer and gyro means,
   each barometer's ground pressure p0 and the temperature T0, the GPS pad height) in 100 ms
   blocks; the two newest blocks are dropped at lift-off so the motor's first push is not in it.
   The filter runs with zero-velocity and zero-acceleration pseudo-measurements.
2. **Lift-off** when the axial specific force exceeds `launch_accel_mps2` for 5 samples in a row
   (or, without an accelerometer, the barometric height exceeds `launch_height_m`): the state is
   reset to h = 0, v = 0, a from the accelerometer, a_off from the pad calibration, and the
   attitude is aligned with the pad's mean specific force.
3. **Time update** with the phase's Q (pad, boost, coast; optionally the Q schedule from truth
   flights, `q_schedule`), the attitude integrated from the gyros.
4. **Measurement updates**, sequential and scalar, with only the samples that arrived:
   - the accelerometer's vertical specific force minus g: along the body axis ("axial", the
     thesis), through the estimated pitch angle ("pitch"), or through the gyro-integrated
     attitude quaternion ("attitude");
   - each barometer: as height by the barometric formula (linear filters), as pressure (EKF, UKF,
     and the pressure-state model);
   - GPS height (against its pad height) and vertical speed, corrected for the receiver latency.
   Each sample is checked first: NaN or infinite, out of range, saturated (accelerometer or gyro
   at full scale), stale (not newer than the sensor's previous one) or stuck (flight values
   repeating exactly) is rejected. Then the
   innovation gate: nu^2 / s above `gate_nis` rejects the sample. A source rejected
   `drop_after` times in a row is dropped while another source of the same quantity agrees, and
   taken back after `readmit_after` agreeing samples; when no other source agrees, the filter's
   own model is what is wrong (burnout, a gust): its covariance is inflated and the sample used.
   Barometers are de-weighted above `baro_deweight_mach` (transonic pressure errors at the static
   ports; AltOS ignores them above 248 m/s), but only while the accelerometer reports: without
   it a biased barometer is better than none. scripts/study_transonic_rule.py chose the default.
5. **Phase**: boost -> coast when the axial specific force stays below 0 (drag, no thrust) for 10
   samples (or without accelerometer, the estimated acceleration below -g); apogee when the
   vertical speed estimate turns negative in coast.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from estimator import barometric, flight_layout, fmath
from estimator.config import EstimatorConfig
from estimator.cores import CORES, EkfCore, KalmanCore, Measurement
from estimator.errors import EstimatorConfigError
from estimator.flight_layout import ACC_LAST_ACCEPT, BARO_LAST_ACCEPT, GPS_LAST_ACCEPT, N_BARO, O_SCALARS
from estimator.jitable import jitable
from estimator.lazy_module import lazy
from estimator.models import MODELS
from estimator.samples import SENSOR_KINDS, Sample, SensorInfo

c_calls = lazy("estimator.c_calls")  # the C steps, for the Python reference loop (compiled code calls them itself)

G0 = barometric.G0
COMPILED_FLIGHT, COMPILED_PAD = 1, 2  # FlightEstimator.compiled_entry: which kernel
BLOCK_S = 0.1
LAUNCH_SAMPLES = 5
BURNOUT_SAMPLES = 10
CALIBRATED_KINDS = ("accelerometer", "gyroscope", "barometer")  # what the pad calibration averages
STUCK_SAMPLES = {"barometer": 10, "accelerometer": 25, "gyroscope": 25, "gps": 3}
ZUPT_STD = 0.01
STUCK_MIN_SPEED_MPS = 20.0
TAKEN_KINDS = ("accelerometer", "gyroscope", "barometer", "gps")  # the kinds `step` has rules for
ACCEL_STALE_S = 0.02  # no accelerometer sample for this long: it is gone (for now)
NO_ACCEL_Q_FACTOR = 1e3  # accel_input without its input: v becomes a random walk this much wider


@dataclass
class SourceHealth:
    info: SensorInfo
    last_time_s: float = -math.inf
    last_values: tuple = ()
    repeats: int = 0
    rejected_in_row: int = 0
    agreeing_in_row: int = 0
    dropped: bool = False
    used: int = 0
    rejected: int = 0
    invalid: int = 0
    last_accept_s: float = -math.inf
    valid_now: bool = False  # this step's sample passed the checks
    forced: bool = False  # used although rejected: no other source to trust
    last_valid_s: float = -math.inf  # time of the last sample that passed the checks


def _fold(total: dict, block: dict) -> None:
    """A block's sums into a running total, key by key ([count, values])."""
    for key, (n, values) in block.items():
        if key in total:
            total[key] = [total[key][0] + n, [a + b for a, b in zip(total[key][1], values)]]
        else:
            total[key] = [n, list(values)]


@dataclass
class _Calibration:
    """The pad's sample sums in 100 ms blocks, in fixed memory as a flight computer keeps them: the
    total of every block but the newest two (summed in block order), and those two. Its means drop
    the two newest blocks (the motor's first push) or none."""

    older: dict = field(default_factory=dict)  # key -> [count, sums]: the blocks before the newest two
    previous: dict = field(default_factory=dict)  # the second-newest block
    current: dict = field(default_factory=dict)  # the newest block
    n_blocks: int = 0
    block_start_s: float | None = None

    def add(self, t_s: float, key: str, values) -> None:
        """A sample's values into the newest block (None: none, but a block is opened when due)."""
        if self.block_start_s is None or t_s >= self.block_start_s + BLOCK_S:
            _fold(self.older, self.previous)
            self.previous, self.current = self.current, {}
            self.n_blocks += 1
            self.block_start_s = (
                t_s
                if self.block_start_s is None
                else self.block_start_s + BLOCK_S * math.floor((t_s - self.block_start_s) / BLOCK_S)
            )
        if values is None:
            return
        entry = self.current.get(key)
        values = [float(v) for v in values]
        if entry is None:
            self.current[key] = [1, values]
        else:
            entry[0] += 1
            entry[1] = [a + b for a, b in zip(entry[1], values)]

    def means(self, drop_newest: int = 2) -> dict[str, list[float]]:
        """The mean per key over every block but the newest `drop_newest` (2 or 0; with no more
        blocks than that, over the first block)."""
        totals: dict[str, list] = {}
        if drop_newest == 0:
            for block in (self.older, self.previous, self.current):
                _fold(totals, block)
        elif drop_newest == 2:
            first = self.current if self.n_blocks == 1 else self.previous
            _fold(totals, self.older if self.n_blocks > 2 else first)
        else:
            raise ValueError("the calibration drops the two newest blocks or none")
        return {k: [v / n for v in values] for k, (n, values) in totals.items()}


class _ImuPlan(NamedTuple):
    """FlightEstimator._imu_plan: the kernel's constants (the pad temperature, known only from
    lift-off, is filled in per call) and the sensors it covers."""

    constants: flight_layout.ImuConstants
    accel_id: str
    gyro_id: str
    baro_ids: tuple[str, ...]
    gps_id: str | None  # the GPS (None: none, or more than one, whose fixes Python's steps take)
    packed: np.ndarray | None = None  # flight_layout.pack_constants(constants), once


class _CompiledState:
    """The C flight steps' state (ts_flight_steps, estimator/c/ts_estimator.h), as views of one
    block of memory (flight_layout.memory_layout), and their constants."""

    entry_kind = COMPILED_FLIGHT
    constants: np.ndarray
    entry_checked = False  # made through compiled_entry (the Sample path's imu_steps also makes one)

    def __init__(self, q, scalars, accel_last, gyro_last, baro_state, gyro_bias, gps_last, memory=None):
        o_q, o_sc, o_al, o_gl, o_baro, o_bias, o_gps, size = flight_layout.memory_layout(len(baro_state))
        self.memory = np.empty(size) if memory is None else memory  # (memory: a view of the pad state's)
        m = self.memory
        self.q, self.scalars = m[o_q : o_q + 4], m[o_sc : o_sc + flight_layout.N_SCALARS]
        self.accel_last, self.gyro_last = m[o_al : o_al + 3], m[o_gl : o_gl + 3]
        self.baro_state = m[o_baro:o_bias].reshape((len(baro_state), flight_layout.N_BARO))
        self.gyro_bias, self.gps_last = m[o_bias : o_bias + 3], m[o_gps : o_gps + 6]
        self.q[:], self.scalars[:], self.accel_last[:], self.gyro_last[:] = q, scalars, accel_last, gyro_last
        self.baro_state[:], self.gyro_bias[:], self.gps_last[:] = baro_state, gyro_bias, gps_last


class FlightEstimator:
    """One estimator (a config) over one set of sensors (ids and kinds, as the flight computer
    knows its hardware). Read the estimate from `altitude_m`, `velocity_mps`, `x`, `P`."""

    compiled_imu_steps = True  # imu_steps may run the plain IMU steps compiled (False: always `step`)

    def __init__(self, config: EstimatorConfig, sensors: list[SensorInfo], gains: dict | None = None):
        self.config = config
        self.model = MODELS[config.model]()
        ids = [s.id for s in sensors]
        if len(set(ids)) != len(ids):
            raise EstimatorConfigError(f"sensor ids must be unique, got {ids}")
        for s in sensors:
            if s.kind not in SENSOR_KINDS:
                raise EstimatorConfigError(f"sensor {s.id}: kind must be one of {', '.join(SENSOR_KINDS)}")
        # the sources it has a rule for; a magnetometer's samples are not its (recorded, not checked)
        self.sensors = {s.id: SourceHealth(s) for s in sensors if s.kind in TAKEN_KINDS}
        n = self.model.n
        x0 = np.zeros(n)
        P0 = np.diag([1.0, 0.1, 1.0, 0.25, 0.01][:n])
        if config.model == "pressure":
            x0[3] = 101325.0
            P0[3, 3] = 1e6
        if config.filter == "steady_state":
            if gains is None:
                from estimator.steady_state import steady_state_gains

                gains = steady_state_gains(config, sensors)
            self.gains = gains
            self.core = CORES["steady_state"](self.model, config, x0, P0, gains=gains, sensors=sensors)
        else:
            self.core = CORES[config.filter](self.model, config, x0, P0)
        self.phase = "pad"
        self.launch_time_s: float | None = None
        self.burnout_time_s: float | None = None
        self.apogee_time_s: float | None = None
        self.time_s = -math.inf
        self._cal = _Calibration()
        self._pad: dict[str, list[float]] = {}
        self._p0: dict[str, float] = {}
        self._t0_k = 288.15
        self._gps_h0: float | None = None
        self._gyro_bias = (0.0, 0.0, 0.0)
        self._q = np.array([1.0, 0.0, 0.0, 0.0])  # attitude, body -> NED, scalar first
        self._launch_count = 0
        self._burnout_count = 0
        self._last_vertical_accel = 0.0
        self._offset_pad = 0.0
        self._last_accel_s = -math.inf
        self._accel_fresh = False
        self.used_this_step: list[str] = []
        # last test ratio sqrt(nu^2 / s / gate) per measured quantity (1 = on the gate): ESTIMATOR_STATUS
        self.innovation_ratio = {"height": 0.0, "velocity": 0.0, "accel": 0.0}
        self._compiled: _CompiledState | None = None  # the kernel's arrays, while they hold the state
        self.has_accel = any(s.kind == "accelerometer" for s in sensors)
        self.has_gyro = any(s.kind == "gyroscope" for s in sensors)
        if config.projection in ("attitude", "pitch") and not self.has_gyro:
            raise EstimatorConfigError(f"projection {config.projection!r} needs a gyroscope in the sensor list")

    # -- read-outs -----------------------------------------------------------------------------
    @property
    def x(self):
        return self.core.x

    @property
    def P(self):
        return self.core.P

    @property
    def altitude_m(self) -> float:
        return float(self.core.x[0])

    @property
    def velocity_mps(self) -> float:
        return float(self.core.x[1])

    @property
    def acceleration_mps2(self) -> float:
        return float(self.core.x[2]) if "a" in self.model.states else self._last_vertical_accel

    @property
    def pitch_rad(self) -> float:
        """Angle of the body axis from vertical: the pitch state, or from the gyro attitude."""
        if "phi" in self.model.states:
            return float(self.core.x[self.model.index("phi")])
        if self.config.projection == "attitude" and self.launch_time_s is not None:
            return self._pitch_from_attitude()
        return 0.0

    @property
    def ground_pressure_pa(self) -> float | None:
        """Mean pad pressure of the calibrated barometers (None before lift-off)."""
        return sum(self._p0.values()) / len(self._p0) if self._p0 else None

    @property
    def ground_temperature_k(self) -> float:
        return self._t0_k

    @property
    def last_accepted_outside_compiled_s(self) -> float:
        """The sources' last accepted sample as the Python objects hold it (-inf before any); while
        the C steps hold the state, theirs may be newer (last_measurement_s takes both)."""
        return max((s.last_accept_s for s in self.sensors.values()), default=-math.inf)

    @property
    def last_measurement_s(self) -> float:
        """When a sample was last accepted into the estimate (-inf before any): what the flight
        computer checks before it trusts the estimate. Read from the compiled steps' arrays while
        they hold the state, without leaving them."""
        latest = self.last_accepted_outside_compiled_s
        live = self._compiled
        if isinstance(live, _PadState):
            return max(latest, self.time_s)  # on the pad the brakes stay closed anyway
        if live is not None:
            latest = last_accepted_in_flight_state_s(latest, live.memory, *self.compiled_baro_rows())
        return latest

    def health(self) -> dict[str, SourceHealth]:
        self._leave_compiled()
        return self.sensors

    # -- the loop, compiled for its common case -------------------------------------------------------
    def imu_steps(self, times: list[float], per_step: list[list[Sample]], start: int, log: np.ndarray, row: int) -> int:
        """Steps start, start + 1, ... as `step` would run them, by the C flight code (ts_flight_steps),
        for as long as each is the plain case: in flight, at most one accelerometer and one gyro
        sample (first, in either order) and, with the EKF, barometer samples after them, all good and
        within their gates. Row `row` + i of `log` (flight_layout.log_width columns: x, P's diagonal,
        the test ratios, the used flags, the time) gets step start + i. Returns the number of
        steps run (0: hand step `start` to `step`)."""
        plan = self._imu_plan if self.compiled_imu_steps else None
        if plan is None:
            return 0
        on_pad = self.launch_time_s is None and self.phase == "pad"
        if on_pad and not self._pad_compiled(plan):
            return 0
        if not on_pad and (self.launch_time_s is None or self.phase not in ("boost", "coast")):
            return 0
        column = {sid: j for j, sid in enumerate(plan.baro_ids)}
        stop = _plain_run_end(per_step, start, plan.accel_id, plan.gyro_id, column, plan.gps_id)
        if stop == start:
            return 0
        samples = _ImuSamples.of(
            per_step[start:stop], plan.accel_id, plan.gyro_id, column, len(plan.baro_ids), plan.gps_id
        )
        step_times = np.array(times[start:stop], dtype=float)
        if on_pad:
            done, x, P = c_calls.pad_steps((step_times, *samples), *self._pad_args(plan), log, row)
            self.compiled_exit(done, x, P, step_times)
            return done
        return self._run_flight_steps(plan, step_times, samples, log, row)

    def takes(self, sensor_id: str) -> bool:
        """Whether samples of this sensor feed the estimate (a magnetometer's do not)."""
        return sensor_id in self.sensors

    @property
    def compiled_imu_ids(self) -> tuple[str, str] | None:
        """(accelerometer id, gyro id) of the compiled steps (imu_steps), None when they do not apply."""
        plan = self._imu_plan if self.compiled_imu_steps else None
        return (plan.accel_id, plan.gyro_id) if plan is not None else None

    def compiled_entry(self) -> tuple | None:
        """(x, P, memory, constants): the arguments of c_calls.flight_steps for compiled
        steps from now on, or None when the next step is not one for the kernel (before lift-off,
        a dropped source on the pad, an estimator it does not cover). For a caller that has the samples in
        arrays already (the closed loop's sensor bank, sim.sensor_feed): every step must have
        exactly its accelerometer and gyro sample and at most one of each barometer (in the
        columns of `compiled_baro_ids`), which is what `step` would get as [accel, gyro,
        barometers...]. The caller runs the kernel and hands its result to `compiled_exit`."""
        live = self._compiled
        if live is not None and live.entry_checked:
            # checked when made, and no Python step since (a step leaves the compiled state): the
            # checks below still hold
            return live.entry_kind, self.core.x, self.core.P, live.memory, live.constants
        plan = self._imu_plan if self.compiled_imu_steps else None
        if plan is None:
            return None
        if self.launch_time_s is None and self.phase == "pad":
            if not self._pad_compiled(plan):
                return None
            entry = (COMPILED_PAD, *self._pad_args(plan))
        elif self.launch_time_s is None or self.phase not in ("boost", "coast"):
            return None
        else:
            entry = (COMPILED_FLIGHT, *self._compiled_args(plan))
        self._compiled.entry_checked = True
        return entry

    def compiled_flight_in_pad(self) -> tuple[int, int]:
        """Where the C pad steps' arrays hold the flight state they hand over at lift-off (for a
        caller that flies on through the lift-off: sim.compiled_periods): its offset in the pad
        memory and the flight constants' offset in the pad constants."""
        live, plan = self._compiled, self._imu_plan
        if not isinstance(live, _PadState):
            raise RuntimeError("compiled_flight_in_pad: the C pad steps do not hold the state")
        flight_constants = self._imu_constants(plan).shape[0]
        return flight_layout.pad_memory_layout(len(plan.baro_ids))[-1], live.constants.shape[0] - flight_constants

    def compiled_baro_rows(self) -> tuple[int, int]:
        """Where the C flight state holds its barometers' rows (flight_layout.memory_layout): their
        offset in it, and how many."""
        n_baro = len(self._imu_plan.baro_ids)
        return flight_layout.memory_layout(n_baro)[4], n_baro

    def _pad_compiled(self, plan: _ImuPlan) -> bool:
        """Whether the C pad steps may take the pad: their calibration must hold every barometer's."""
        return [sid for sid, src in self.sensors.items() if src.info.kind == "barometer"] == list(plan.baro_ids)

    def _pad_args(self, plan: _ImuPlan) -> tuple:
        """The C pad steps' arguments (ts_pad_steps), its state made from Python's on the
        first call; `_leave_compiled` hands it back."""
        live = self._compiled
        if not isinstance(live, _PadState):
            self._leave_compiled()
            live = self._compiled = _PadState(self, plan)
        return self.core.x, self.core.P, live.memory, live.constants

    def _compiled_args(self, plan: _ImuPlan) -> tuple:
        """From the first compiled step on, the kernel's arrays (_CompiledState) hold the attitude
        and the sources' bookkeeping, across calls; the estimate, the phase and the test ratios
        are copied out after each call (compiled_exit), the rest only when Python needs it
        (`_leave_compiled`: before a Python step, and for `health()`)."""
        live = self._compiled
        if not isinstance(live, _CompiledState):
            self._leave_compiled()
            live = self._compiled = _CompiledState(*self._imu_state(plan))
            self._q = live.q  # the kernel turns it in place
            live.constants = self._imu_constants(plan)
        return self.core.x, self.core.P, live.memory, live.constants

    def compiled_exit(self, done: int, x: np.ndarray, P: np.ndarray, times: np.ndarray) -> None:
        """After `done` compiled steps at `times`: the estimate, the time, the test ratios, the phase."""
        if not done:
            return
        self.core.x, self.core.P = x, P
        self.time_s = float(times[done - 1])
        if isinstance(self._compiled, _PadState):
            if self._compiled.scalars[flight_layout.PAD_LIFTED_OFF] == 0.0:
                sc = self._compiled.flight.scalars
                self.innovation_ratio["height"] = float(sc[flight_layout.RATIO_HEIGHT])
                self.innovation_ratio["velocity"] = float(sc[flight_layout.RATIO_VELOCITY])
                return
            self._lifted_off_in_compiled(self._compiled.flight)
        k, sc = flight_layout, self._compiled.scalars
        self.innovation_ratio["accel"] = float(sc[k.RATIO_ACCEL])
        self.innovation_ratio["height"] = float(sc[k.RATIO_HEIGHT])
        self.innovation_ratio["velocity"] = float(sc[k.RATIO_VELOCITY])
        if sc[k.PHASE] == k.COAST and self.phase == "boost":
            self.phase, self.burnout_time_s = "coast", float(sc[k.BURNOUT_T])
        if self.apogee_time_s is None and not math.isnan(sc[k.APOGEE_T]):
            self.apogee_time_s = float(sc[k.APOGEE_T])

    def _lifted_off_in_compiled(self, flight: _CompiledState) -> None:
        """The C pad steps lifted off (ts_estimator.c's lift_off) and flew on in `flight`: what
        `_lift_off` leaves in Python, from it; it holds the state from now on."""
        k, sc = flight_layout, flight.scalars
        self.phase, self.launch_time_s = "boost", float(sc[k.LAUNCH_T])
        plan = self._imu_plan
        self._p0 = {
            sid: float(row[k.BARO_P0])
            for sid, row in zip(plan.baro_ids, flight.baro_state)
            if not math.isnan(row[k.BARO_P0])
        }
        self._t0_k = float(sc[k.T0_K])
        self._gyro_bias = tuple(flight.gyro_bias.tolist())
        self._q = flight.q
        self._launch_count = 0
        flight.constants, flight.entry_checked = self._imu_constants(plan), True
        self._compiled = flight

    def _run_flight_steps(
        self, plan: _ImuPlan, times: np.ndarray, samples: _ImuSamples, log: np.ndarray, row: int
    ) -> int:
        done, x, P = c_calls.flight_steps((times, *samples), *self._compiled_args(plan), log, row)
        self.compiled_exit(done, x, P, times)
        return done

    def _imu_constants(self, plan: _ImuPlan) -> np.ndarray:
        """The kernel's constants in one array (flight_layout.pack_constants)."""
        if plan.packed is None:
            self._imu_plan = plan = plan._replace(packed=flight_layout.pack_constants(plan.constants))
        return plan.packed

    def _imu_state(self, plan: _ImuPlan) -> tuple:
        """The state ts_flight_steps reads and updates in place: (q, scalars, the accelerometer's
        and the gyro's last values, baro_state, the gyro bias, the GPS's last values); see
        estimator/c/ts_estimator.h for the layout."""
        acc, gyr = self.sensors[plan.accel_id], self.sensors[plan.gyro_id]
        k = flight_layout
        sc = np.empty(k.N_SCALARS)
        sc[k.ACC_LAST_T], sc[k.ACC_REPEATS], sc[k.ACC_USED] = acc.last_time_s, acc.repeats, acc.used
        sc[k.ACC_LAST_ACCEPT] = acc.last_accept_s
        sc[k.GYRO_LAST_T], sc[k.GYRO_REPEATS], sc[k.GYRO_USED] = gyr.last_time_s, gyr.repeats, gyr.used
        sc[k.LAST_ACCEL_S], sc[k.BURNOUT_COUNT] = self._last_accel_s, self._burnout_count
        sc[k.PHASE] = k.BOOST if self.phase == "boost" else k.COAST
        sc[k.BURNOUT_T] = math.nan if self.burnout_time_s is None else self.burnout_time_s
        sc[k.APOGEE_T] = math.nan if self.apogee_time_s is None else self.apogee_time_s
        sc[k.RATIO_ACCEL], sc[k.RATIO_HEIGHT] = self.innovation_ratio["accel"], self.innovation_ratio["height"]
        sc[k.ACCEL_FRESH] = 1.0 if self._accel_fresh else 0.0
        sc[k.ACC_HEALTH : k.ACC_HEALTH + len(k.HEALTH_FIELDS)] = _health(acc)
        sc[k.GPS_LAST_ACCEPT] = max(
            (src.last_accept_s for src in self.sensors.values() if src.info.kind == "gps"), default=-math.inf
        )
        gps = self.sensors[plan.gps_id] if plan.gps_id is not None else SourceHealth(SensorInfo("none", "gps", 1.0))
        sc[k.GPS_LAST_T], sc[k.GPS_REPEATS], sc[k.GPS_USED] = gps.last_time_s, gps.repeats, gps.used
        sc[k.GPS_INVALID], sc[k.GPS_LAST_VALID] = gps.invalid, gps.last_valid_s
        sc[k.GPS_H0] = math.nan if self._gps_h0 is None else self._gps_h0
        sc[k.GPS_HEALTH : k.GPS_HEALTH + len(k.HEALTH_FIELDS)] = _health(gps)
        sc[k.RATIO_VELOCITY] = self.innovation_ratio["velocity"]
        sc[k.T0_K] = self._t0_k
        sc[k.ACC_INVALID], sc[k.ACC_LAST_VALID] = acc.invalid, acc.last_valid_s
        sc[k.GYRO_INVALID], sc[k.GYRO_LAST_VALID] = gyr.invalid, gyr.last_valid_s
        sc[k.GYRO_LAST_ACCEPT] = -math.inf  # its last use in the compiled steps (for used_this_step)
        sc[k.LAUNCH_T] = math.nan if self.launch_time_s is None else self.launch_time_s
        sc[k.STEPS] = 0.0
        baro_state = np.empty((len(plan.baro_ids), k.N_BARO))
        for j, sid in enumerate(plan.baro_ids):
            src = self.sensors[sid]
            last = src.last_values if len(src.last_values) == 2 else (math.nan, math.nan)
            baro_state[j, : k.BARO_HEALTH] = (
                src.last_time_s,
                src.repeats,
                src.used,
                src.last_accept_s,
                last[0],
                last[1],
                self._p0.get(sid, math.nan),
            )
            baro_state[j, k.BARO_HEALTH : k.BARO_HEALTH + len(k.HEALTH_FIELDS)] = _health(src)
            baro_state[j, k.BARO_INVALID], baro_state[j, k.BARO_LAST_VALID] = src.invalid, src.last_valid_s
        accel_last = np.array(acc.last_values if len(acc.last_values) == 3 else (math.nan,) * 3)
        gyro_last = np.array(gyr.last_values if len(gyr.last_values) == 3 else (math.nan,) * 3)
        gps_last = np.array(gps.last_values if len(gps.last_values) == 6 else (math.nan,) * 6)
        bias = np.array(self._gyro_bias, dtype=float)
        return np.array(self._q, dtype=float), sc, accel_last, gyro_last, baro_state, bias, gps_last

    def _leave_compiled(self) -> None:
        """Back from the kernel's arrays into the estimator and its sources' health, as `step`
        would have left them after the last compiled step; the Python loop holds the state again."""
        live, self._compiled = self._compiled, None
        if live is None:
            return
        if isinstance(live, _PadState):
            live.hand_back(self)
            return
        self._sync_sources(live)

    def _sync_sources(self, live: _CompiledState) -> None:
        """The sources' bookkeeping and health, the attitude's and the phase's state, from the C
        flight state (the flight steps', or the pad steps', which keep theirs in it)."""
        plan, k = self._imu_plan, flight_layout
        sc, baro_state = live.scalars, live.baro_state
        acc, gyr = self.sensors[plan.accel_id], self.sensors[plan.gyro_id]
        if sc[k.STEPS] == 0.0:
            return  # no compiled step ran
        acc.last_time_s, acc.last_valid_s = float(sc[k.ACC_LAST_T]), float(sc[k.ACC_LAST_VALID])
        acc.repeats, acc.used, acc.invalid = int(sc[k.ACC_REPEATS]), int(sc[k.ACC_USED]), int(sc[k.ACC_INVALID])
        acc.last_accept_s, acc.last_values = float(sc[k.ACC_LAST_ACCEPT]), tuple(live.accel_last.tolist())
        acc.valid_now = acc.last_valid_s == acc.last_time_s
        _set_health(acc, sc[k.ACC_HEALTH :])
        gyr.last_time_s, gyr.last_valid_s = float(sc[k.GYRO_LAST_T]), float(sc[k.GYRO_LAST_VALID])
        gyr.repeats, gyr.used, gyr.invalid = int(sc[k.GYRO_REPEATS]), int(sc[k.GYRO_USED]), int(sc[k.GYRO_INVALID])
        gyr.last_values = tuple(live.gyro_last.tolist())  # (its use is a count: the gyro has no last_accept_s)
        gyr.valid_now = gyr.last_valid_s == gyr.last_time_s
        used = ([plan.gyro_id] if float(sc[k.GYRO_LAST_ACCEPT]) == self.time_s else []) + (
            [plan.accel_id] if acc.last_accept_s == self.time_s else []
        )
        for j, sid in enumerate(plan.baro_ids):
            src, row = self.sensors[sid], baro_state[j]
            if float(row[k.BARO_LAST_T]) == src.last_time_s and int(row[k.BARO_INVALID]) == src.invalid:
                continue  # no sample of it in the compiled steps
            src.last_time_s, src.last_valid_s = float(row[k.BARO_LAST_T]), float(row[k.BARO_LAST_VALID])
            src.repeats, src.used = int(row[k.BARO_REPEATS]), int(row[k.BARO_USED])
            src.invalid = int(row[k.BARO_INVALID])
            src.last_accept_s = float(row[k.BARO_LAST_ACCEPT])
            src.last_values = (float(row[k.BARO_LAST_P]), float(row[k.BARO_LAST_T_K]))
            src.valid_now = src.last_valid_s == src.last_time_s
            _set_health(src, row[k.BARO_HEALTH :])
            if src.last_accept_s == self.time_s:  # used in the last step
                used.append(sid)
        gps = self.sensors.get(plan.gps_id)
        if gps is not None and (float(sc[k.GPS_LAST_T]) != gps.last_time_s or int(sc[k.GPS_INVALID]) != gps.invalid):
            gps.last_time_s, gps.last_valid_s = float(sc[k.GPS_LAST_T]), float(sc[k.GPS_LAST_VALID])
            gps.repeats, gps.used, gps.invalid = int(sc[k.GPS_REPEATS]), int(sc[k.GPS_USED]), int(sc[k.GPS_INVALID])
            gps.last_accept_s, gps.last_values = float(sc[k.GPS_LAST_ACCEPT]), tuple(live.gps_last.tolist())
            gps.valid_now = gps.last_valid_s == gps.last_time_s
            _set_health(gps, sc[k.GPS_HEALTH :])
            if gps.last_accept_s == self.time_s:
                used.append(plan.gps_id)
        if not math.isnan(sc[k.GPS_H0]):
            self._gps_h0 = float(sc[k.GPS_H0])
        self.innovation_ratio["velocity"] = float(sc[k.RATIO_VELOCITY])
        self._last_accel_s = float(sc[k.LAST_ACCEL_S])
        self._accel_fresh = bool(sc[k.ACCEL_FRESH])
        self._burnout_count = int(sc[k.BURNOUT_COUNT])
        self.used_this_step = used

    @property
    def compiled_gps_id(self) -> str | None:
        """The GPS whose fixes the compiled steps take (its "used" column of imu_steps' log)."""
        plan = self._imu_plan if self.compiled_imu_steps else None
        return plan.gps_id if plan is not None else None

    @property
    def compiled_baro_ids(self) -> list[str]:
        """The barometers, in the order of the "baro_used" columns of imu_steps' log."""
        plan = self._imu_plan
        return list(plan.baro_ids) if plan is not None else []

    @functools.cached_property
    def _imu_plan(self) -> _ImuPlan | None:
        """What the C flight steps need that is fixed for the flight, or None when
        this estimator is not the case it covers: the attitude
        projection, a KF or EKF core, no input, no Q schedule, no pitch state, one accelerometer
        and a gyro. Barometer samples are compiled with the EKF only (the KF measures height)."""
        cfg, model = self.config, self.model
        accels = [sid for sid, src in self.sensors.items() if src.info.kind == "accelerometer"]
        gyros = [sid for sid, src in self.sensors.items() if src.info.kind == "gyroscope"]
        if (
            type(self.core) not in (KalmanCore, EkfCore)
            or cfg.projection != "attitude"
            or model.input_kind
            or model.name == "pitch"
            or cfg.q_schedule_time_s
            or "accel" not in model.rows
            or "a" not in model.states
            or any("dAd" in self.core._phase_mats[phase] for phase in ("boost", "coast"))
            or self.x.dtype != np.float64
            or len(accels) != 1
            or len(gyros) != 1
            or model.n > flight_layout.MAX_STATES
        ):
            return None
        baro_ids = (
            [sid for sid, src in self.sensors.items() if src.info.kind == "barometer"] if cfg.filter == "ekf" else []
        )
        if len(baro_ids) > flight_layout.MAX_BARO:
            return None
        gps_ids = [sid for sid, src in self.sensors.items() if src.info.kind == "gps"]
        mats = self.core._phase_mats
        baro_r = [cfg.r_std(phase, "baro_pa") * cfg.r_std(phase, "baro_pa") for phase in ("boost", "coast")]
        constants = flight_layout.ImuConstants(
            dt=cfg.dt_s,
            Ad_boost=mats["boost"]["Ad"],
            GQG_boost=mats["boost"]["GQG"],
            Ad_coast=mats["coast"]["Ad"],
            GQG_coast=mats["coast"]["GQG"],
            c_accel=np.asarray(model.rows["accel"], dtype=float),
            r_accel_boost=cfg.r_std("boost", "accel_mps2") ** 2,
            r_accel_coast=cfg.r_std("coast", "accel_mps2") ** 2,
            g0=G0,
            gate_nis=float(cfg.gate_nis),
            accel_range=float(cfg.accel_range_mps2),
            gyro_range=float(cfg.gyro_range_rad_s),
            stuck_min_speed=STUCK_MIN_SPEED_MPS,
            accel_stuck_samples=STUCK_SAMPLES["accelerometer"],
            gyro_stuck_samples=STUCK_SAMPLES["gyroscope"],
            accel_stale_s=ACCEL_STALE_S,
            offset_index=model.index("a_off") if "a_off" in model.states else -1,
            offset_limit=float(cfg.max_accel_offset_mps2),
            burnout_samples=BURNOUT_SAMPLES,
            baro_r_boost=baro_r[0],
            baro_r_coast=baro_r[1],
            lapse=float(cfg.lapse_rate_k_per_m),
            pad_elevation_m=float(cfg.pad_elevation_m),
            r_air=barometric.R_AIR,
            earth_radius_m=barometric.EARTH_RADIUS_M,
            deweight_mach=float(cfg.baro_deweight_mach),
            deweight_factor=float(cfg.baro_deweight_factor),
            p_min=float(cfg.pressure_range_pa[0]),
            p_max=float(cfg.pressure_range_pa[1]),
            baro_stuck_samples=STUCK_SAMPLES["barometer"],
            drop_after=int(cfg.drop_after),
            readmit_after=int(cfg.readmit_after),
            a_index=model.index("a"),
            gps_latency_s=float(cfg.gps_latency_s),
            gps_r_height_boost=cfg.r_std("boost", "gps_height_m") ** 2,
            gps_r_height_coast=cfg.r_std("coast", "gps_height_m") ** 2,
            gps_r_vz_boost=cfg.r_std("boost", "gps_vz_mps") ** 2,
            gps_r_vz_coast=cfg.r_std("coast", "gps_vz_mps") ** 2,
            gps_stuck_samples=STUCK_SAMPLES["gps"],
            c_height=np.asarray(model.rows["height"], dtype=float),
            c_velocity=np.eye(model.n)[model.index("v")],
        )
        gps_id = gps_ids[0] if len(gps_ids) == 1 else None
        return _ImuPlan(constants, accels[0], gyros[0], tuple(baro_ids), gps_id)

    # -- the loop ------------------------------------------------------------------------------
    def step(self, t_s: float, samples: list[Sample]) -> None:
        self._leave_compiled()
        cfg = self.config
        self.time_s = t_s
        self.used_this_step = []
        dt = cfg.dt_s
        gyro = None
        for s in samples:
            src = self.sensors.get(s.sensor_id)
            if src is None or not self._valid(src, s):
                continue
            if src.info.kind == "gyroscope":
                gyro = s.values
                if self.launch_time_s is not None and self.config.projection != "axial":
                    src.used += 1
                    self.used_this_step.append(src.info.id)
            if self.phase == "pad":
                # every good sample counts for the blocks' timing; the calibrated kinds' are summed
                self._cal.add(t_s, s.sensor_id, s.values if src.info.kind in CALIBRATED_KINDS else None)
                if src.info.kind == "accelerometer":
                    self._check_launch(t_s, s.values[0])
        if self.phase == "pad" and not self.has_accel:
            self._check_baro_launch(t_s, samples)

        # time update
        if self.launch_time_s is not None and gyro is not None and cfg.projection != "axial":
            self._integrate_attitude(gyro, dt)
        q_scale = self._q_scale(t_s)
        accel_fresh = t_s - self._last_accel_s <= ACCEL_STALE_S
        self._accel_fresh = accel_fresh
        u = None
        if self.model.input_kind == "accel":
            if accel_fresh or self.launch_time_s is None:
                u = self._last_vertical_accel
            else:
                u, q_scale = 0.0, q_scale * NO_ACCEL_Q_FACTOR  # no input: a random walk in v
        if self.config.filter == "steady_state" and self.launch_time_s is not None:
            self.core.set_working(self._working_sensors(t_s))
        self.core.predict(self.phase, u, q_scale)

        # measurement updates
        if self.phase == "pad":
            self._zupt()
        for s in samples:
            src = self.sensors.get(s.sensor_id)
            if src is None or src.last_time_s != s.time_s or not src.valid_now:
                continue
            kind = src.info.kind
            if kind == "accelerometer":
                self._accel_update(src, s)
            elif kind == "barometer":
                self._baro_update(src, s)
            elif kind == "gps":
                self._gps_update(src, s)
        if self.model.name == "pitch" and self.launch_time_s is not None:
            self._pitch_update()
        self.core.end_step()
        self._constrain_offset()
        self._check_phase(t_s, samples)

    # -- checks --------------------------------------------------------------------------------
    def _valid(self, src: SourceHealth, s: Sample) -> bool:
        cfg = self.config
        src.valid_now = False
        kind = src.info.kind
        if s.time_s <= src.last_time_s:
            src.invalid += 1  # stale: not newer than the previous sample
            return False
        values = tuple(map(float, s.values))  # checks are comparisons: no flops, even when counted
        if (
            not all(map(math.isfinite, values))
            or (kind == "accelerometer" and max(map(abs, values[:3])) >= 0.999 * cfg.accel_range_mps2)
            or (kind == "gyroscope" and max(map(abs, values[:3])) >= 0.999 * cfg.gyro_range_rad_s)
            or (kind == "barometer" and not cfg.pressure_range_pa[0] < values[0] < cfg.pressure_range_pa[1])
        ):
            src.invalid += 1  # NaN or infinite, saturated, or out of range
            src.last_time_s = s.time_s
            return False
        # a repeating value means "stuck" only while the rocket moves fast enough that any working
        # sensor must change between samples (at 20 m/s the pressure changes by ~2 Pa per 10 ms)
        moving = self.launch_time_s is not None and abs(float(self.core.x[1])) > STUCK_MIN_SPEED_MPS
        if moving and values == src.last_values:
            src.repeats += 1
        else:
            src.repeats = 0
        src.last_values = values
        src.last_time_s = s.time_s
        if src.repeats >= STUCK_SAMPLES.get(kind, 10):
            src.invalid += 1  # stuck: a flying sensor does not repeat itself
            return False
        src.valid_now = True
        src.last_valid_s = s.time_s
        return True

    def _gate(self, src: SourceHealth, m: Measurement, group: str) -> None:
        nu, s, token = self.core.innovation(m)
        nis = nu * nu / s
        cfg = self.config
        self.innovation_ratio[group] = float(fmath.sqrt(nis / cfg.gate_nis))  # counted: it runs on board
        if cfg.filter == "steady_state" and self.launch_time_s is not None and not self._accel_fresh:
            # fixed gains without the accelerometer: no covariance to judge by, and the barometers are
            # all there is; dropping one of them leaves gains tuned for three on one (it diverged)
            self._use(src, token)
            return
        if nis <= cfg.gate_nis:
            src.rejected_in_row = 0
            src.forced = False
            if src.dropped:
                src.agreeing_in_row += 1
                if src.agreeing_in_row >= cfg.readmit_after:
                    src.dropped = False
                else:
                    return
            self._use(src, token)
            return
        if src.forced:
            self._use(src, token)  # the only source of its quantity: follow it until it agrees
            return
        src.rejected += 1
        src.agreeing_in_row = 0
        src.rejected_in_row += 1
        if src.dropped or src.rejected_in_row < cfg.drop_after:
            return
        others_agree = any(
            o is not src and o.last_accept_s > self.time_s - 0.25 and _group(o.info.kind) == group
            for o in self.sensors.values()
        )
        if others_agree:
            src.dropped = True
            return
        # nobody else measures it: the model is what is off; open the covariance along H and use it
        _, H = self.core.predicted(m)
        self.core.inflate(H, float(nu * nu) / max(float(H @ H), 1e-30))
        nu, s, token = self.core.innovation(m)
        src.rejected_in_row = 0
        src.forced = True
        self._use(src, token)

    def _use(self, src: SourceHealth, token) -> None:
        self.core.accept(token)
        src.used += 1
        src.last_accept_s = self.time_s
        self.used_this_step.append(src.info.id)

    # -- pad, lift-off, phases -----------------------------------------------------------------
    def _check_launch(self, t_s: float, axial) -> None:
        self._launch_count = self._launch_count + 1 if float(axial) > self.config.launch_accel_mps2 else 0
        if self._launch_count >= LAUNCH_SAMPLES:
            self._lift_off(t_s - (LAUNCH_SAMPLES - 1) * self.config.dt_s)

    def _check_baro_launch(self, t_s: float, samples) -> None:
        for s in samples:
            src = self.sensors.get(s.sensor_id)
            if src and src.info.kind == "barometer" and src.valid_now:
                pad = self._cal.means(drop_newest=0).get(s.sensor_id)
                if pad is None:
                    continue
                h = barometric.height_at(float(s.values[0]), pad[0], pad[1] if len(pad) > 1 else 288.15)
                if h > self.config.launch_height_m:
                    self._lift_off(t_s)
                    return

    def _lift_off(self, t_s: float) -> None:
        self.phase = "boost"
        self.launch_time_s = t_s
        self._pad = self._cal.means()
        temps = []
        for sid, src in self.sensors.items():
            pad = self._pad.get(sid)
            if pad is None:
                continue
            if src.info.kind == "barometer":
                self._p0[sid] = pad[0]
                temps.append(pad[1])
            elif src.info.kind == "gyroscope":
                self._gyro_bias = tuple(pad[:3])
        # (the GPS's pad height is its first good fix's, on the pad: _gps_update)
        if self.config.ground_temperature_k > 0:
            self._t0_k = self.config.ground_temperature_k
        elif temps and all(math.isfinite(t) for t in temps):
            self._t0_k = sum(temps) / len(temps)
        accel = next(
            (self._pad[s] for s, src in self.sensors.items() if src.info.kind == "accelerometer" and s in self._pad),
            None,
        )
        if accel is not None:
            norm = math.sqrt(sum(a * a for a in accel[:3]))
            self._align(accel[:3], norm)
            along = accel[0] if self.config.projection == "axial" else norm
            self._offset_pad = along - G0
        # reset the state at lift-off: the rocket is at the pad, at rest, now accelerating
        core = self.core
        x = np.array(core.x, dtype=float) * 0.0
        if self.config.model == "pressure":
            x[3] = next(iter(self._p0.values()), 101325.0)
        if "a_off" in self.model.states:
            x[self.model.index("a_off")] = self._offset_pad
        if "phi" in self.model.states:
            x[self.model.index("phi")] = self._pitch_from_attitude()
        P = np.diag(_LIFT_OFF_P[: self.model.n])
        if self.config.model == "pressure":
            P[3, 3] = 4.0
        core.x = _like(core.x, x)
        core.P = _like(core.P, P)

    def _check_phase(self, t_s: float, samples) -> None:
        if self.phase == "boost":
            axial = None
            for s in samples:
                src = self.sensors.get(s.sensor_id)
                if src and src.info.kind == "accelerometer" and src.valid_now:
                    axial = float(s.values[0])
            if axial is not None:
                self._burnout_count = self._burnout_count + 1 if axial < 0.0 else 0
            elif (
                not self.has_accel
                or t_s
                - max(
                    (src.last_accept_s for src in self.sensors.values() if src.info.kind == "accelerometer"),
                    default=-math.inf,
                )
                > 0.1
            ):
                ok = t_s - self.launch_time_s > 1.0 and self.acceleration_mps2 < -G0
                self._burnout_count = self._burnout_count + 1 if ok else 0
            if self._burnout_count >= BURNOUT_SAMPLES:
                self.phase = "coast"
                self.burnout_time_s = t_s
        elif self.phase == "coast" and self.apogee_time_s is None and self.velocity_mps < 0.0:
            self.apogee_time_s = t_s

    def _working_sensors(self, t_s: float) -> frozenset:
        """Measuring sensors that gave a valid sample within two of their periods (plus 50 ms)."""
        return frozenset(
            sid
            for sid, src in self.sensors.items()
            if src.info.kind in ("accelerometer", "barometer", "gps")
            and not src.dropped
            and t_s - src.last_valid_s <= 2.0 / src.info.rate_hz + 0.05
        )

    def _constrain_offset(self) -> None:
        """State constraint by projection (Simon 2006, 7.4): an accelerometer offset beyond what the
        part can have is the filter explaining something else (a bad barometer, a model error)."""
        if "a_off" not in self.model.states:
            return
        i = self.model.index("a_off")
        limit = self.config.max_accel_offset_mps2
        value = float(self.core.x[i])
        if abs(value) > limit:
            x = self.core.x.copy()
            x[i] = x[i] * (limit / abs(value))
            self.core.x = x

    def _q_scale(self, t_s: float) -> float:
        cfg = self.config
        if not cfg.q_schedule_time_s or self.launch_time_s is None or "jerk" not in self.model.noise_inputs:
            return 1.0
        q = float(np.interp(t_s - self.launch_time_s, cfg.q_schedule_time_s, cfg.q_schedule_jerk))
        return q / float(cfg.process_noise[self.phase]["jerk"])

    # -- attitude ------------------------------------------------------------------------------
    def _align(self, f_body, norm: float) -> None:
        """Shortest rotation taking the pad's measured 'up' (f / |f|, body) onto NED up (0, 0, -1)."""
        ub = [f / norm for f in f_body]
        w = 1.0 - ub[2]  # 1 + ub . (0, 0, -1)
        axis = (ub[1] * -1.0 - 0.0, 0.0 - ub[0] * -1.0, 0.0)  # ub x (0, 0, -1)
        q = np.array([w, axis[0], axis[1], axis[2]])
        if w < 1e-9:
            q = np.array([0.0, 1.0, 0.0, 0.0])
        self._q = _like(self._q, q / math.sqrt(float(q @ q)))

    def _integrate_attitude(self, gyro, dt: float) -> None:
        """q <- q + dt/2 q (x) (0, w), then normalised (first order; 1 kHz keeps it accurate)."""
        bx, by, bz = self._gyro_bias
        wx, wy, wz = gyro[0] - bx, gyro[1] - by, gyro[2] - bz
        qw, qx, qy, qz = self._q.tolist()  # Python scalars: floats, or Counted when counting
        h = 0.5 * dt
        nw = qw + h * (-qx * wx - qy * wy - qz * wz)
        nx = qx + h * (qw * wx + qy * wz - qz * wy)
        ny = qy + h * (qw * wy - qx * wz + qz * wx)
        nz = qz + h * (qw * wz + qx * wy - qy * wx)
        inv = 1.0 / fmath.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        self._q = np.array([nw * inv, nx * inv, ny * inv, nz * inv], dtype=self._q.dtype)

    def _vertical_specific_force(self, f) -> float:
        """Upward specific force: -(row 3 of R(q)) . f for the attitude, f_x cos(phi) for pitch."""
        if self.config.projection == "axial" or self.launch_time_s is None:
            return f[0]
        if self.config.projection == "pitch":
            return f[0] * fmath.cos(self.core.x[self.model.index("phi")])
        qw, qx, qy, qz = self._q.tolist()
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = qw * qw - qx * qx - qy * qy + qz * qz
        return -(r20 * f[0] + r21 * f[1] + r22 * f[2])

    def _pitch_from_attitude(self):
        q = self._q
        qw, qx, qy, qz = q.tolist() if q.dtype != object else (float(v) for v in q)  # floats, even when counting
        cos_pitch = -2.0 * (qx * qz - qw * qy)  # body x . up
        return math.acos(max(-1.0, min(1.0, cos_pitch)))

    # -- measurements --------------------------------------------------------------------------
    def _linear(self, state: str, z, r, source: str) -> Measurement:
        c = np.zeros(self.model.n)
        c[self.model.index(state)] = 1.0
        return Measurement("linear", z, r, c, source)

    def _zupt(self) -> None:
        for state in ("v", "a"):
            if state in self.model.states:
                m = self._linear(state, 0.0, ZUPT_STD**2, f"zupt_{state}")
                _, _, token = self.core.innovation(m)
                self.core.accept(token)

    def _accel_update(self, src: SourceHealth, s: Sample) -> None:
        if self.launch_time_s is None:
            return
        f_up = self._vertical_specific_force(s.values)
        self._last_accel_s = s.time_s
        if self.model.input_kind == "accel":
            self._last_vertical_accel = f_up - G0 - self._offset_pad
            src.used += 1
            self.used_this_step.append(src.info.id)
            return
        r = self.config.r_std(self.phase, "accel_mps2") ** 2
        m = Measurement("linear", f_up - G0, r, self.model.rows["accel"], src.info.id)
        self._gate(src, m, "accel")

    def _baro_update(self, src: SourceHealth, s: Sample) -> None:
        cfg = self.config
        p0 = self._p0.get(src.info.id)
        if p0 is None:
            if self.launch_time_s is not None:
                return  # never calibrated on the pad: no reference
            pad = self._cal.means(drop_newest=0).get(src.info.id)
            if pad is None:
                return
            p0 = pad[0]
        p = s.values[0]
        lapse = cfg.lapse_rate_k_per_m
        h_est = self.core.x[0]
        t_est = max(self._t0_k - lapse * h_est, 150.0)  # a wild estimate must not break the maths
        std_p = cfg.r_std(self.phase, "baro_pa")
        r_p = std_p * std_p
        if self.phase != "pad" and self._accel_fresh:
            # only while the accelerometer carries the height: a biased barometer beats none
            speed_of_sound = fmath.sqrt(1.4 * barometric.R_AIR * t_est)
            if abs(self.core.x[1]) > cfg.baro_deweight_mach * speed_of_sound:
                r_p = r_p * cfg.baro_deweight_factor
        if cfg.filter in ("ekf", "ukf"):
            m = Measurement("pressure_nl", p, r_p, None, src.info.id, p0, self._t0_k, lapse, cfg.pad_elevation_m)
        elif cfg.model == "pressure":
            # the thesis's y: the pressure itself and the height from it; the same noise enters twice,
            # so each gets twice the variance
            ref = next(iter(self._p0.values()), p0)
            self.core.schedule_k = -G0 * p / (barometric.R_AIR * t_est)
            h = barometric.geometric_above_pad(barometric.height_at(p, p0, self._t0_k, lapse), cfg.pad_elevation_m)
            dpdh = G0 * p / (barometric.R_AIR * t_est)
            self._gate(
                src,
                Measurement("linear", h, 2.0 * r_p / (dpdh * dpdh), self.model.rows["height"], src.info.id),
                "height",
            )
            m = self._linear("p", p - (p0 - ref), 2.0 * r_p, src.info.id)
        else:
            h = barometric.geometric_above_pad(barometric.height_at(p, p0, self._t0_k, lapse), cfg.pad_elevation_m)
            dpdh = G0 * p / (barometric.R_AIR * t_est)
            m = Measurement("linear", h, r_p / (dpdh * dpdh), self.model.rows["height"], src.info.id)
        self._gate(src, m, "height")

    def _gps_update(self, src: SourceHealth, s: Sample) -> None:
        cfg = self.config
        latency = cfg.gps_latency_s
        height = s.values[2]
        v_up = -s.values[5]
        if self._gps_h0 is None:
            self._gps_h0 = float(height) - (self.altitude_m - self.velocity_mps * latency)
            return
        z_h = height - self._gps_h0 + self.core.x[1] * latency
        r_h = cfg.r_std(self.phase, "gps_height_m") ** 2
        self._gate(src, Measurement("linear", z_h, r_h, self.model.rows["height"], src.info.id), "height")
        a_est = self.core.x[2] if "a" in self.model.states else self._last_vertical_accel
        r_v = cfg.r_std(self.phase, "gps_vz_mps") ** 2
        m = self._linear("v", v_up + a_est * latency, r_v, src.info.id + "_vz")
        nu, s_v, token = self.core.innovation(m)
        self.innovation_ratio["velocity"] = float(fmath.sqrt(nu * nu / s_v / cfg.gate_nis))
        if nu * nu / s_v <= cfg.gate_nis:
            self.core.accept(token)

    def _pitch_update(self) -> None:
        r = self.config.r_std(self.phase, "pitch_rad") ** 2
        m = self._linear("phi", self._pitch_from_attitude(), r, "gyro_pitch")
        _, _, token = self.core.innovation(m)
        self.core.accept(token)


class _PadState:
    """The C pad steps' state (ts_pad_steps): its scalars and the calibration's blocks, then the flight
    state whose bookkeeping and health of the sources the pad steps keep (and the lift-off hands the
    estimate over to), as views of one block of memory (flight_layout.pad_memory_layout), made from
    the estimator's Python state and handed back to it."""

    entry_kind = COMPILED_PAD
    entry_checked = False

    def __init__(self, est: FlightEstimator, plan: _ImuPlan):
        pk, cfg = flight_layout, est.config
        self.keys = [plan.accel_id, plan.gyro_id, *plan.baro_ids]
        n_baro, cal = len(plan.baro_ids), est._cal
        o_counts, o_sums, size = pk.pad_memory_layout(n_baro)
        self.memory = m = np.empty(size + pk.memory_layout(n_baro)[-1])
        self.flight = _CompiledState(*est._imu_state(plan), memory=m[size:])
        self.scalars = m[: pk.N_PAD_SCALARS]
        self.counts = m[o_counts:o_sums].reshape((pk.CAL_SLOTS, len(self.keys)))
        self.sums = m[o_sums:size].reshape((pk.CAL_SLOTS, len(self.keys), 3))
        sc = self.scalars
        sc[pk.PAD_LAUNCH_COUNT] = est._launch_count
        sc[pk.PAD_BLOCK_START] = math.nan if cal.block_start_s is None else cal.block_start_s
        sc[pk.PAD_N_BLOCKS] = cal.n_blocks
        sc[pk.PAD_DT_S], sc[pk.PAD_LIFTED_OFF] = cfg.dt_s, 0.0
        self.counts[:] = 0.0
        self.sums[:] = 0.0
        for b, block in enumerate((cal.older, cal.previous, cal.current)):  # the slots' order
            for i, key in enumerate(self.keys):
                if key in block:
                    count, values = block[key]
                    self.counts[b, i] = count
                    self.sums[b, i, : len(values)] = values
        mats = est.core._phase_mats["pad"]
        n = est.model.n
        k = np.zeros(pk.N_PAD_CONSTANTS)
        k[pk.PK_DT_BLOCK], k[pk.PK_LAUNCH_ACCEL], k[pk.PK_LAUNCH_SAMPLES] = (
            BLOCK_S,
            cfg.launch_accel_mps2,
            LAUNCH_SAMPLES,
        )
        k[pk.PK_ACCEL_RANGE], k[pk.PK_GYRO_RANGE] = cfg.accel_range_mps2, cfg.gyro_range_rad_s
        k[pk.PK_P_MIN], k[pk.PK_P_MAX] = cfg.pressure_range_pa
        k[pk.PK_ZUPT_R] = ZUPT_STD**2
        k[pk.PK_V_INDEX] = est.model.index("v") if "v" in est.model.states else -1
        k[pk.PK_A_INDEX] = est.model.index("a") if "a" in est.model.states else -1
        k[pk.PK_BARO_R] = cfg.r_std("pad", "baro_pa") * cfg.r_std("pad", "baro_pa")
        k[pk.PK_GATE], k[pk.PK_T0], k[pk.PK_LAPSE] = cfg.gate_nis, est._t0_k, cfg.lapse_rate_k_per_m
        k[pk.PK_PAD_ELEVATION], k[pk.PK_G0], k[pk.PK_R_AIR] = cfg.pad_elevation_m, G0, barometric.R_AIR
        k[pk.PK_EARTH_R] = barometric.EARTH_RADIUS_M
        k[pk.PK_OFFSET_INDEX] = est.model.index("a_off") if "a_off" in est.model.states else -1
        k[pk.PK_OFFSET_LIMIT] = cfg.max_accel_offset_mps2
        k[pk.PK_GROUND_T] = cfg.ground_temperature_k
        k[pk.PK_GPS_R_HEIGHT] = cfg.r_std("pad", "gps_height_m") ** 2
        k[pk.PK_GPS_R_VZ] = cfg.r_std("pad", "gps_vz_mps") ** 2
        ids = list(est.sensors)
        # the C lifts off on the accelerometer's sample when it is the step's first (the reference
        # counts the gyro's use from the sample after it), and resets the states it knows
        k[pk.PK_LIFT_OFF] = ids.index(plan.accel_id) < ids.index(plan.gyro_id) and cfg.model != "pressure"
        self.constants = np.concatenate(
            [k, np.ravel(mats["Ad"]), np.ravel(mats["GQG"]), _LIFT_OFF_P[:n], est._imu_constants(plan)]
        ).astype(float)
        if n * n != mats["Ad"].size:
            raise EstimatorConfigError("pad kernel: Ad is not n x n")

    def hand_back(self, est: FlightEstimator) -> None:
        """The state of the last pad step the kernel ran, into the estimator, as `step` leaves it."""
        pk, sc = flight_layout, self.scalars
        if self.flight.scalars[pk.STEPS] == 0.0:
            return  # no step ran
        est._sync_sources(self.flight)
        est._launch_count = int(sc[pk.PAD_LAUNCH_COUNT])
        cal = est._cal
        cal.block_start_s = float(sc[pk.PAD_BLOCK_START])
        cal.n_blocks = int(sc[pk.PAD_N_BLOCKS])
        for b, block in enumerate((cal.older, cal.previous, cal.current)):
            for i, key in enumerate(self.keys):
                count = int(self.counts[b, i])
                block.pop(key, None)
                if count:
                    width = 2 if i >= 2 else 3
                    block[key] = [count, [float(v) for v in self.sums[b, i, :width]]]


_LIFT_OFF_P = np.array([0.01, 0.05, 25.0, 0.0025, 1e-4])  # P's diagonal at lift-off (FlightEstimator._lift_off)


def _health(src: SourceHealth) -> list[float]:
    """A source's health rules' state, as the C flight steps keep it (flight_layout.HEALTH_FIELDS)."""
    names = {"agreeing": "agreeing_in_row"}
    return [float(getattr(src, names.get(name, name))) for name in flight_layout.HEALTH_FIELDS]


@jitable
def last_accepted_in_flight_state_s(before_s, memory, o_baro, n_baro):
    """When the C flight state (memory, barometer rows from o_baro) last accepted a measurement:
    the accelerometer's, the GPS's and each barometer's last accepted sample, and `before_s` (the
    sources' times outside it). FlightEstimator.last_measurement_s, and the compiled stretches'
    no-data rule (sim.compiled_periods), read it here."""
    latest = max(before_s, memory[O_SCALARS + ACC_LAST_ACCEPT], memory[O_SCALARS + GPS_LAST_ACCEPT])
    for b in range(n_baro):
        latest = max(latest, memory[o_baro + b * N_BARO + BARO_LAST_ACCEPT])
    return latest


def _set_health(src: SourceHealth, values) -> None:
    src.dropped, src.forced = bool(values[0]), bool(values[1])
    src.agreeing_in_row, src.rejected_in_row, src.rejected = int(values[2]), int(values[3]), int(values[4])


def _group(kind: str) -> str:
    return {"barometer": "height", "gps": "height", "accelerometer": "accel"}.get(kind, kind)


def _like(reference: np.ndarray, values: np.ndarray) -> np.ndarray:
    """values with the dtype of reference (object arrays of Counted stay counted)."""
    if reference.dtype == object:
        from estimator.flops import as_counted

        return as_counted(values)
    return np.asarray(values, dtype=float)


def _plain_run_end(
    per_step: list[list[Sample]], start: int, accel_id: str, gyro_id: str, column: dict, gps_id: str | None
) -> int:
    """The first step from `start` on that is not the compiled case: at most one accelerometer and one
    gyro sample first (either order; a fault may have dropped either), then at most one sample of
    each barometer in `column` (id -> column), in column order, then at most one of the GPS
    `gps_id`, and nothing else."""
    imu = {accel_id, gyro_id}
    gps_column = len(column)  # after every barometer
    stop = start
    for samples in per_step[start:]:
        lead = 0
        while lead < min(2, len(samples)) and samples[lead].sensor_id in imu:
            if lead == 1 and samples[1].sensor_id == samples[0].sensor_id:
                return stop  # two samples of one IMU sensor in a step
            lead += 1
        previous = -1
        for extra in samples[lead:]:
            j = gps_column if extra.sensor_id == gps_id else column.get(extra.sensor_id, -1)
            if j <= previous:
                return stop
            previous = j
        stop += 1
    return stop


class _ImuSamples(NamedTuple):
    """The samples of a run of compiled steps as the kernel takes them (row = step)."""

    accel: np.ndarray
    accel_t: np.ndarray
    gyro: np.ndarray
    gyro_t: np.ndarray
    baro: np.ndarray  # (steps, barometers, (pressure, temperature))
    baro_t: np.ndarray
    present: np.ndarray  # (steps, barometers): a sample of that barometer in that step
    gps: np.ndarray  # (steps, 6): CHANNEL_ORDER's GPS channels
    gps_t: np.ndarray  # NaN: no GPS fix in that step

    @classmethod
    def of(
        cls, run: list[list[Sample]], accel_id: str, gyro_id: str, column: dict, n_baro: int, gps_id: str | None
    ) -> _ImuSamples:
        """One row per step; a step without an accelerometer (gyro, GPS) sample has its time NaN."""
        accel, accel_t = np.zeros((len(run), 3)), np.full(len(run), math.nan)
        gyro, gyro_t = np.zeros((len(run), 3)), np.full(len(run), math.nan)
        baro, baro_t = np.zeros((len(run), n_baro, 2)), np.zeros((len(run), n_baro))
        present = np.zeros((len(run), n_baro), dtype=np.bool_)
        gps, gps_t = np.zeros((len(run), 6)), np.full(len(run), math.nan)
        for i, samples in enumerate(run):
            for b in samples:
                if b.sensor_id == accel_id:
                    accel[i], accel_t[i] = b.values, b.time_s
                elif b.sensor_id == gyro_id:
                    gyro[i], gyro_t[i] = b.values, b.time_s
                elif b.sensor_id == gps_id:
                    gps[i], gps_t[i] = b.values, b.time_s
                else:
                    j = column[b.sensor_id]
                    baro[i, j], baro_t[i, j], present[i, j] = b.values[:2], b.time_s, True
        return cls(
            accel,
            accel_t,
            gyro,
            gyro_t,
            baro,
            baro_t,
            present,
            gps,
            gps_t,
        )
