"""A closed-loop flight and the flights it is compared with (same wind, same seeds):

- the flight itself (`closed`: controller fed the estimate, or `oracle`: fed the truth);
- `unbraked`: the same rocket and air with the brakes stowed (what the airbrakes are worth);
- `oracle` (for a closed flight): the controller fed the true state (what estimation costs).

    points_lost_to_estimation = points_oracle - points
"""

from __future__ import annotations

import math

import numpy as np

from airbrake.aim import official_reading_m
from airbrake.computer import STATE_CODES
from airbrake.model import normal_gravity
from sim.actuator_metrics import actuator_metrics
from sim.estimation import estimate_metrics
from sim.flight_summary import truth_summary
from sim.loop import FlightComputerSetup, LoopResult, fly
from sim.mismatch import true_rocket
from sim.model_files import model_files
from sim.official_altimeter import official_reading
from sim.recovery import fly_recovery
from sim.rocket import Rocket
from sim.scoring import DEFAULT_SCORING, apogee_points, scored_apogee_m
from sim.sensors.suite import SensorSuite
from sim.truth import TruthScenario


def closed_loop_flights(
    rocket: Rocket,
    scenario: TruthScenario,
    suite: SensorSuite,
    seed: int,
    setup: FlightComputerSetup,
    mode: str = "closed",
    impulse_scale: float = 1.0,
    drag_scale: float = 1.0,
    compare: bool = True,
    observer=None,
    altimeter_product=None,
    ejection_transients: bool | None = None,
    drogue_works: bool = True,
    on_main_flight=None,
) -> dict[str, LoopResult]:
    """observer (telemetry) watches the main flight only. Each flight's official altimeter reading
    (sim.official_altimeter; `altimeter_product` and `ejection_transients` override the rocket
    file's) is in its LoopResult.official, on the same noise for all three flights.
    on_main_flight(result), if given, is called with the main flight complete (landed, read by
    its altimeter) before the twins fly: `fly` writes its files meanwhile."""
    truth_rocket = true_rocket(rocket, impulse_scale, drag_scale)
    results = {}

    def read_official(result: LoopResult) -> None:
        ejection = result.recovery["drogue_fire_s"] if result.recovery else None  # the main flight's drogue
        result.official = official_reading(
            result.record, rocket, scenario.atmosphere, seed, altimeter_product, ejection_transients, ejection
        )

    with model_files(truth_rocket) as files:
        main = results[mode] = fly(
            files.jsbsim_root, files.model_name, scenario, mode, suite, seed, setup, observer=observer
        )
        if rocket.recovery is not None:  # the main flight lands (sim.recovery), the twins stop at apogee
            gravity = normal_gravity(rocket.launch.latitude_deg, rocket.launch.elevation_m)
            main.descent, main.recovery = fly_recovery(main, rocket, scenario, gravity, drogue_works)
        read_official(main)
        if on_main_flight is not None:
            on_main_flight(main)
        if compare:
            results["unbraked"] = fly(files.jsbsim_root, files.model_name, scenario, "truth")
            if mode == "closed":
                results["oracle"] = fly(files.jsbsim_root, files.model_name, scenario, "oracle", suite, seed, setup)
    for result in results.values():
        if result is not main:
            read_official(result)
    return results


def predictor_errors(result: LoopResult) -> dict[str, float]:
    """Predicted apogee (at the current deployment) minus the true apogee, while controlling; and
    the official reading the flight computer predicts (airbrake.aim.official_reading_m in its own
    frame) minus the official altimeter's actual reading, at the first decision of the retract
    rule (brakes closed for the rest of the climb, time to apogee under a second: the flight
    computer's last word on what the judges will read)."""
    c = result.control
    true_apogee = float(np.max(result.record.columns["altitude_agl_m"]))
    active = (c["state"] == STATE_CODES["control"]) & np.isfinite(c["predicted_apogee_m"])
    if not active.any():
        return {}
    predicted = c["predicted_apogee_m"][active]
    err = predicted - true_apogee
    out = {"predictor_error_first_m": float(err[0]), "predictor_error_rms_m": float(np.sqrt(np.mean(err**2)))}
    retract = np.flatnonzero((c["state"] == STATE_CODES["retract"]) & np.isfinite(c["predicted_apogee_m"]))
    if len(retract) and result.official is not None and result.air is not None and all(map(math.isfinite, result.air)):
        official = official_reading_m(float(c["predicted_apogee_m"][retract[0]]), *result.air)
        out["official_prediction_error_at_retract_m"] = official - result.official.apogee_agl_m
    return out


def closed_loop_summary(
    results: dict[str, LoopResult], rocket: Rocket, mode: str, scoring: str = DEFAULT_SCORING
) -> dict:
    main = results[mode]
    summary = truth_summary(main.record, rocket, main.official, scoring)
    c = main.control
    summary["controller_max_command"] = float(np.max(c["command"])) if len(c["command"]) else 0.0
    deployed = c["time_s"][c["command"] > 0.01] if len(c["command"]) else np.array([])
    summary["brakes_first_open_s"] = float(deployed[0]) if len(deployed) else None
    summary["brakes_last_open_s"] = float(deployed[-1]) if len(deployed) else None
    summary.update(predictor_errors(main))
    summary.update(actuator_metrics(main.record, rocket))
    if main.recovery is not None:
        summary["recovery"] = main.recovery
        summary["points_counted"] = summary["points"] if main.recovery["recovered"] else 0.0
    if main.estimate is not None:
        metrics = estimate_metrics(main.estimate, main.record)
        summary["estimator_metrics"] = {k: (v if math.isfinite(v) else None) for k, v in metrics.items()}
        summary["estimator_events"] = main.estimate.events
        summary["estimator_sensors"] = main.estimate.health
    target = rocket.target_apogee_agl_m
    for name in ("unbraked", "oracle"):
        if name in results:
            apogee = float(np.max(results[name].record.columns["altitude_agl_m"]))
            official = results[name].official.apogee_agl_m
            summary[f"apogee_{name}_agl_m"] = apogee
            summary[f"apogee_{name}_official_agl_m"] = official
            summary[f"points_{name}"] = apogee_points(scored_apogee_m(apogee, official, scoring), target)
    if "oracle" in results:
        summary["points_lost_to_estimation"] = summary["points_oracle"] - summary["points"]
    if "unbraked" in results:
        summary["points_won_by_airbrakes"] = summary["points"] - summary["points_unbraked"]
    end_s = float(main.record.columns["time_s"][-1])
    happened = {sid: [f for f in fs if f.start_s <= end_s] for sid, fs in main.faults.items()}
    summary["faults"] = {sid: [f.summary() for f in fs] for sid, fs in happened.items() if fs}
    return summary
