"""Scoring campaigns: many dispersed flights, on a process pool or a Dask cluster.

A campaign is a `CampaignSpec` (what to fly: rocket, sensors, flight computer, dispersions, seed)
and a set of flight indices. `fly_flight(spec, index)` is a pure function of the two: it draws
the flight's conditions (sim.dispersions), flies the closed loop (and, unless switched off, the
oracle twin on the same seeds), and returns one row. A flight that raises returns a row with
`status = failed` and the error, so one bad flight never stops a campaign.

`run_campaign` maps `fly_flight` over the indices with an executor (serial, a local process
pool, or Dask) and yields rows as they finish; the CLI appends each to DIR/flights.csv at once,
which is what makes `--resume` lose and repeat nothing.
"""

from __future__ import annotations

import csv
import functools
import math
import os
import signal
import sys
import time
import traceback
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.dispersions import DispersionConfig, draw_flight
from sim.errors import TellsimError
from sim.heap import keep_freed_memory

RECOVERY_KEYS = (
    "recovered",
    "recovery_problems",
    "drogue_fired_by",
    "drogue_after_apogee_s",
    "drogue_opening_speed_mps",
    "main_height_error_m",
    "drogue_peak_load_n",
    "main_peak_load_n",
    "landing_north_m",
    "landing_east_m",
    "drift_m",
    "descent_time_s",
)
ROW_KEYS = (
    "index",
    "status",
    "error",
    "wind_speed_mps",
    "wind_from_deg",
    "wind_exponent",
    "turbulence",
    "impulse_scale",
    "burn_time_scale",
    "mass_scale",
    "cg_shift_m",
    "drag_scale",
    "rail_elevation_deg",
    "rail_azimuth_deg",
    "servo_rate_scale",
    "servo_torque_scale",
    "servo_backlash",
    "launch_hour",
    "ground_temperature_k",
    "ground_pressure_anomaly_pa",
    "lapse_rate_k_per_m",
    "sensor_seed",
    "failures",
    "sensor_faults",
    "scoring",
    "apogee_agl_m",
    "apogee_official_agl_m",
    "apogee_error_m",
    "points",
    "points_official",
    "points_geometric",
    "apogee_oracle_agl_m",
    "apogee_oracle_official_agl_m",
    "points_oracle",
    "points_lost_to_estimation",
    "apogee_unbraked_agl_m",
    "apogee_unbraked_official_agl_m",
    "points_unbraked",
    "alt_rms_error_m",
    "alt_max_error_m",
    "vel_rms_error_mps",
    "official_prediction_error_at_retract_m",
    "brake_travel_strokes",
    "brake_reversals",
    "brake_time_at_rate_limit_s",
    "brake_peak_hinge_to_stall",
    "brake_stalled_s",
    RECOVERY_KEYS[0],  # recovered
    "points_counted",
    *RECOVERY_KEYS[1:],
    "wall_time_s",
)


@dataclass(frozen=True)
class CampaignSpec:
    rocket_path: str
    suite_path: str
    estimator: str
    estimator_config_path: str | None
    controller: str
    controller_rate_hz: float
    mach_limit: float
    dispersions: DispersionConfig
    seed: int
    mode: str = "closed"  # closed | truth (dispersed truth flights, brakes stowed)
    with_oracle: bool = True
    label: str = "default"
    kp_per_m: float = 0.01  # PID gains (controller "pid")
    ki_per_m_s: float = 0.002
    scoring: str = "official"  # sim.scoring; the flight computer aims at the same scale
    hold_deadband_m: float = 0.0  # the predictive controller's hold rules (ControllerConfig)
    hold_authority_m: float = 0.0
    altimeter: str | None = None  # the official altimeter product (None: the rocket file's)
    ejection_transients: bool | None = None
    flight_code: str | None = None  # a flight-code library (sim.flight_code) instead of tellsim's computer
    flight_code_config: str = ""
    flight_code_timeout_s: float = 120.0
    flight_code_source: str | None = None  # the .c file the library was built from (named in errors)

    @classmethod
    def default(cls, **changes) -> CampaignSpec:
        """Tell with the shipped sensor suite and dispersions, the default estimator and the predictive
        controller at 100 Hz, Mach limit 0.8, seed 1, and the spec's own defaults; `changes` replace any."""
        from sim.dispersions import load_dispersions
        from sim.paths import DEFAULT_ROCKET
        from sim.sensors.suite import DEFAULT_SUITE

        base = dict(
            rocket_path=str(DEFAULT_ROCKET),
            suite_path=str(DEFAULT_SUITE),
            estimator="ekf",
            estimator_config_path=None,
            controller="predictive",
            controller_rate_hz=100.0,
            mach_limit=0.8,
            dispersions=load_dispersions(),
            seed=1,
        )
        return cls(**{**base, **changes})


