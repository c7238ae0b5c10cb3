"""The co-simulation loop: JSBSim -> sensors -> estimator -> controller -> JSBSim's airbrake.

One loop for every mode:

| mode   | sensors | estimator | controller fed by | brakes                      |
|--------|---------|-----------|-------------------|-----------------------------|
| truth  | -       | -         | -                 | stowed (or a fixed policy)  |
| open   | yes     | yes       | -                 | stowed                      |
| closed | yes     | yes       | the estimate      | the controller's command    |
| oracle | yes     | yes       | the true state    | the controller's command    |

Time runs in controller periods (10 ms at 100 Hz): JSBSim steps through the period at 1 kHz
(TruthFlight.advance), applying every command whose delay has passed; then each sensor emits the
samples of the period from the truth rows (the same samples, bit for bit, as sampling the whole
record afterwards) and the estimator steps once per 1 ms with the samples that arrived, both in
sim.sensor_feed (one compiled call for the common period); at the period's end the flight
computer decides, and the command is queued with its computation delay (default one period).
Commands never act on the period that produced them.

A closed-loop or oracle flight with the predictive controller flies most of its periods in compiled
stretches (sim.compiled_periods: the same steps in the same order, many periods per call) and
comes back to the Python below for the periods that need it: the end of the noise plan (32 s:
past Tell's apogee), an estimator step the kernels do not take (two samples of one sensor in a
step), an observer (live telemetry); a magnetometer, which no estimator takes, is recorded
without (SensorFeed.finish). A clean flight is one stretch, lift-off included, and so is
one with faults (dropped, spiking, stuck, NaN or saturated samples are planned data in the bank).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from airbrake.aim import geometric_target_m
from airbrake.computer import STATE_CODES, AirbrakeComputer, no_data_holds_closed
from airbrake.controllers import ControllerConfig
from airbrake.model import AirModel, VehicleModel, normal_gravity
from airbrake.predictor import FlightState
from estimator.barometric import STD_P_PA
from estimator.config import EstimatorConfig
from estimator.flight import FlightEstimator
from sim.compiled_periods import CompiledPeriods
from sim.errors import TellsimError
from sim.estimation import EstimateRecord, EstimateRecorder, sensor_infos
from sim.sensor_feed import SensorFeed
from sim.sensors.sampling import sensor_rng
from sim.sensors.stream import SensorStream
from sim.sensors.suite import SensorSuite
from sim.truth import CommandQueue, TruthFlight, TruthRecord, TruthScenario, check_flew

MODES = ("truth", "open", "closed", "oracle")
PLAN_HORIZON_S = 32.0  # sensor noise first drawn this far after ignition (Tell reaches apogee at ~25 s)
REPLAN_MARGIN_S = 1.0  # planned on when the flight is this close to the horizon


@dataclass
class FlightComputerSetup:
    estimator: EstimatorConfig
    controller: ControllerConfig
    vehicle: VehicleModel
    latitude_deg: float
    elevation_m: float


@dataclass
class LoopResult:
    record: TruthRecord
    estimate: EstimateRecord | None
    control: dict[str, np.ndarray]  # time_s, command, predicted_apogee_m, state
    samples: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    faults: dict[str, list] = field(default_factory=dict)
    official: object | None = None  # sim.official_altimeter.OfficialReading, set by the caller
    # the flight computer's frame of the control record's heights: (p0_pa, t0_k, lapse_k_per_m,
    # pad_elevation_m) of its pad calibration and air model (the oracle's: the true air at the pad)
    air: tuple[float, float, float, float] | None = None
    descent: object | None = None  # sim.descent.Descent, set by the caller (sim.recovery)
    recovery: dict | None = None  # its figures (sim.recovery.fly_recovery)


@dataclass
class PeriodView:
    """What an observer (telemetry) sees at the end of each controller period. Read only."""

    t_s: float
    window: TruthRecord
    estimator: FlightEstimator
    emitted: dict[str, dict[str, np.ndarray]]
    command: float
    predicted_apogee_m: float
    control_state: str


TRUTH_RATE_HZ = 1000.0


def check_controller_rate(rate_hz: float, dt_s: float = 1.0 / TRUTH_RATE_HZ) -> int:
    """The truth steps per controller period; the rate must be the truth rate over a whole number
    (the loop decides at the end of whole periods: 1000, 500, 250, 200, 100, 50 ... Hz at 1 kHz)."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise TellsimError(f"controller rate must be a positive number of Hz, got {rate_hz}")
    steps = 1.0 / (rate_hz * dt_s)
    if steps < 1.0 - 1e-9 or abs(steps - round(steps)) > 1e-6 * steps:
        raise TellsimError(
            f"controller rate {rate_hz:g} Hz: the loop runs whole {dt_s * 1e3:g} ms truth steps, so "
            f"the rate must be {1.0 / dt_s:g} Hz divided by a whole number (e.g. 100, 200, 250, 500)"
        )
    return int(round(steps))


