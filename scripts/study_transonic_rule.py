"""Study: when should the barometers be de-weighted near Mach 1? (issue 4, item 6)

The Tell suite's barometers carry a static-port error cp(Mach) * dynamic pressure (an assumed
curve sized to the +-50 m transonic excursions of the Hedy and Juno III logs). The estimator
de-weights barometers (variance x factor) while its own speed estimate is above
`baro_deweight_mach` times the speed of sound. This sweeps the threshold and the factor for the
default estimator over a few flights and seeds, and prints the altitude error from burnout to
apogee. Run: .venv/bin/python scripts/study_transonic_rule.py
"""

from __future__ import annotations

import itertools
import statistics

from estimator.presets import DEFAULT_ESTIMATOR, preset
from sim.estimation import estimate_metrics, run_estimator
from sim.model_files import DEFAULT_ROCKET, model_files
from sim.rocket import load_rocket
from sim.scenario import truth_scenario
from sim.sensors.sampling import sample_suite
from sim.sensors.suite import DEFAULT_SUITE, load_suite
from sim.truth import fly_truth
from sim.wind import Wind

THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.75, 10.0)  # 10: never de-weight
FACTORS = (400.0, 1e4)
WINDS = (0.0, 6.0)
SEEDS = (1, 2)


def main() -> None:
    rocket = load_rocket(DEFAULT_ROCKET)
    suite = load_suite(DEFAULT_SUITE)
    flights = []
    with model_files(rocket) as files:
        for wind in WINDS:
            scenario = truth_scenario(rocket, wind=Wind(speed_mps=wind, from_deg=90.0))
            flights.append(fly_truth(files.jsbsim_root, files.model_name, scenario, None))
    print(f"estimator {DEFAULT_ESTIMATOR}; flights: wind {WINDS} m/s x seeds {SEEDS}")
    print(f"{'mach':>6} {'factor':>8} {'alt_rms_m':>10} {'alt_max_m':>10} {'vel_rms_mps':>12}")
    for mach, factor in itertools.product(THRESHOLDS, FACTORS):
        if mach >= 10 and factor != FACTORS[0]:
            continue
        rms, worst, vel = [], [], []
        for record, seed in itertools.product(flights, SEEDS):
            samples = sample_suite(suite, record, seed)
            config = preset(
                DEFAULT_ESTIMATOR,
                pad_elevation_m=rocket.launch.elevation_m,
                baro_deweight_mach=mach,
                baro_deweight_factor=factor,
            )
            m = estimate_metrics(run_estimator(config, suite, samples, record), record)
            rms.append(m["alt_rms_error_m"])
            worst.append(m["alt_max_error_m"])
            vel.append(m["vel_rms_error_mps"])
        label = "never" if mach >= 10 else f"{mach:.2f}"
        print(f"{label:>6} {factor:8.0f} {statistics.mean(rms):10.2f} {max(worst):10.2f} {statistics.mean(vel):12.2f}")


if __name__ == "__main__":
    main()
