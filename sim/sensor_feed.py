"""The closed loop's sensor side of one controller period: truth rows -> samples -> estimator steps.

Each period, every sensor emits its samples with time up to now, and the estimator runs one step
per truth step with the samples that arrived (each at the first step at or after its time stamp).
Two ways, the same estimate to the bit:

- the common period: only the bank's sensors (sim.sensors.bank) have samples and each step has
  at most one sample of each (a fault may drop one): one compiled call (sim.sensor_feed_kernels.period_kernel)
  emits them and runs the compiled estimator steps on them (FlightEstimator.compiled_entry),
  with no Sample objects made;
- any other period (a sample of a sensor outside the bank that the estimator takes; a step the C
  does not take, e.g. one with two samples of one sensor; an estimator the compiled steps do not
  cover): the samples as
  estimator.samples.Sample lists per step, in the suite's sensor order, through
  EstimateRecorder.run (which compiles what it can).

tests/test_sensor_feed.py flies both ways over the same flight and requires the same estimate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from estimator.flight import FlightEstimator
from estimator.samples import Sample, SensorInfo
from sim.estimation import CHANNEL_ORDER, EstimateRecorder, add_samples
from sim.precompiled import kernels_of
from sim.sensors.bank import (
    M_EXISTS,
    MAX_CHANNELS,
    BankArrays,
    SensorBank,
    bank_takes,
    period_work,
)
from sim.sensors.stream import SensorStream
from sim.truth import TruthRecord, TruthRows

_kernels = kernels_of("sim.sensor_feed_kernels")  # period_kernel, for the periods Python flies

_ACCEL, _GYRO, _NOT_COMPILED, _GPS = -1, -2, -3, -4
_NO_ROLES = np.zeros(0, dtype=np.int64)
_NO_ROWS = np.zeros((0, MAX_CHANNELS), dtype=np.int64)


class EstimatorArrays(NamedTuple):
    """The compiled estimator steps' state besides x and P (FlightEstimator.compiled_entry): which
    steps (COMPILED_FLIGHT, COMPILED_PAD or 0, none), their memory and constants, and the log."""

    mode: int
    memory: np.ndarray
    constants: np.ndarray
    log: np.ndarray


def _history_rows(latencies_s: list[float], dt_s: float) -> int:
    return int(math.ceil(max(latencies_s, default=0.0) / dt_s)) + 3


class SensorFeed:
    """A flight's sensors (their SensorStreams, in the suite's order) feeding one estimator."""

    arrays_to_compiled_steps = True  # False: every period as Sample lists (the reference way)

    def __init__(
        self,
        streams: list[SensorStream],
        infos: list[SensorInfo],
        estimator: FlightEstimator,
        recorder: EstimateRecorder,
        dt_s: float,
    ):
        self.streams = streams
        self.infos = infos
        self.recorder = recorder
        # rows before a period's first that a window needs: the sensor's latency, plus the bracket
        # of the first sample and the accelerometer's backward difference
        in_bank = [bank_takes(s) for s in streams]  # the others: a magnetometer
        self.history_rows = _history_rows([s.sensor.spec.latency_s for s in streams], dt_s)
        self._bank_history_rows = _history_rows([s.sensor.spec.latency_s for s, b in zip(streams, in_bank) if b], dt_s)
        self.bank = SensorBank([s for s, b in zip(streams, in_bank) if b])
        self._slot = {}  # suite index -> bank index, for the bank's sensors
        for i, b in enumerate(in_bank):
            if b:
                self._slot[i] = len(self._slot)
        self._others = [i for i, b in enumerate(in_bank) if not b]
        # of those, the ones the estimator does not take (a magnetometer): only recorded, so a
        # stretch need not stop for them; emitted whenever Python next runs a period and at the end
        self._passive = {i for i in self._others if not estimator.takes(infos[i].id)}
        self._emitted_others: dict[int, list] = {i: [] for i in self._others}
        self._seen_rows = {i: 0 for i in self._others}  # flight rows when each last emitted
        self.estimator = estimator
        self._roles, self._channel_rows = self._compiled_layout(estimator)
        self._n_baro = len(estimator.compiled_baro_ids)
        n = estimator.model.n
        self._no_entry = (0, np.zeros(n), np.zeros((n, n)), np.zeros(1), np.zeros(1))  # typed stand-ins
        self._work = None  # the work memory of the periods Python flies (bank_arrays)

    def _compiled_layout(self, est: FlightEstimator) -> tuple[np.ndarray | None, np.ndarray | None]:
        """What each bank sensor is to the compiled steps (None: they cannot take this suite). The
        Python loop gets a step's samples in suite order and compiles the step only if the
        accelerometer and the gyro come first and the GPS after every barometer, so the arrays may
        stand in only when the suite lists the sensors so."""
        ids = est.compiled_imu_ids
        if ids is None:
            return None, None
        baro_column = {sid: j for j, sid in enumerate(est.compiled_baro_ids)}
        roles, rows = [], []
        imu_seen, gps_seen = 0, False
        for i, stream in enumerate(self.streams):
            sid, kind = stream.sensor.spec.id, stream.sensor.spec.kind
            if sid in ids:
                imu_seen += 1
            elif kind in ("barometer", "gps") and (imu_seen < 2 or gps_seen):
                return None, None
            gps_seen = gps_seen or kind == "gps"
            if i not in self._slot:
                continue
            if kind == "gps":
                role = _GPS if sid == est.compiled_gps_id else _NOT_COMPILED
            else:
                role = _ACCEL if sid == ids[0] else _GYRO if sid == ids[1] else baro_column.get(sid, _NOT_COMPILED)
            roles.append(role)
            names = [ch.name for ch in stream.sensor.spec.channels]
            order = [names.index(n) for n in CHANNEL_ORDER[kind]]
            rows.append(order + [0] * (MAX_CHANNELS - len(order)))
        return np.array(roles, dtype=np.int64), np.array(rows, dtype=np.int64).reshape(
            -1, MAX_CHANNELS
        )  # (0, MAX_CHANNELS) with no bank sensor

    def rows_needed_from(self, first_row: int, t_now: float) -> int:
        """The first truth row this period's sensors read, for a period whose steps start at
        first_row and end at t_now: the bank's history before first_row, and when a sensor outside
        the bank has a sample due, every row since it last emitted (so a GPS the bank does not
        take sees every row's acceleration) with its history."""
        start = first_row - self._bank_history_rows
        if self._next_other_due_s() <= t_now + 1e-9:
            due = [i for i in self._others if self.streams[i].next_time_s <= t_now + 1e-9]
            start = min(start, min(self._seen_rows[i] for i in due) - self.history_rows)
        return start

    def period(self, rows: TruthRows, first_row: int, need_window: bool) -> tuple[TruthRecord | None, dict]:
        """Emit the samples of the steps from first_row to now and run the estimator over them,
        from the truth rows the loop handed over (TruthFlight.rows_since(rows_needed_from(...))).
        Returns the truth window (None unless asked for) and a function giving this period's
        samples per sensor id (for an observer)."""
        steps = rows.rows - first_row
        t_now = rows.time_s
        other_out = self._emit_others(rows)
        entry = None
        if (
            self._roles is not None
            and self.arrays_to_compiled_steps
            and all(len(out["time_s"]) == 0 for i, out in other_out.items() if i not in self._passive)
        ):
            entry = self.estimator.compiled_entry()
        recorder = self.recorder
        mode, x, P, memory, constants = entry if entry is not None else self._no_entry
        columns, starts, done, x, P = _kernels.period_kernel(
            rows.columns,
            steps,
            t_now,
            rows.burnout_s,
            self.bank_arrays(steps, reuse=True),
            EstimatorArrays(mode, memory, constants, recorder.log),
            x,
            P,
            recorder.k,
            False,
        )
        starts = starts.copy()  # the work memory's, which the next period overwrites
        step_times = columns[0][len(columns[0]) - steps :]
        if done:
            self.estimator.compiled_exit(done, x, P, step_times)
            recorder.took_compiled(done)
        if done < steps:
            self.finish_period(step_times, starts, done, other_out)
        window = rows.record if need_window else None

        def period_samples() -> dict[str, dict[str, np.ndarray]]:
            return {self.infos[i].id: self._period_out(i, starts, other_out) for i in range(len(self.streams))}

        return window, period_samples

    def finish_period(self, step_times: np.ndarray, starts: np.ndarray, done: int, other_out: dict) -> None:
        """The period's steps from `done` on, which the compiled steps left, from Sample lists."""
        per_step = self._samples_per_step(step_times, starts, other_out)
        self.recorder.run(step_times[done:].tolist(), per_step[done:])

    def bank_arrays(self, steps: int, reuse: bool = False) -> BankArrays:
        """The bank's arrays and this feed's roles of its sensors, for the compiled sensor side, with
        work memory for periods of up to `steps` estimator steps: new, or with `reuse` the feed's
        own, kept for the periods Python flies one by one (a period's first samples, `starts`,
        stay in it only until the next period flown with it)."""
        bank, compiled = self.bank, self._roles is not None
        work = self._work if reuse else None
        if work is None or work.accel.shape[0] < steps:
            work = period_work(len(bank.ids), steps, self._n_baro)
            if reuse:
                self._work = work
        return BankArrays(
            bank.params,
            bank.ports,
            bank.memory,
            bank.next_index,
            bank.offsets,
            self._roles if compiled else _NO_ROLES,
            self._channel_rows if compiled else _NO_ROWS,
            self._n_baro,
            bank.faults,
            bank.spikes,
            bank.held,
            bank.fix,
            work,
        )

    @property
    def compiled_periods_possible(self) -> bool:
        """Whether the bank's samples may go to the compiled estimator steps (sim.compiled_periods)."""
        return self._roles is not None and self.arrays_to_compiled_steps

    @property
    def bank_history_rows(self) -> int:
        return self._bank_history_rows

    @property
    def next_other_time_s(self) -> float:
        """When the next sensor outside the bank that the estimator takes has a sample due (the
        compiled stretches stop there; a magnetometer, which it does not take, does not stop them)."""
        return self._next_other_due_s(taken_only=True)

    def _next_other_due_s(self, taken_only: bool = False) -> float:
        """When the next sample of a sensor outside the bank is due (of one the estimator takes)."""
        others = (i for i in self._others if not (taken_only and i in self._passive))
        return min((self.streams[i].next_time_s for i in others), default=math.inf)

    def finish(self, flight) -> None:
        """At the flight's end (flight: the TruthFlight): the samples still due of the sensors
        outside the bank (those the stretches flew past), from the rows since each last emitted."""
        if self._next_other_due_s() <= flight.time_s + 1e-9:
            self._emit_others(flight.rows_since(self.rows_needed_from(flight.rows, flight.time_s)))

    def replan(self, streams: list[SensorStream]) -> None:
        """Carry on with longer plans of the same streams (SensorStream.replanned, same order)."""
        old_bank = self.bank
        self.streams = streams
        self.bank = SensorBank([s for i, s in enumerate(streams) if i in self._slot])
        self.bank.next_index[:] = old_bank.next_index
        self.bank.held[:], self.bank.fix[:] = old_bank.held, old_bank.fix
        for s in range(len(self.bank.ids)):
            a, n = int(old_bank.offsets[s]), int(old_bank.next_index[s])
            b = int(self.bank.offsets[s])
            self.bank.out[:, b : b + n] = old_bank.out[:, a : a + n]
            self.bank.memory[M_EXISTS, b : b + n] = old_bank.memory[M_EXISTS, a : a + n]

    def _emit_others(self, rows: TruthRows) -> dict[int, dict[str, np.ndarray]]:
        """The other sensors that have a sample due by now, emitted from the rows handed over
        (rows_needed_from made them reach back to where each last emitted): {suite index: samples}."""
        t_now = rows.time_s
        if self._next_other_due_s() > t_now + 1e-9:
            return {}
        due = [i for i in self._others if self.streams[i].next_time_s <= t_now + 1e-9]
        out = {}
        for i in due:
            out[i] = self.streams[i].emit(rows.record, t_now)
            self._emitted_others[i].append(out[i])
            self._seen_rows[i] = rows.rows
        return out

    def _samples_per_step(self, step_times: np.ndarray, starts: np.ndarray, other_out: dict) -> list[list[Sample]]:
        per_step: list[list[Sample]] = [[] for _ in step_times]
        for i, info in enumerate(self.infos):
            if i in self._passive:
                continue  # not the estimator's (and they may reach back before this period)
            add_samples(per_step, step_times, info, self._period_out(i, starts, other_out))
        return per_step

    def _period_out(self, i: int, starts: np.ndarray, other_out: dict) -> dict[str, np.ndarray]:
        """Sensor i's samples of this period (SensorStream.emit's form)."""
        if i in self._slot:
            return self.bank.window(self._slot[i], int(starts[self._slot[i]]))
        if i in other_out:
            return other_out[i]
        return {name: np.empty(0) for name in ("time_s", *(ch.name for ch in self.streams[i].sensor.spec.channels))}

    def samples(self) -> dict[str, dict[str, np.ndarray]]:
        """Every sensor's samples of the flight, by id, in the suite's order."""
        bank = self.bank.samples()
        out = {}
        for i, info in enumerate(self.infos):
            if i in self._slot:
                out[info.id] = bank[info.id]
            else:
                parts = self._emitted_others[i]
                if parts:
                    out[info.id] = {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
        return out
