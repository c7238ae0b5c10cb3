"""Build the C flight code and compile the flight kernels once, at install time (`./tellsim` runs
this after pip install).

The flight computer is C (estimator/c/, airbrake/c/): the first import of its calls builds it with the
machine's C compiler into .flight_code_cache/ (about a second; estimator.c_library).

The JIT compiler compiles a kernel the first time it runs and caches it on disk (the kernel cache at
the repository root); on a fresh clone that made the first `tellsim fly` spend over a minute
compiling before a newcomer saw anything. Flying one closed-loop flight with its descent and one
truth flight here compiles what `fly`, `score` and the tests use, so the first `fly` after the
install runs warm.

    python -m sim.warm_up
"""

from __future__ import annotations


def warm_up() -> None:
    from estimator import c_library

    c_library.load()  # the C flight code first: a missing compiler is said before anything else
    from airbrake.controllers import ControllerConfig
    from sim.closed_loop import closed_loop_flights
    from sim.flight_computer import estimator_configuration, site_lapse_rate_k_per_m, vehicle_model
    from sim.loop import FlightComputerSetup
    from sim.model_files import DEFAULT_ROCKET, model_files
    from sim.rocket import load_rocket
    from sim.scenario import truth_scenario
    from sim.sensors.suite import DEFAULT_SUITE, load_suite
    from sim.truth import fly_truth

    rocket = load_rocket(DEFAULT_ROCKET)
    scenario = truth_scenario(rocket)
    suite = load_suite(DEFAULT_SUITE, truth_rate_hz=1.0 / scenario.dt_s)
    estimator = estimator_configuration(None, None, rocket.launch.elevation_m, site_lapse_rate_k_per_m())
    setup = FlightComputerSetup(
        estimator,
        ControllerConfig(target_agl_m=rocket.target_apogee_agl_m),
        vehicle_model(rocket),
        rocket.launch.latitude_deg,
        rocket.launch.elevation_m,
    )
    closed_loop_flights(rocket, scenario, suite, 1, setup, "closed", compare=False)
    with model_files(rocket) as files:
        fly_truth(files.jsbsim_root, files.model_name, scenario)


if __name__ == "__main__":
    warm_up()
