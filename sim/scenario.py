"""Building a truth scenario from a rocket description and the user's choices."""

from __future__ import annotations

from sim.atmosphere import Atmosphere
from sim.jsbsim_adapter import LaunchConditions
from sim.jsbsim_build import pad_cg_height_m
from sim.rocket import Rocket
from sim.truth import TruthScenario
from sim.wind import Wind


def launch_conditions(
    rocket: Rocket, rail_elevation_deg: float | None = None, rail_azimuth_deg: float | None = None
) -> LaunchConditions:
    """The rocket's launch site and rail, with optional rail elevation/azimuth overrides."""
    la = rocket.launch
    elevation = la.rail_elevation_deg if rail_elevation_deg is None else rail_elevation_deg
    return LaunchConditions(
        latitude_deg=la.latitude_deg,
        longitude_deg=la.longitude_deg,
        elevation_m=la.elevation_m,
        rail_length_m=rocket.rail_guided_travel_m,
        rail_elevation_deg=elevation,
        rail_azimuth_deg=la.rail_azimuth_deg if rail_azimuth_deg is None else rail_azimuth_deg,
        pad_cg_height_m=pad_cg_height_m(rocket, elevation),
    )


def truth_scenario(
    rocket: Rocket,
    *,
    wind: Wind | None = None,
    atmosphere: Atmosphere | None = None,
    rail_elevation_deg: float | None = None,
    rail_azimuth_deg: float | None = None,
    **options,
) -> TruthScenario:
    """Defaults: ISA at the site, no wind, the rocket's own rail."""
    launch = launch_conditions(rocket, rail_elevation_deg, rail_azimuth_deg)
    return TruthScenario(
        launch=launch,
        atmosphere=atmosphere if atmosphere is not None else Atmosphere.isa(launch.elevation_m),
        wind=wind if wind is not None else Wind(),
        **options,
    )
