"""The flight computer's configuration as the world hands it over: its model of the rocket
(from the rocket description, optionally wrong on purpose) and the estimator's view of the air."""

from __future__ import annotations

from pathlib import Path

from airbrake.model import VehicleModel
from sim.errors import TellsimError
from sim.rocket import Rocket


def vehicle_model(rocket: Rocket, drag_scale: float = 1.0) -> VehicleModel:
    """drag_scale: the flight computer's drag relative to the rocket description's (1 = right)."""
    brakes = rocket.airbrakes
    return VehicleModel(
        mach=tuple(rocket.cd_mach),
        cd=tuple(drag_scale * c for c in rocket.cd_power_off),
        brake_deployment=tuple(brakes.deployment),
        brake_mach=tuple(brakes.mach),
        brake_delta_cd=tuple(tuple(drag_scale * c for c in row) for row in brakes.delta_cd),
        reference_area_m2=rocket.reference_area_m2,
        coast_mass_kg=rocket.burnout_mass_kg,
        rate_limit_per_s=brakes.rate_limit_per_s,
    )


def estimator_configuration(
    name: str | None, path: Path | None, pad_elevation_m: float, lapse_rate_k_per_m: float | None = None
):
    """The named preset (default: the project's default estimator) configured for its launch site
    (the pad's elevation and, if given, the lapse rate the team expects there: the campaign's
    mean launch day, DispersionConfig.mean_day), then a TOML file over it (its own lapse rate,
    if it sets one, wins)."""
    from dataclasses import replace

    from estimator.config import load_config
    from estimator.errors import EstimatorConfigError
    from estimator.presets import DEFAULT_ESTIMATOR, preset

    try:
        config = preset(name or DEFAULT_ESTIMATOR)
        if lapse_rate_k_per_m is not None:
            config = replace(config, lapse_rate_k_per_m=lapse_rate_k_per_m)
        if path is not None:
            config = load_config(path, base=config)
        return replace(config, pad_elevation_m=pad_elevation_m)
    except EstimatorConfigError as exc:
        raise TellsimError(str(exc)) from None


def site_lapse_rate_k_per_m(dispersions=None, isa: bool = False) -> float:
    """The lapse rate the flight computer is configured with: the mean launch day's of the
    dispersions (the default ones unless given), or the standard 0.0065 K/m for an ISA day."""
    from sim.dispersions import load_dispersions

    if isa:
        return 0.0065
    return (dispersions or load_dispersions()).mean_day()[2]


def check_flight_computer(config, suite) -> None:
    """The estimator can fly on this suite's sensors (a gyroscope for the attitude projection, ...):
    a clear error before any flight instead of one per flight."""
    from estimator.errors import EstimatorConfigError
    from estimator.flight import FlightEstimator
    from sim.estimation import sensor_infos

    try:
        FlightEstimator(config, sensor_infos(suite))
    except EstimatorConfigError as exc:
        raise TellsimError(f"estimator {config.name} on the sensor suite {suite.source}: {exc}") from None


def flight_computer(rocket: Rocket, estimator, **controller):
    """The flight computer of a closed-loop flight (sim.loop.FlightComputerSetup): `estimator` (an
    EstimatorConfig), the controller from ControllerConfig's fields in `controller` (its defaults
    otherwise; the delay one controller period unless given, the target the rocket file's), the
    vehicle model and the site. One builder for fly, score, tune and the tools; a bad controller
    value is a TellsimError."""
    from airbrake.controllers import ControllerConfig
    from sim.loop import FlightComputerSetup

    rate_hz = controller.pop("rate_hz", 100.0)
    delay_s = controller.pop("delay_s", None)
    try:
        config = ControllerConfig(
            rate_hz=rate_hz,
            delay_s=delay_s if delay_s is not None else 1.0 / rate_hz,
            target_agl_m=rocket.target_apogee_agl_m,
            **controller,
        )
    except (TypeError, ValueError) as exc:
        raise TellsimError(str(exc)) from None
    return FlightComputerSetup(
        estimator, config, vehicle_model(rocket), rocket.launch.latitude_deg, rocket.launch.elevation_m
    )


def default_flight():
    """Tell's default closed-loop flight as `tellsim fly` flies it with no options but the day (ISA
    lapse at the site's mean day): (rocket, scenario, suite, flight computer setup)."""
    from sim.model_files import DEFAULT_ROCKET
    from sim.rocket import load_rocket
    from sim.scenario import truth_scenario
    from sim.sensors.suite import DEFAULT_SUITE, load_suite

    rocket = load_rocket(DEFAULT_ROCKET)
    scenario = truth_scenario(rocket)
    suite = load_suite(DEFAULT_SUITE, truth_rate_hz=1.0 / scenario.dt_s)
    estimator = estimator_configuration(None, None, rocket.launch.elevation_m, site_lapse_rate_k_per_m())
    return rocket, scenario, suite, flight_computer(rocket, estimator)
