"""A sensor as the closed loop needs it: samples emitted window by window as the truth grows.

Everything random is drawn up front, when the stream is made, for every sample time the flight can
have (t_k = t_first + k / rate up to t_max): the per-flight bias, the drift, the white noise, one
coloured-noise sequence per flight phase (each sample takes the one of its phase), the GPS height
error and horizontal noise, the spikes. Emitting a window then only evaluates the ideal reading
from the truth rows at hand and adds the planned error, so

    stream.emit(whole record)  ==  emit(window 1) + emit(window 2) + ...

to the last bit, and `Sensor.sample(record, rng)` (open loop) is the one-window case. Everything
that depends on the flight is causal: faults from their start time (planned as data,
sim.sensors.fault_plan), "stuck" holds the last value emitted, the GPS has no fix while an
over-limit acceleration is less than `reacquire_s` old.
"""

from __future__ import annotations

import math

import numpy as np

from sim.precompiled import kernels_of
from sim.sensors.fault_plan import plan_faults
from sim.sensors.faults import Fault
from sim.truth import TruthRecord

kernels = kernels_of("sim.sensors.kernels")  # compiled (sim.precompiled)
_fault_kernels = kernels_of("sim.sensors.fault_plan_kernels")


class SensorStream:
    def __init__(self, sensor, rng: np.random.Generator, t_first_s: float, t_max_s: float):
        spec = sensor.spec
        self.sensor = sensor
        self.faults: list[Fault] = sensor.faults_for_flight(rng)  # first draw: faults depend on the seed
        n = int(math.floor((t_max_s - t_first_s) * spec.rate_hz + 1e-9)) + 1
        self.times = t_first_s + np.arange(n) / spec.rate_hz
        dt = 1.0 / spec.rate_hz
        # one generator per component, drawn in a fixed order: a longer plan (a later t_max) then
        # starts with the same numbers, so flights of different lengths share their noise.
        # The plan is kept as channels x samples arrays, so a window emits all channels at once:
        # error (bias, drift, white) and, per flight phase, the coloured noise (0 where a channel
        # has no model for that phase).
        self._error_rows = np.empty((len(spec.channels), n))
        coloured: dict[str, np.ndarray] = {}
        for i, ch in enumerate(spec.channels):
            bias_rng, walk_rng, white_rng = (_child(rng) for _ in range(3))
            e = self._error_rows[i]
            e[:] = ch.bias + (bias_rng.normal(0.0, ch.bias_std) if ch.bias_std > 0 else 0.0)
            if ch.bias_walk_per_rts > 0:
                e += np.cumsum(walk_rng.normal(0.0, ch.bias_walk_per_rts * math.sqrt(dt), n))
            if ch.white_std > 0:
                e += white_rng.normal(0.0, ch.white_std, n)
            for phase, model in ch.coloured.items():
                coloured.setdefault(phase, np.zeros((len(spec.channels), n)))[i] = _coloured(
                    model, self.times, _child(rng)
                )
        no_model = np.empty((0, n))
        self._coloured_by_phase = tuple(coloured.get(phase, no_model) for phase in ("pad", "boost", "coast"))
        self._range_min = np.array([ch.range_min for ch in spec.channels], dtype=float)
        self._range_max = np.array([ch.range_max for ch in spec.channels], dtype=float)
        self._quantised = np.array([ch.resolution > 0 for ch in spec.channels])
        self._resolution = np.array([ch.resolution for ch in spec.channels], dtype=float)
        spike_draws = []  # each spikes fault's uniform draw and sign per planned sample
        for f in self.faults:
            if f.kind == "spikes":
                draw_rng, sign_rng = _child(rng), _child(rng)
                spike_draws.append((draw_rng.random(n), sign_rng.choice([-1.0, 1.0], n)))
        self.fault_plan, self.spike_rows = plan_faults(self.faults, spike_draws, n)
        self.extra = sensor.plan_extra(self.times, _child(rng))  # kind-specific (GPS)
        self.next_index = 0
        self._names = ("time_s", *(ch.name for ch in spec.channels))
        self.held = np.full(len(spec.channels), np.nan)  # what "stuck" holds (sim.sensors.fault_plan)
        self.over_limit_times: list[float] = []
        self._rows_seen_until = -math.inf

    def replanned(self, rng: np.random.Generator, t_max_s: float) -> SensorStream:
        """This stream planned on to t_max_s: `rng` must be a fresh generator of the same seed
        (a longer plan starts with the same numbers), and what was emitted so far carries over."""
        longer = SensorStream(self.sensor, rng, float(self.times[0]), t_max_s)
        if len(longer.times) < len(self.times) or not np.array_equal(longer.times[: len(self.times)], self.times):
            raise ValueError("replanned() needs a later t_max_s and the stream's first sample time")
        longer.next_index = self.next_index
        longer.held = self.held.copy()
        longer.over_limit_times = list(self.over_limit_times)
        longer._rows_seen_until = self._rows_seen_until
        return longer

    @property
    def next_time_s(self) -> float:
        """Time of the next sample to emit (inf when the plan is used up)."""
        return float(self.times[self.next_index]) if self.next_index < len(self.times) else math.inf

    def emit(self, record: TruthRecord, t_until_s: float) -> dict[str, np.ndarray]:
        """Samples with time in (previous t_until, t_until_s], from truth rows covering them (and
        the sensor's latency before them)."""
        spec = self.sensor.spec
        self.sensor.observe_rows(self, record)
        start = self.next_index
        if start >= len(self.times) or self.times[start] > t_until_s + 1e-9:
            return {name: np.empty(0) for name in self._names}  # nothing due (most periods at low rates)
        stop = int(np.searchsorted(self.times, t_until_s + 1e-9, side="right"))
        self.next_index = max(stop, start)
        times = self.times[start:stop]
        out: dict[str, np.ndarray] = {"time_s": times}
        truth_times = np.clip(times - spec.latency_s, record.columns["time_s"][0], None)
        ideal = self.sensor.ideal_rows(record, truth_times, self.extra, slice(start, stop))
        y = kernels.add_planned_error(
            ideal,
            self._error_rows,
            start,
            truth_times,
            record.events.get("burnout_time_s", math.inf),
            tuple(self._coloured_by_phase),
            (self._range_min, self._range_max, self._quantised, self._resolution),
        )
        keep = self.sensor.valid_now(self, truth_times)
        if self.faults:
            exists = _fault_kernels.apply_fault_plan(
                times, y, start, self.fault_plan, self.spike_rows, self.held, self._range_max
            )
            keep = exists if keep is None else keep & exists
        for i, ch in enumerate(spec.channels):
            out[ch.name] = y[i]
        if keep is None:
            return out
        return {k: v[keep] for k, v in out.items()}


def _child(rng: np.random.Generator) -> np.random.Generator:
    return np.random.default_rng(rng.integers(2**63))


def _coloured(model, times: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """AR noise generated at the model's own rate over the span, interpolated to the sample times."""
    span = times[-1] - times[0] if len(times) else 0.0
    n = int(math.ceil(span * model.sample_rate_hz)) + 2
    noise = model.generate(n, rng)
    grid = times[0] + np.arange(n) / model.sample_rate_hz if len(times) else np.arange(n)
    return np.interp(times, grid, noise)
