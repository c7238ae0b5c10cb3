"""Shared fixtures: the Tell description and a cache of truth flights (each flight ~0.3 s)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.model_files import DEFAULT_ROCKET
from sim.rocket import load_rocket
from sim.scenario import truth_scenario
from sim.truth import brakes_from_burnout, fly_truth
from sim.wind import Wind

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def tell():
    return load_rocket(DEFAULT_ROCKET)


@pytest.fixture(scope="session")
def flights(tell):
    """fly(key) -> TruthRecord for a few named flights, each flown once per test session (ISA at
    the site unless the key says "mean_day": the campaign's mean launch day, fly's default)."""
    from sim.dispersions import day_atmosphere, load_dispersions

    mean_day = dict(atmosphere=day_atmosphere(*load_dispersions().mean_day(), tell.launch.elevation_m))
    cases = {
        "nominal": (dict(), None),
        "mean_day": (mean_day, None),
        "mean_day_full_brakes": (mean_day, brakes_from_burnout(1.0)),
        "vertical": (dict(rail_elevation_deg=90.0), None),
        "full_brakes": (dict(), brakes_from_burnout(1.0)),
        "crosswind_7": (dict(wind=Wind(speed_mps=7.0, from_deg=90.0, profile_exponent=0.0)), None),
        "headwind_5": (dict(wind=Wind(speed_mps=5.0, from_deg=0.0)), None),  # the default 1/7 power law
    }
    cache = {}

    def fly(key):
        if key not in cache:
            if key == "full_brakes_constant_rate":  # the actuator without its servo: a constant rate limit
                from dataclasses import replace

                from sim.model_files import model_files

                rocket = replace(tell, airbrakes=replace(tell.airbrakes, servo=None))
                with model_files(rocket) as files:
                    cache[key] = fly_truth(
                        files.jsbsim_root, files.model_name, truth_scenario(rocket), brakes_from_burnout(1.0)
                    )
                return cache[key]
            options, policy = cases[key]
            cache[key] = fly_truth(REPO, "tell", truth_scenario(tell, **options), policy)
        return cache[key]

    return fly


# The longest tests first: pytest-xdist hands tests out in collection order, and a 40 s test that
# starts last leaves the other worker idle at the end of the run (the durations of
# `pytest --durations=30`; a name that is no longer there is simply not moved).
LONG_FIRST = (
    "test_telemetry.py::test_mavproxy_records_the_flight_as_a_ground_station_would",
    "test_flight_code.py::test_tune_finds_a_better_target_for_a_badly_set_flight_code",
    "test_estimator.py::test_h_infinity_with_theta_zero_is_the_kalman_filter",
    "test_cli.py::test_estimators_table_has_the_issue_columns",
    "test_campaign.py::test_compare_flies_every_configuration_on_the_same_flights",
    "test_campaign.py::test_same_rows_serially_with_a_pool_and_with_dask",
    "test_cli.py::test_fly_open_with_estimator_writes_estimate_and_summary",
    "test_cli.py::test_open_mode_with_command_line_faults_writes_faulty_samples_and_plots",
    "test_estimator.py::test_nan_spikes_and_saturation_never_reach_the_state",
    "test_cli.py::test_print_config_flies_again_to_the_same_result",
)


def pytest_collection_modifyitems(config, items):
    def rank(item) -> int:
        name = item.nodeid.split("/")[-1].split("[")[0]
        return LONG_FIRST.index(name) if name in LONG_FIRST else len(LONG_FIRST)

    items.sort(key=rank)  # stable: every other test keeps its order
