"""Benchmark: one closed-loop flight against JSBSim stepping the same model alone.

The closed loop is everything: JSBSim at 1 kHz, six sensors, the default estimator at 1 kHz, the
predictive controller at 100 Hz. Prints the wall time of each (median of N runs, same process,
same number of steps), the ratio, and where the loop's time goes (one profiled run):

    .venv/bin/python scripts/bench_closed_loop.py [--runs 5]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from airbrake.controllers import ControllerConfig  # noqa: E402
from estimator.presets import DEFAULT_ESTIMATOR, preset  # noqa: E402
from scripts.bench_truth import jsbsim_alone  # noqa: E402
from sim.flight_computer import vehicle_model  # noqa: E402
from sim.loop import FlightComputerSetup, fly  # noqa: E402
from sim.model_files import DEFAULT_ROCKET  # noqa: E402
from sim.rocket import load_rocket  # noqa: E402
from sim.scenario import truth_scenario  # noqa: E402
from sim.sensors.suite import DEFAULT_SUITE, load_suite  # noqa: E402


def closed_loop(rocket, suite, setup) -> tuple[float, int]:
    start = time.perf_counter()
    result = fly(REPO, "tell", truth_scenario(rocket), "closed", suite, 1, setup)
    return time.perf_counter() - start, len(result.record)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    rocket = load_rocket(DEFAULT_ROCKET)
    suite = load_suite(DEFAULT_SUITE)
    setup = FlightComputerSetup(preset(DEFAULT_ESTIMATOR, pad_elevation_m=rocket.launch.elevation_m),
                                ControllerConfig(target_agl_m=rocket.target_apogee_agl_m), vehicle_model(rocket),
                                rocket.launch.latitude_deg, rocket.launch.elevation_m)
    _, steps = closed_loop(rocket, suite, setup)   # warm-up; fixes the step count
    alone, loop = [], []
    for _ in range(args.runs):
        alone.append(jsbsim_alone(steps))
        loop.append(closed_loop(rocket, suite, setup)[0])
    t_alone, t_loop = statistics.median(alone), statistics.median(loop)
    print(f"steps per flight                {steps}")
    print(f"JSBSim stepping alone           {t_alone:8.3f} s  (median of {args.runs})")
    print(f"closed loop                     {t_loop:8.3f} s  (median of {args.runs})")
    print(f"cost ratio closed loop / JSBSim {t_loop / t_alone:8.1f}   (target <= 2)")
    profiler = cProfile.Profile()
    profiler.enable()
    closed_loop(rocket, suite, setup)
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = stats.total_tt
    print("\nshare of the loop's time (cumulative, one profiled run):")
    for label, (module, name) in (("estimator step", ("estimator/flight.py", "step")),
                                  ("sensor emission", ("stream.py", "emit")),
                                  ("truth window conversion", ("truth.py", "window")),
                                  ("controller", ("computer.py", "decide")),
                                  ("JSBSim step + recording", ("truth.py", "step"))):
        cum = sum(v[3] for k, v in stats.stats.items() if k[2] == name and k[0].endswith(module))
        print(f"  {label:26s} {100 * cum / total:5.1f} %")


if __name__ == "__main__":
    main()