@functools.lru_cache(maxsize=8)
def _load(rocket_path: str, suite_path: str):
    from sim.rocket import load_rocket
    from sim.sensors.suite import load_suite

    return load_rocket(Path(rocket_path)), load_suite(Path(suite_path))


def fly_flight(spec: CampaignSpec, index: int) -> dict:
    """One dispersed flight -> one row (never raises: a failure is a row with its error)."""
    started = time.perf_counter()
    keep_freed_memory()  # a worker's later flights reuse the pages of its first (sim.heap)
    row = {key: "" for key in ROW_KEYS}
    row.update({"index": index, "status": "ok"})
    try:
        rocket, suite = _load(spec.rocket_path, spec.suite_path)
        params = draw_flight(spec.dispersions, spec.seed, index, tuple(s.spec.id for s in suite.sensors))
        row.update(params.row())
        row.update(_fly(spec, rocket, suite, params))
    except Exception as exc:  # noqa: BLE001 - a campaign records every failure and goes on
        row["status"] = "failed"
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")[:300]
        if not isinstance(exc, TellsimError):
            row["error"] += " @ " + traceback.format_exc(limit=-1).strip().splitlines()[-2].strip()[:120]
    row["wall_time_s"] = time.perf_counter() - started
    return row


def _fly(spec: CampaignSpec, rocket, suite, p) -> dict:
    from airbrake.model import normal_gravity
    from sim.actuator_metrics import actuator_metrics
    from sim.altimeter_products import load_product, product_path
    from sim.closed_loop import predictor_errors
    from sim.dispersions import day_atmosphere
    from sim.estimation import estimate_metrics
    from sim.flight_computer import estimator_configuration, flight_computer
    from sim.loop import fly
    from sim.mismatch import true_rocket
    from sim.model_files import model_files
    from sim.official_altimeter import official_reading
    from sim.recovery import fly_recovery
    from sim.scenario import truth_scenario
    from sim.scoring import apogee_points, scored_apogee_m
    from sim.sensors.faults import fault_text, parse_fault
    from sim.sensors.suite import with_faults
    from sim.wind import Wind

    truth = true_rocket(
        rocket,
        p.impulse_scale,
        p.drag_scale,
        p.burn_time_scale,
        p.mass_scale,
        p.cg_shift_m,
        p.servo_rate_scale,
        p.servo_torque_scale,
        p.servo_backlash,
    )
    atmosphere = day_atmosphere(
        p.ground_temperature_k, p.ground_pressure_anomaly_pa, p.lapse_rate_k_per_m, rocket.launch.elevation_m
    )
    scenario = truth_scenario(
        truth,
        wind=Wind(
            speed_mps=p.wind_speed_mps,
            from_deg=p.wind_from_deg,
            profile_exponent=p.wind_exponent,
            turbulence_severity=p.turbulence,
        ),
        atmosphere=atmosphere,
        rail_elevation_deg=p.rail_elevation_deg,
        rail_azimuth_deg=p.rail_azimuth_deg,
        turbulence_seed=p.sensor_seed % 100000 + 1,
    )
    faults = [parse_fault(f"{f.split('@')[0]}:dropout@{f.split('@')[1]}") for f in p.failures.split(";") if f]
    suite = with_faults(suite, faults)
    target = rocket.target_apogee_agl_m
    product = load_product(product_path(spec.altimeter)) if spec.altimeter else None

    def scored(result, ejection_s: float | None = None) -> tuple[float, float, float]:
        """(geometric apogee, official reading, the apogee the scoring takes)."""
        geometric = float(np.max(result.record.columns["altitude_agl_m"]))
        result.official = official_reading(
            result.record, rocket, atmosphere, p.sensor_seed, product, spec.ejection_transients, ejection_s
        )
        official = result.official.apogee_agl_m
        return geometric, official, scored_apogee_m(geometric, official, spec.scoring)

    out = {"scoring": spec.scoring}
    with model_files(truth) as files:
        if spec.mode == "truth":
            geometric, official, apogee = scored(fly(files.jsbsim_root, files.model_name, scenario, "truth"))
            return {
                **out,
                "apogee_agl_m": geometric,
                "apogee_official_agl_m": official,
                "apogee_error_m": apogee - target,
                "points": apogee_points(apogee, target),
                "points_official": apogee_points(official, target),
                "points_geometric": apogee_points(geometric, target),
                "apogee_unbraked_agl_m": geometric,
                "apogee_unbraked_official_agl_m": official,
                "points_unbraked": apogee_points(apogee, target),
            }
        estimator = estimator_configuration(
            spec.estimator,
            Path(spec.estimator_config_path) if spec.estimator_config_path else None,
            rocket.launch.elevation_m,
            spec.dispersions.mean_day()[2],
        )
        setup = flight_computer(
            rocket,
            estimator,
            kind=spec.controller,
            rate_hz=spec.controller_rate_hz,
            mach_limit=spec.mach_limit,
            kp_per_m=spec.kp_per_m,
            ki_per_m_s=spec.ki_per_m_s,
            hold_deadband_m=spec.hold_deadband_m,
            hold_authority_m=spec.hold_authority_m,
            aim=spec.scoring,
        )
        if spec.flight_code is not None:
            result = _fly_flight_code(spec, rocket, files, scenario, suite, p.sensor_seed)
        else:
            result = fly(files.jsbsim_root, files.model_name, scenario, "closed", suite, p.sensor_seed, setup)
        figures = None
        if rocket.recovery is not None:
            _, figures = fly_recovery(
                result, truth, scenario, normal_gravity(rocket.launch.latitude_deg, rocket.launch.elevation_m)
            )
            out.update({key: figures[key] for key in RECOVERY_KEYS})
        geometric, official, apogee = scored(result, figures["drogue_fire_s"] if figures else None)
        out.update(
            {
                "apogee_agl_m": geometric,
                "apogee_official_agl_m": official,
                "apogee_error_m": apogee - target,
                "points": apogee_points(apogee, target),
                "points_official": apogee_points(official, target),
                "points_geometric": apogee_points(geometric, target),
                "points_counted": (apogee_points(apogee, target) if figures is None or figures["recovered"] else 0.0),
                "sensor_faults": ";".join(
                    fault_text(sensor_id, fault)
                    for sensor_id, faults in result.faults.items()
                    for fault in faults
                    if fault.start_s <= result.record.columns["time_s"][-1]
                ),
            }
        )
        out.update(actuator_metrics(result.record, truth))
        if result.estimate is not None:
            metrics = estimate_metrics(result.estimate, result.record)
            out.update({k: metrics[k] for k in ("alt_rms_error_m", "alt_max_error_m", "vel_rms_error_mps")})
        out["official_prediction_error_at_retract_m"] = predictor_errors(result).get(
            "official_prediction_error_at_retract_m", ""
        )
        if spec.with_oracle:
            oracle = fly(files.jsbsim_root, files.model_name, scenario, "oracle", suite, p.sensor_seed, setup)
            geometric_o, official_o, apogee_o = scored(oracle)
            out.update(
                {
                    "apogee_oracle_agl_m": geometric_o,
                    "apogee_oracle_official_agl_m": official_o,
                    "points_oracle": apogee_points(apogee_o, target),
                    "points_lost_to_estimation": apogee_points(apogee_o, target) - out["points"],
                }
            )
    return out