def oracle_target_m(controller: ControllerConfig, scenario: TruthScenario) -> float:
    """The oracle's geometric target: the height above the pad (of the CG) at which the true air
    has the pressure that reads the target on the official altimeter (airbrake.aim with the true
    atmosphere at the pad's CG, where the truth's altitude_agl_m is zero)."""
    atmosphere = scenario.atmosphere
    pad_m = scenario.launch.elevation_m + scenario.launch.pad_cg_height_m
    return geometric_target_m(
        controller.target_agl_m,
        controller.aim,
        atmosphere.pressure_pa(pad_m),
        atmosphere.temperature_k(pad_m),
        atmosphere.effective_lapse_rate_k_per_m,
        pad_m,
    )


def fly(
    jsbsim_root,
    model_name: str,
    scenario: TruthScenario,
    mode: str,
    suite: SensorSuite | None = None,
    seed: int = 1,
    computer: FlightComputerSetup | None = None,
    brake_policy=None,
    observer=None,
) -> LoopResult:
    """One flight. `observer(PeriodView)`, if given, is called after every controller period; it
    must not (and cannot, short of mutating the objects it is shown) change the flight."""
    if mode not in MODES:
        raise TellsimError(f"mode must be one of {', '.join(MODES)}; got {mode!r}")
    if mode != "truth" and (suite is None or computer is None):
        raise TellsimError(f"mode {mode} needs a sensor suite and a flight computer configuration")
    flight = TruthFlight(jsbsim_root, model_name, scenario)
    if mode == "truth":
        while not flight.finished:
            if brake_policy is None:
                flight.advance(1000)
                continue
            flight.step(brake_policy(flight.time_s, flight.events))
        return LoopResult(check_flew(flight.record()), None, {})

    dt = scenario.dt_s
    period_steps = check_controller_rate(computer.controller.rate_hz, dt)
    t_first = -scenario.pad_time_s
    t_last = scenario.max_time_s
    # The sensors' noise is drawn up front for PLAN_HORIZON_S, then planned on further if the flight
    # lasts longer (the same numbers: SensorStream.replanned); drawing it for max_time_s at once
    # cost more than the flight.
    horizon = min(t_last, PLAN_HORIZON_S)
    streams = {s.spec.id: SensorStream(s, sensor_rng(seed, s.spec.id), t_first + dt, horizon) for s in suite.sensors}
    infos = sensor_infos(suite)
    estimator = FlightEstimator(computer.estimator, infos)
    brakes = (
        AirbrakeComputer(computer.controller, computer.vehicle, computer.elevation_m)
        if mode in ("closed", "oracle")
        else None
    )
    if mode == "oracle":  # the oracle knows the day's air: it aims at the official reading exactly
        brakes.fixed_target_m = oracle_target_m(computer.controller, scenario)
    g_pad = normal_gravity(computer.latitude_deg, computer.elevation_m)

    n_max = int(round((scenario.pad_time_s + scenario.max_time_s) / dt)) + 2
    recorder = EstimateRecorder(estimator, [s.id for s in infos], n_max)
    feed = SensorFeed([streams[s.spec.id] for s in suite.sensors], infos, estimator, recorder, dt)
    control = {"time_s": [], "command": [], "predicted_apogee_m": [], "state": []}
    # (time_s, command) once its computation delay has passed; room for the commands one delay holds
    pending = CommandQueue(int(math.ceil(computer.controller.delay_s * computer.controller.rate_hz)) + 8)
    air_cache = {}  # the flight computer's AirModel by its pad calibration; the oracle's

    def decide(t_now: float, window: TruthRecord | None) -> None:
        """The period's decision from the estimate (or, for the oracle, the truth), queued with its delay."""
        if mode == "oracle":
            c = window.columns
            # the horizontal airspeed as sqrt(dn^2 + de^2), not math.hypot: compiled code gets the same bits
            dn = float(c["v_north_mps"][-1] - c["wind_north_mps"][-1])
            de = float(c["v_east_mps"][-1] - c["wind_east_mps"][-1])
            state = FlightState(
                float(c["altitude_agl_m"][-1]), float(-c["v_down_mps"][-1]), math.sqrt(dn * dn + de * de)
            )
            if "truth" not in air_cache:  # the oracle knows the true air at the pad, once
                first = flight.window(0).columns
                air_cache["truth"] = AirModel(
                    float(first["pressure_pa"][0]),
                    float(first["temperature_k"][0]),
                    scenario.atmosphere.lapse_rate_k_per_m,
                    g_pad,
                )
            air = air_cache["truth"]
            burnout = "burnout_time_s" in flight.events
        else:
            vz = estimator.velocity_mps
            pitch = min(abs(estimator.pitch_rad), math.radians(80.0))
            state = FlightState(estimator.altitude_m, vz, abs(vz) * math.tan(pitch))
            p0 = estimator.ground_pressure_pa
            air_key = (p0, estimator.ground_temperature_k)
            if air_key not in air_cache:  # the pad calibration: fixed from lift-off on
                air_cache[air_key] = AirModel(
                    p0 if p0 else STD_P_PA, estimator.ground_temperature_k, computer.estimator.lapse_rate_k_per_m, g_pad
                )
            air = air_cache[air_key]
            burnout = estimator.burnout_time_s is not None
        if mode != "oracle" and no_data_holds_closed(
            burnout, t_now, estimator.last_measurement_s, computer.controller.no_data_timeout_s
        ):
            decision = brakes.hold_closed()
        else:
            decision = brakes.decide(state, burnout, air)
        pending.append((t_now + computer.controller.delay_s, decision.command))
        control["time_s"].append(t_now)
        control["command"].append(decision.command)
        control["predicted_apogee_m"].append(decision.predicted_apogee_m)
        control["state"].append(STATE_CODES[decision.state])
        if observer is not None:
            observer(
                PeriodView(
                    t_now,
                    window,
                    estimator,
                    period_samples(),
                    decision.command,
                    decision.predicted_apogee_m,
                    decision.state,
                )
            )

    # many periods in one compiled call where nothing needs Python (sim.compiled_periods)
    stretches = None
    if mode in ("closed", "oracle") and observer is None and CompiledPeriods.enabled:
        stretches = CompiledPeriods.for_flight(
            flight,
            feed,
            estimator,
            recorder,
            brakes,
            computer,
            period_steps,
            g_pad,
            n_max // period_steps + 2,
            mode == "oracle",
        )
    period_samples = None
    while not flight.finished:
        if stretches is not None:
            stop = min(feed.next_other_time_s, horizon - REPLAN_MARGIN_S if horizon < t_last else math.inf)
            flown, partial = stretches.run(pending, control, stop)
            if partial is not None:
                feed.finish_period(partial.step_times, partial.starts, partial.done, {})
                decide(flight.time_s, flight.window(flight.rows - 1) if mode == "oracle" else None)
            if flown:
                continue
        first_row = flight.rows
        flight.advance(period_steps, pending if brakes is not None else None)
        if flight.time_s > horizon - REPLAN_MARGIN_S and horizon < t_last:
            horizon = min(t_last, 2.0 * horizon)
            feed.replan(
                [
                    stream.replanned(sensor_rng(seed, sid), horizon)
                    for sid, stream in zip((s.spec.id for s in suite.sensors), feed.streams)
                ]
            )
        rows = flight.rows_since(feed.rows_needed_from(first_row, flight.time_s))
        window, period_samples = feed.period(rows, first_row, need_window=observer is not None or mode == "oracle")
        t_now = flight.time_s
        if brakes is None:
            if observer is not None:
                observer(PeriodView(t_now, window, estimator, period_samples(), 0.0, float("nan"), "off"))
            continue
        decide(t_now, window)

    feed.finish(flight)
    record = check_flew(flight.record())
    estimate = recorder.record()
    samples = feed.samples()
    faults = {stream.sensor.spec.id: stream.faults for stream in feed.streams if stream.faults}
    control_arrays = {key: np.asarray(v, dtype=float) for key, v in control.items()}
    if mode == "oracle":
        atmosphere, pad_m = scenario.atmosphere, scenario.launch.elevation_m + scenario.launch.pad_cg_height_m
        air = (
            atmosphere.pressure_pa(pad_m),
            atmosphere.temperature_k(pad_m),
            atmosphere.effective_lapse_rate_k_per_m,
            pad_m,
        )
    else:
        p0 = estimator.ground_pressure_pa
        air = (
            p0 if p0 else math.nan,
            estimator.ground_temperature_k,
            computer.estimator.lapse_rate_k_per_m,
            computer.elevation_m,
        )
    return LoopResult(record, estimate, control_arrays, samples, faults, air=air)
