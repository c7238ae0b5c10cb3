"""Study: every fault kind on every sensor, in the boost and in the coast, flown closed loop.

For each (sensor, fault, when) the nominal flight is flown with that one fault and the apogee
error and points are printed, worst first. Sizes are a few times each sensor's noise, or what
the fault kind implies (stuck, NaN, full scale). Two workers by default:

    .venv/bin/python scripts/study_fault_sweep.py [--workers 2] [--sensors accel,gyro,...]

What a team reads from it: which single sensor failure the flight computer does not survive. It
found the saturated gyro (70 m of apogee, fixed by dropping samples at full scale).
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

KINDS = ("dropout", "stuck", "nan", "saturation", "bias_step", "spikes")
# fault value per sensor: bias steps and spike sizes, in the sensor's first channel's unit
SIZES = {"accel": 2.0, "gyro": 0.5, "baro1": 300.0, "baro2": 300.0, "baro3": 300.0, "gps": 50.0}
WHEN = {"boost": "1.5", "coast": "9-9.5"}


def fault_text(sensor: str, kind: str, when: str) -> str:
    text = f"{sensor}:{kind}@{WHEN[when]}"
    if kind in ("bias_step", "spikes"):
        text += f"={SIZES[sensor]:g}"
    return text


def fly_with(fault: str) -> tuple[str, float, float]:
    from airbrake.controllers import ControllerConfig
    from estimator.presets import DEFAULT_ESTIMATOR, preset
    from sim.closed_loop import closed_loop_flights
    from sim.flight_computer import vehicle_model
    from sim.loop import FlightComputerSetup
    from sim.model_files import DEFAULT_ROCKET
    from sim.rocket import load_rocket
    from sim.scenario import truth_scenario
    from sim.scoring import apogee_points
    from sim.sensors.faults import parse_fault
    from sim.sensors.suite import DEFAULT_SUITE, load_suite, with_faults

    rocket = load_rocket(DEFAULT_ROCKET)
    suite = with_faults(load_suite(DEFAULT_SUITE), [parse_fault(fault)] if fault else [])
    setup = FlightComputerSetup(
        preset(DEFAULT_ESTIMATOR, pad_elevation_m=rocket.launch.elevation_m),
        ControllerConfig(target_agl_m=rocket.target_apogee_agl_m),
        vehicle_model(rocket),
        rocket.launch.latitude_deg,
        rocket.launch.elevation_m,
    )
    result = closed_loop_flights(rocket, truth_scenario(rocket), suite, 1, setup, compare=False)["closed"]
    apogee = float(result.record.columns["altitude_agl_m"].max())
    return fault, apogee - rocket.target_apogee_agl_m, apogee_points(apogee, rocket.target_apogee_agl_m)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--sensors", default=",".join(SIZES))
    args = parser.parse_args()
    sensors = [s for s in args.sensors.split(",") if s]
    unknown = sorted(set(sensors) - set(SIZES))
    if unknown:
        parser.error(f"unknown sensor(s) {', '.join(unknown)}; known: {', '.join(SIZES)}")
    faults = [""] + [fault_text(s, k, w) for s in sensors for k in KINDS for w in WHEN]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(fly_with, faults))
    (_, nominal_error, nominal_points), rows = rows[0], rows[1:]
    print(f"nominal: apogee error {nominal_error:+.1f} m, {nominal_points:.1f} points\n")
    print(f"{'fault':28s} {'apogee error m':>15s} {'points':>7s} {'lost':>6s}")
    for fault, error, points in sorted(rows, key=lambda r: r[2]):
        print(f"{fault:28s} {error:+15.1f} {points:7.1f} {nominal_points - points:6.1f}")


if __name__ == "__main__":
    main()
