"""Running a flight-computer estimator over a flight's sensor samples (open loop), and scoring it.

The world side of the boundary: it turns the suite's samples into what the flight computer sees
(estimator.samples.Sample, in arrival order per 1 ms step) and compares the estimate with truth.
The estimator never sees the truth record.

Errors are measured from burnout (truth) to apogee (truth), as the controller works there:
- alt_rms_error_m, alt_max_error_m: height estimate minus truth altitude_agl_m;
- vel_rms_error_mps: vertical speed estimate minus truth;
- settling_time_s: from burnout until |altitude error| < 2 m for good (inf if never);
- apogee_time_error_s: the estimator's apogee (vertical speed turning negative) minus truth's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimator.config import EstimatorConfig
from estimator.flight import FlightEstimator
from estimator.flight_layout import log_time_column, log_width
from estimator.samples import Sample, SensorInfo
from sim.sensors.models import CHANNEL_ORDER
from sim.sensors.suite import SensorSuite
from sim.truth import TruthRecord

PRECISION_M = 2.0


@dataclass(frozen=True)
class EstimateRecord:
    columns: dict[str, np.ndarray]  # time_s, each state and its variance, used_<sensor> (1 = used)
    states: tuple[str, ...]
    events: dict[str, float]
    health: dict[str, dict]


def sensor_infos(suite: SensorSuite) -> list[SensorInfo]:
    return [SensorInfo(s.spec.id, s.spec.kind, s.spec.rate_hz) for s in suite.sensors]


def add_samples(
    per_step: list[list[Sample]], step_times_s: np.ndarray, sensor: SensorInfo, data: dict[str, np.ndarray]
) -> None:
    """Each of one sensor's samples goes to the first step at or after its time stamp (samples after
    the last step are left out)."""
    t = data["time_s"]
    if len(t) == 0:
        return
    values = zip(*(data[n].tolist() for n in CHANNEL_ORDER[sensor.kind]))  # one tuple of floats per sample
    index = np.searchsorted(step_times_s, t - 1e-9)
    steps = len(per_step)
    sensor_id = sensor.id
    for i, tk, v in zip(index.tolist(), t.tolist(), values):
        if i < steps:
            per_step[i].append(Sample(sensor_id, tk, v))


def samples_per_step(
    step_times_s: np.ndarray, sensors: list[SensorInfo], samples: dict[str, dict[str, np.ndarray]]
) -> list[list[Sample]]:
    per_step: list[list[Sample]] = [[] for _ in step_times_s]
    for sensor in sensors:
        add_samples(per_step, step_times_s, sensor, samples[sensor.id])
    return per_step


class EstimateRecorder:
    """What the estimator holds after each 1 ms step (state, covariance diagonal, which sensors it
    used, innovation test ratios), into preallocated arrays; `record()` gives the EstimateRecord."""

    def __init__(self, est: FlightEstimator, sensor_ids: list[str], n_max: int):
        self.est = est
        n = est.model.n
        baro_ids = est.compiled_baro_ids
        # the compiled steps' log (estimator.flight_layout.log_width): most of what is recorded is its columns
        # every row is written whole before it counts (k): by the C steps, or by add(); so it need not
        # be zeroed (29 MB for a flight's n_max, most of it never reached)
        self.log = np.empty((n_max, log_width(n, len(baro_ids))))
        c_time = log_time_column(n, len(baro_ids))
        self.t = self.log[:, c_time]
        self.x, self.var = self.log[:, :n], self.log[:, n : 2 * n]
        # each sensor's used flags: the log's column where the compiled steps log it, else an
        # array of its own (zeros: the compiled steps never write it)
        in_log = {sid: 2 * n + 2 + j for j, sid in enumerate(baro_ids)}
        in_log.update({sid: c_time + 1 + j for j, sid in enumerate(est.compiled_imu_ids or ())})
        if est.compiled_gps_id is not None:
            in_log[est.compiled_gps_id] = c_time + 4
        self.used = {sid: self.log[:, in_log[sid]] if sid in in_log else np.zeros(n_max) for sid in sensor_ids}
        self.ratios = {
            "test_ratio_height": self.log[:, 2 * n + 1],
            "test_ratio_velocity": self.log[:, c_time + 3],
            "test_ratio_accel": self.log[:, 2 * n],
        }
        self.k = 0

    def add(self, t_s: float) -> None:
        est, k = self.est, self.k
        self.t[k] = t_s
        self.x[k] = est.x
        self.var[k] = est.P.diagonal()
        used_now = est.used_this_step
        for sid, flags in self.used.items():
            flags[k] = 1.0 if sid in used_now else 0.0
        for key, group in RATIO_COLUMNS.items():
            self.ratios[key][k] = est.innovation_ratio[group]
        self.k = k + 1

    def run(self, times: list[float], per_step: list[list[Sample]]) -> None:
        """est.step(t, samples) then add(t) for each step, the plain steps compiled in runs
        (FlightEstimator.imu_steps: the same estimate; `step` is its reference)."""
        est, i, n = self.est, 0, len(times)
        while i < n:
            done = est.imu_steps(times, per_step, i, self.log, self.k)
            if done:
                self.took_compiled(done)
                i += done
                continue
            est.step(times[i], per_step[i])
            self.add(times[i])
            i += 1

    def took_compiled(self, done: int) -> None:
        """After `done` compiled steps logged their rows (time, state, used flags, ratios) in `log`
        from row k on."""
        self.k += done

    def record(self) -> EstimateRecord:
        k = self.k
        return estimate_record(
            self.est,
            self.t[:k],
            self.x[:k],
            self.var[:k],
            {sid: f[:k] for sid, f in self.used.items()},
            {key: r[:k] for key, r in self.ratios.items()},
        )


def estimate_over(
    config: EstimatorConfig, sensors: list[SensorInfo], samples, step_times_s: np.ndarray, gains: dict | None = None
) -> EstimateRecord:
    """Run the estimator one step per entry of step_times_s (the flight computer's loop)."""
    t = np.asarray(step_times_s, dtype=float)
    per_step = samples_per_step(t, sensors, samples)
    est = FlightEstimator(config, sensors, gains=gains)
    recorder = EstimateRecorder(est, [s.id for s in sensors], len(t))
    recorder.run(t.tolist(), per_step)
    return recorder.record()


RATIO_COLUMNS = {"test_ratio_height": "height", "test_ratio_velocity": "velocity", "test_ratio_accel": "accel"}


def estimate_record(
    est: FlightEstimator,
    t: np.ndarray,
    x: np.ndarray,
    var: np.ndarray,
    used: dict[str, np.ndarray],
    ratios: dict[str, np.ndarray] | None = None,
) -> EstimateRecord:
    """The record of a finished estimator run: states, variances, used_<sensor>, events, health."""
    columns = {"time_s": t}
    for j, name in enumerate(est.model.states):
        columns[f"{name}{_UNITS[name]}"] = x[:, j]
    for j, name in enumerate(est.model.states):
        columns[f"{name}_var"] = var[:, j]
    for sid, flags in used.items():
        columns[f"used_{sid}"] = flags
    columns.update(ratios or {})
    events = {
        k: v
        for k, v in (
            ("launch_time_s", est.launch_time_s),
            ("burnout_time_s", est.burnout_time_s),
            ("apogee_time_s", est.apogee_time_s),
        )
        if v is not None
    }
    health = {
        sid: {"used": h.used, "rejected": h.rejected, "invalid": h.invalid, "dropped_at_end": h.dropped}
        for sid, h in est.health().items()
    }
    return EstimateRecord(columns, est.model.states, events, health)


def run_estimator(
    config: EstimatorConfig, suite: SensorSuite, samples, record: TruthRecord, gains: dict | None = None
) -> EstimateRecord:
    """The estimator at the truth's 1 kHz steps over a simulated flight's samples."""
    return estimate_over(config, sensor_infos(suite), samples, record.columns["time_s"], gains)


_UNITS = {"h": "_m", "v": "_mps", "a": "_mps2", "a_off": "_mps2", "p": "_pa", "phi": "_rad"}


def estimate_metrics(est: EstimateRecord, record: TruthRecord) -> dict[str, float]:
    c = record.columns
    t = est.columns["time_s"]
    burnout, apogee = record.events["burnout_time_s"], record.events["apogee_time_s"]
    window = (t >= burnout) & (t <= apogee)
    alt_err = est.columns["h_m"] - np.interp(t, c["time_s"], c["altitude_agl_m"])
    vel_err = est.columns["v_mps"] - np.interp(t, c["time_s"], -c["v_down_mps"])
    e, ev = alt_err[window], vel_err[window]
    bad = np.nonzero(np.abs(e) >= PRECISION_M)[0]
    if len(bad) == 0:
        settling = 0.0
    elif bad[-1] == len(e) - 1:
        settling = math.inf
    else:
        settling = float(t[window][bad[-1] + 1] - burnout)
    apogee_est = est.events.get("apogee_time_s")
    return {
        "alt_rms_error_m": float(np.sqrt(np.mean(e**2))),
        "alt_max_error_m": float(np.max(np.abs(e))),
        "vel_rms_error_mps": float(np.sqrt(np.mean(ev**2))),
        "vel_max_error_mps": float(np.max(np.abs(ev))),
        "settling_time_s": settling,
        "apogee_time_error_s": float(apogee_est - apogee) if apogee_est is not None else math.inf,
        "alt_error_at_apogee_m": float(np.interp(apogee, t, alt_err)),
    }


def flops_per_step(
    config: EstimatorConfig,
    suite: SensorSuite,
    samples,
    record: TruthRecord,
    gains: dict | None = None,
    window_s: float = 1.0,
) -> tuple[float, int]:
    """(mean, max) floating-point operations per 1 ms step, counted over `window_s` of coast just
    after burnout, where every sensor reports (GPS has its fix back) and the controller needs the
    estimate. The estimator is run normally up to there, then counted step by step."""
    from estimator.flops import count_step_flops

    t = record.columns["time_s"]
    per_step = samples_per_step(t, sensor_infos(suite), samples)
    est = FlightEstimator(config, sensor_infos(suite), gains=gains)
    start = record.events["burnout_time_s"] + 0.5
    i = 0
    while t[i] < start:
        est.step(float(t[i]), per_step[i])
        i += 1
    n = int(round(window_s / record.dt_s))
    counts = count_step_flops(est, [(float(t[j]), per_step[j]) for j in range(i, min(i + n, len(t)))])
    return float(np.mean(counts)), int(np.max(counts))
