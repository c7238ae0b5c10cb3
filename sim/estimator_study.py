"""`tellsim estimators`: every estimator on the same flights and samples, open loop, one table.

Scenarios are sensor faults added to the suite (same seed, so every estimator sees the same
samples): `nominal` (all sensors), `no_gps`, each single sensor failed at FAIL_TIME_S (mid-boost,
so the estimator must notice a sensor going away at speed), the worst pairs, and NaN, spikes,
stuck and bias faults that the estimator must reject.

The thesis's experiment of section 4.1 (`offset_experiment`): the accelerometer's offset at
x1, x2, x4, x6, x8 of a base value for the point mass and the offset model, mean and median of
the altitude error over the flight.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from estimator.errors import EstimatorConfigError
from estimator.presets import PRESETS, preset
from sim.errors import TellsimError
from sim.estimation import estimate_metrics, flops_per_step, run_estimator
from sim.sensors.faults import parse_fault
from sim.sensors.sampling import sample_suite
from sim.sensors.suite import SensorSuite, with_faults
from sim.truth import TruthRecord

FAIL_TIME_S = 2.0
BASE_OFFSET_MPS2 = 0.1  # ADXL357 0 g offset, about 1 sigma of its +-25 mg spread
OFFSET_FACTORS = (1, 2, 4, 6, 8)
TABLE_COLUMNS = (
    "estimator",
    "scenario",
    "flops_per_step",
    "flops_max_per_step",
    "alt_rms_error_m",
    "alt_max_error_m",
    "vel_rms_error_mps",
    "settling_time_s",
    "apogee_time_error_s",
    "alt_error_at_apogee_m",
)


def scenarios(suite: SensorSuite) -> dict[str, list[str]]:
    """Scenario name -> fault specs (SENSOR:KIND@T...), built from the suite's own sensor ids."""
    kinds = {s.spec.id: s.spec.kind for s in suite.sensors}
    baros = [i for i, k in kinds.items() if k == "barometer"]
    gps = [i for i, k in kinds.items() if k == "gps"]
    accel = [i for i, k in kinds.items() if k == "accelerometer"]
    t = FAIL_TIME_S
    out: dict[str, list[str]] = {"nominal": []}
    if gps:
        out["no_gps"] = [f"{g}:dropout@-1000" for g in gps]
    for sensor_id in kinds:
        if kinds[sensor_id] != "magnetometer":
            out[f"fail_{sensor_id}"] = [f"{sensor_id}:dropout@{t:g}"]
    pairs = []
    if gps and baros:
        pairs.append((gps[0], baros[0]))
    if len(baros) >= 2:
        pairs.append((baros[0], baros[1]))
    if accel and baros:
        pairs.append((accel[0], baros[0]))
    if accel and gps:
        pairs.append((accel[0], gps[0]))
    for a, b in pairs:
        out[f"fail_{a}_{b}"] = [f"{a}:dropout@{t:g}", f"{b}:dropout@{t:g}"]
    for sensor_id in baros[:1] + accel[:1]:
        out[f"nan_{sensor_id}"] = [f"{sensor_id}:nan@5"]
        size = 50.0 if kinds[sensor_id] == "accelerometer" else 500.0
        out[f"spikes_{sensor_id}"] = [f"{sensor_id}:spikes@1={size:g}"]
    if len(baros) >= 2:
        out[f"stuck_{baros[1]}"] = [f"{baros[1]}:stuck@5"]
        out[f"bias_{baros[-1]}"] = [f"{baros[-1]}:bias_step@6=200"]
    return out


@dataclass(frozen=True)
class StudyJob:
    estimator: str
    scenario: str
    faults: tuple[str, ...]
    seed: int
    pad_elevation_m: float
    with_flops: bool


def _run_job(job: StudyJob, suite: SensorSuite, record: TruthRecord) -> dict:
    faulty = with_faults(suite, [parse_fault(f) for f in job.faults])
    samples = sample_suite(faulty, record, job.seed)
    config = preset(job.estimator, pad_elevation_m=job.pad_elevation_m)
    est = run_estimator(config, faulty, samples, record)
    row = {"estimator": job.estimator, "scenario": job.scenario, "seed": job.seed}
    row.update(estimate_metrics(est, record))
    if job.with_flops:
        row["flops_per_step"], row["flops_max_per_step"] = flops_per_step(config, faulty, samples, record)
    return row