def _fly_flight_code(spec: CampaignSpec, rocket, files, scenario, suite, seed: int):
    """The flight with the team's library as the flight computer (its own child process)."""
    from sim.flight_code import FlightCode, fly_flight_code, site_of

    code = FlightCode(
        Path(spec.flight_code),
        spec.flight_code_config,
        spec.flight_code_timeout_s,
        Path(spec.flight_code_source) if spec.flight_code_source else None,
    )
    return fly_flight_code(
        files.jsbsim_root,
        files.model_name,
        scenario,
        suite,
        seed,
        code,
        site_of(rocket, spec.controller_rate_hz),
        1.0 / spec.controller_rate_hz,
    )


def die_with_parent(parent_pid: int) -> None:
    """A pool worker's initializer: the kernel kills the worker when its parent dies (Linux
    PR_SET_PDEATHSIG), so a campaign killed with SIGKILL leaves no workers behind blocked on
    their queue (they did, for as long as the machine ran)."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os._exit(1)


def run_campaign(
    spec: CampaignSpec, indices: list[int], workers: int = 1, scheduler: str | None = None, dask_local: bool = False
) -> Iterator[dict]:
    """Rows as flights finish (not in index order when parallel)."""
    if scheduler or dask_local:
        yield from _run_dask(spec, indices, scheduler, workers if dask_local else None)
    elif workers <= 1:
        for index in indices:
            yield fly_flight(spec, index)
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=die_with_parent, initargs=(os.getpid(),)) as pool:
            futures = {pool.submit(fly_flight, spec, i): i for i in indices}
            for future in as_completed(futures):
                try:
                    yield future.result()
                except Exception as exc:  # noqa: BLE001 - a dead worker: record and go on
                    yield _failed_row(futures[future], f"worker died: {type(exc).__name__}: {exc}")


def _run_dask(spec: CampaignSpec, indices: list[int], address: str | None, local_workers: int | None):
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed
    except ImportError as exc:  # pragma: no cover - dask is a dependency
        raise TellsimError(f"Dask is not installed ({exc})") from None
    cluster = None
    try:
        if address:
            try:
                client = Client(address, timeout="10s")
            except OSError as exc:
                raise TellsimError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
        else:
            import signal

            # the workers start with Ctrl-C ignored (an ignored signal stays ignored in a child, and
            # Python then installs no KeyboardInterrupt of its own): Ctrl-C interrupts this process,
            # which closes the cluster, instead of printing a traceback from every worker
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                cluster = LocalCluster(
                    n_workers=max(1, local_workers or 2),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=50,
                )
            finally:
                signal.signal(signal.SIGINT, previous)
            client = Client(cluster)
        with client:
            futures = [
                client.submit(fly_flight, spec, i, pure=False, key=f"flight-{spec.label}-{spec.seed}-{i}")
                for i in indices
            ]
            index_of = {f.key: i for f, i in zip(futures, indices)}
            for future in dask_completed(futures):
                try:
                    yield future.result()
                except Exception as exc:  # noqa: BLE001
                    yield _failed_row(index_of[future.key], f"worker died: {type(exc).__name__}: {exc}")
    finally:
        if cluster is not None:
            cluster.close()


def _failed_row(index: int, error: str) -> dict:
    row = {key: "" for key in ROW_KEYS}
    row.update({"index": index, "status": "failed", "error": error[:300]})
    return row


# -- flights.csv -------------------------------------------------------------------------------
def read_rows(path: Path) -> list[dict]:
    if not Path(path).is_file():
        return []
    with Path(path).open(newline="") as handle:
        return list(csv.DictReader(handle))


def append_row(path: Path, row: dict) -> None:
    """Append one row (writing the header first if the file is new), flushed and fsync'ed; a file
    with other columns is refused and kept (`tellsim score` appends through its locked
    sim.campaign_store.CampaignDirectory)."""
    from sim.campaign_store import append_csv_row

    path = Path(path)
    if path.exists() and path.stat().st_size > 0:
        with path.open(newline="") as handle:
            header = next(csv.reader(handle), [])
        if header != list(ROW_KEYS):
            raise TellsimError(
                f"{path}: its columns are not this version's ({len(header)} against "
                f"{len(ROW_KEYS)}); fly into a new --out directory"
            )
    append_csv_row(path, ROW_KEYS, row, format_cell)


def format_cell(value):
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return value


def done_indices(path: Path) -> set[int]:
    return {int(r["index"]) for r in read_rows(path) if r.get("index", "").isdigit()}


def numeric(rows: list[dict], key: str) -> np.ndarray:
    values = []
    for r in rows:
        try:
            values.append(float(r[key]))
        except (KeyError, ValueError):
            values.append(np.nan)
    return np.asarray(values)
