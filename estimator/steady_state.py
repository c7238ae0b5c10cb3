"""Steady-state gains for the cheapest filter (filter = "steady_state"), as AltOS does.

The covariance recursion does not depend on the data, only on the model, Q, R and which sensors
report at which step. So it is run once, before flight, on the sensors' nominal schedule (the
accelerometer every step, barometers and GPS at their rates): (P2) each step, (C1')-(C3') for
each sample due. After `settle_s` the recursion is periodic; the gain k of each source (and its
innovation variance s, for gating) is averaged over the last second, per flight phase.

For a single-rate system this is the solution of the discrete algebraic Riccati equation; the
test checks the recursion against scipy.linalg.solve_discrete_are.
"""

from __future__ import annotations

import math

import numpy as np

from estimator import barometric
from estimator.config import PHASES, EstimatorConfig
from estimator.cores import KalmanCore, Measurement
from estimator.models import MODELS
from estimator.samples import SensorInfo


def _nominal_measurements(config: EstimatorConfig, model, sensor: SensorInfo, phase: str) -> list[Measurement]:
    n = model.n
    rows = model.rows
    if sensor.kind == "accelerometer" and "accel" in rows:
        return [Measurement("linear", 0.0, config.r_std(phase, "accel_mps2") ** 2, rows["accel"], sensor.id)]
    if sensor.kind == "barometer":
        dpdh = 1.1 * barometric.G0  # rho g near the ground (Pa/m)
        r = (config.r_std(phase, "baro_pa") / dpdh) ** 2
        return [Measurement("linear", 0.0, r, rows["height"], sensor.id)]
    if sensor.kind == "gps":
        c_v = np.zeros(n)
        c_v[model.index("v")] = 1.0
        return [
            Measurement("linear", 0.0, config.r_std(phase, "gps_height_m") ** 2, rows["height"], sensor.id),
            Measurement("linear", 0.0, config.r_std(phase, "gps_vz_mps") ** 2, c_v, sensor.id + "_vz"),
        ]
    return []


def steady_state_gains(config: EstimatorConfig, sensors: list[SensorInfo], settle_s: float = 5.0) -> dict:
    """(set, phase, source id) -> (k, s, r): periodic steady-state gain, innovation variance and the
    measurement variance they assume, for
    the set "all" (every sensor) and "no_accel" (the accelerometer gone: the gains a flight
    computer switches to when it stops hearing from it)."""
    out = {}
    for label, subset in (("all", sensors), ("no_accel", [s for s in sensors if s.kind != "accelerometer"])):
        for (phase, source), value in _gains(config, subset, settle_s).items():
            out[(label, phase, source)] = value
    return out


def subset_gains(config: EstimatorConfig, sensors: list[SensorInfo], settle_s: float = 5.0) -> dict:
    """(phase, source id) -> (k, s, r) for the sensors that are working (a gain table per subset,
    as a flight computer would store one for each failure case it plans for)."""
    return _gains(config, sensors, settle_s)


def _gains(config: EstimatorConfig, sensors: list[SensorInfo], settle_s: float) -> dict:
    model = MODELS[config.model]()
    out = {}
    steps_per_s = int(round(1.0 / config.dt_s))
    for phase in PHASES:
        core = KalmanCore(model, config, np.zeros(model.n), np.eye(model.n))
        due = []
        for s in sensors:
            period = max(1, int(round(steps_per_s / s.rate_hz)))
            due.append((period, _nominal_measurements(config, model, s, phase)))
        if phase == "pad":
            for state in ("v", "a"):
                if state in model.states:
                    c = np.zeros(model.n)
                    c[model.index(state)] = 1.0
                    due.append((1, [Measurement("linear", 0.0, 0.01**2, c, f"zupt_{state}")]))
        total = int(math.ceil(settle_s * steps_per_s))
        sums: dict[str, list] = {}
        for i in range(total):
            core.predict(phase)
            for period, measurements in due:
                if i % period:
                    continue
                for m in measurements:
                    nu, s, token = core.innovation(m)
                    if i >= total - steps_per_s:
                        k = token[2] / s
                        entry = sums.setdefault(m.source, [0, np.zeros(model.n), 0.0, m.r])
                        entry[0] += 1
                        entry[1] += k
                        entry[2] += s
                    core.accept(token)
        for source, (count, k_sum, s_sum, r) in sums.items():
            out[(phase, source)] = (k_sum / count, s_sum / count, r)
    return out