def _worker(args):
    job, suite, record = args
    return _run_job(job, suite, record)


def run_study(
    suite: SensorSuite,
    record: TruthRecord,
    estimators: list[str],
    scenario_names: list[str] | None,
    seeds: list[int],
    pad_elevation_m: float,
    workers: int = 1,
) -> list[dict]:
    """One row per (estimator, scenario), metrics averaged over seeds (flops from the nominal run)."""
    unknown = [e for e in estimators if e not in PRESETS]
    if unknown:
        raise TellsimError(f"unknown estimator {unknown[0]!r} (known: {', '.join(PRESETS)})")
    table = scenarios(suite)
    names = scenario_names or list(table)
    missing = [n for n in names if n not in table]
    if missing:
        raise TellsimError(f"unknown scenario {missing[0]!r} for suite {suite.name} (known: {', '.join(table)})")
    jobs = [
        StudyJob(e, n, tuple(table[n]), seed, pad_elevation_m, with_flops=(n == names[0] and seed == seeds[0]))
        for e in estimators
        for n in names
        for seed in seeds
    ]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            rows = list(pool.map(_worker, [(j, suite, record) for j in jobs], chunksize=2))
    else:
        rows = [_run_job(j, suite, record) for j in jobs]
    flops = {r["estimator"]: (r["flops_per_step"], r["flops_max_per_step"]) for r in rows if "flops_per_step" in r}
    out = []
    for e in estimators:
        for n in names:
            group = [r for r in rows if r["estimator"] == e and r["scenario"] == n]
            merged = {"estimator": e, "scenario": n}
            merged["flops_per_step"], merged["flops_max_per_step"] = flops[e]
            for key in TABLE_COLUMNS[4:]:
                values = np.array([r[key] for r in group], dtype=float)
                merged[key] = (
                    float(np.max(values)) if key in ("alt_max_error_m", "settling_time_s") else float(np.mean(values))
                )
            out.append(merged)
    return out


def offset_experiment(
    suite: SensorSuite,
    record: TruthRecord,
    pad_elevation_m: float,
    seed: int = 1,
    models: tuple[str, ...] = ("point_mass", "offset"),
    factors: tuple[float, ...] = OFFSET_FACTORS,
) -> list[dict]:
    """Thesis 4.1: accelerometer offset x1..x8 (`factors`) of BASE_OFFSET_MPS2 on every axis."""
    accel = [s for s in suite.sensors if s.spec.kind == "accelerometer"]
    if not accel:
        raise TellsimError(f"suite {suite.name} has no accelerometer for the offset experiment")
    rows = []
    for factor in factors:
        sensors = []
        for s in suite.sensors:
            if s.spec.kind == "accelerometer":
                channels = tuple(replace(ch, bias=factor * BASE_OFFSET_MPS2, bias_std=0.0) for ch in s.spec.channels)
                s = type(s)(replace(s.spec, channels=channels))
            sensors.append(s)
        shifted = SensorSuite(suite.name, suite.source, tuple(sensors))
        samples = sample_suite(shifted, record, seed)
        for name in models:
            est = run_estimator(preset(name, pad_elevation_m=pad_elevation_m), shifted, samples, record)
            t = est.columns["time_s"]
            flying = (t >= 0.0) & (t <= record.events["apogee_time_s"])
            err = np.abs(est.columns["h_m"] - np.interp(t, record.columns["time_s"], record.columns["altitude_agl_m"]))
            rows.append(
                {
                    "estimator": name,
                    "offset_factor": factor,
                    "offset_mps2": factor * BASE_OFFSET_MPS2,
                    "mean_error_m": float(np.mean(err[flying])),
                    "median_error_m": float(np.median(err[flying])),
                }
            )
    return rows


def markdown_table(rows: list[dict], columns: tuple[str, ...]) -> str:
    def fmt(v):
        if isinstance(v, float):
            if math.isnan(v):
                return "-"  # not measured
            if math.isinf(v):
                return "inf"
            return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
        return str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(r[c]) for c in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def check_estimators(names: list[str]) -> None:
    for n in names:
        try:
            preset(n)
        except EstimatorConfigError as exc:
            raise TellsimError(str(exc)) from None
