"""The same rocket file flown in RocketPy: an independent 6-DOF to cross-check tellsim's truth.

RocketPy (https://docs.rocketpy.org, MIT) is an optional dependency (`pip install -e .[crosscheck]`);
nothing in a flight imports this module. `rocketpy_flight` builds RocketPy's objects from a
`Rocket` (sim/rocket.py), an `Atmosphere` and a `Wind`, in RocketPy's nose-to-tail frame (lengths
from the nose tip, as in the rocket file):

- environment: the site; the day as a custom atmosphere (the same T(h) and p(h) tables,
  sim/atmosphere.py) and the same power-law wind profile;
- motor: a GenericMotor with the file's thrust curve, propellant and case masses at the motor's
  centre (`cg_m`), nozzle at `aft_end_m`; mass flow proportional to thrust, as in JSBSim;
- rocket: the airframe mass, CG and inertia, the Cd curve(s), and the same Barrowman components
  (nose, transitions as RocketPy tails, trapezoidal fins on their body radius); RocketPy computes
  its own normal force, CP and damping from them;
- airbrakes: the dCd(deployment, Mach) table added to the rocket's Cd, the deployment set by a
  brake policy at 100 Hz, without an actuator model;
- rail: RocketPy ends the rail phase when its *upper* button leaves the rail (`Flight.effective_1rl`);
  with `rail_button_aft_m` both buttons are put at that station so that it is the aft button, as
  in tellsim.

Known model differences (measured, see the README's cross-check table): RocketPy's gravity is
the constant g0 here while JSBSim's varies with latitude and height; RocketPy's CP and pitch
damping come from its own component models; it has no actuator lag.
"""

from __future__ import annotations

import math

import numpy as np

GRAVITY = None  # RocketPy: None is its latitude- and height-dependent model (WGS84 Somigliana)
ROCKETPY_NOSE_KIND = {"ogive": "tangent", "cone": "conical", "von_karman": "vonKarman", "parabolic": "parabolic"}


def _environment(rocket, atmosphere, wind):
    from rocketpy import Environment

    launch = rocket.launch
    env = Environment(
        gravity=GRAVITY, latitude=launch.latitude_deg, longitude=launch.longitude_deg, elevation=launch.elevation_m
    )
    heights = launch.elevation_m + np.linspace(0.0, 12000.0, 241)
    pressure = [(h, atmosphere.pressure_pa(h)) for h in heights]
    temperature = [(h, atmosphere.temperature_k(h)) for h in heights]
    north_east = [wind.velocity_ne_mps(h - launch.elevation_m) for h in heights]
    wind_u = [(h, ne[1]) for h, ne in zip(heights, north_east)]  # RocketPy: u east, v north
    wind_v = [(h, ne[0]) for h, ne in zip(heights, north_east)]
    env.set_atmospheric_model(
        type="custom_atmosphere", pressure=pressure, temperature=temperature, wind_u=wind_u, wind_v=wind_v
    )
    env.max_expected_height = launch.elevation_m + 12000.0
    return env


def _motor(rocket):
    from rocketpy import GenericMotor

    m = rocket.motor
    curve = m.curve
    return GenericMotor(
        thrust_source=np.column_stack([curve.time_s, curve.thrust_n]).tolist(),
        burn_time=curve.burn_time_s,
        chamber_radius=0.5 * m.diameter_m,
        chamber_height=m.length_m,
        chamber_position=0.0,
        propellant_initial_mass=m.propellant_mass_kg,
        nozzle_radius=0.35 * m.diameter_m,
        dry_mass=m.case_mass_kg,
        center_of_dry_mass_position=0.0,
        dry_inertia=(0.0, 0.0, 0.0),
        nozzle_position=m.aft_end_m - m.centre_m,
        coordinate_system_orientation="combustion_chamber_to_nozzle",
    )


def rocketpy_rocket(rocket, brake_policy=None, burnout_time_s: float | None = None):
    """RocketPy's Rocket from a tellsim Rocket; `brake_policy(t_s, events) -> deployment | None`
    sees the burnout event at `burnout_time_s` (default: the curve's end; pass tellsim's detected
    burnout to open the brakes at the same instant)."""
    from rocketpy import Rocket as RpRocket

    drag_off = list(zip(rocket.cd_mach, rocket.cd_power_off))
    drag_on = list(zip(rocket.cd_mach, rocket.cd_power_on)) if rocket.cd_power_on is not None else drag_off
    rp = RpRocket(
        radius=0.5 * rocket.diameter_m,
        mass=rocket.airframe_mass_kg,
        inertia=(rocket.airframe_iyy_kgm2, rocket.airframe_iyy_kgm2, rocket.airframe_ixx_kgm2),
        power_off_drag=drag_off,
        power_on_drag=drag_on,
        center_of_mass_without_motor=rocket.airframe_cg_m,
        coordinate_system_orientation="nose_to_tail",
    )
    rp.add_motor(_motor(rocket), position=rocket.motor.centre_m)
    rp.add_nose(length=rocket.nose_length_m, kind=ROCKETPY_NOSE_KIND[rocket.nose_shape], position=0.0)
    for t in rocket.transitions:
        rp.add_tail(
            top_radius=0.5 * t.fore_diameter_m,
            bottom_radius=0.5 * t.aft_diameter_m,
            length=t.length_m,
            position=t.position_m,
        )
    f = rocket.fins
    rp.add_trapezoidal_fins(
        n=f.count,
        root_chord=f.root_chord_m,
        tip_chord=f.tip_chord_m,
        span=f.span_m,
        position=f.root_leading_edge_m,
        sweep_length=f.sweep_m,
        radius=0.5 * (f.body_diameter_m or rocket.diameter_m),
    )
    if rocket.rail_button_aft_m is not None:
        rp.set_rail_buttons(
            upper_button_position=rocket.rail_button_aft_m - 1e-3, lower_button_position=rocket.rail_button_aft_m
        )
    if brake_policy is not None and rocket.has_airbrakes:
        brakes = rocket.airbrakes
        table = [
            [d, m, brakes.delta_cd[i][j]] for i, d in enumerate(brakes.deployment) for j, m in enumerate(brakes.mach)
        ]
        burnout_s = rocket.motor.curve.burn_time_s if burnout_time_s is None else burnout_time_s

        def controller(t_s, rate, state, history, observed, air_brakes):
            events = {"burnout_time_s": burnout_s} if t_s >= burnout_s else {}
            command = brake_policy(t_s, events)
            air_brakes.deployment_level = 0.0 if command is None else float(command)
            return t_s, air_brakes.deployment_level

        from rocketpy import Function

        curve = Function(table, inputs=["deployment", "mach"], outputs="delta_cd", interpolation="linear")
        rp.add_air_brakes(
            drag_coefficient_curve=curve,
            controller_function=controller,
            sampling_rate=100,
            clamp=True,
            initial_observed_variables=(0.0, 0.0),
            override_rocket_drag=False,
        )
    return rp


def rocketpy_flight(
    rocket, atmosphere, wind, brake_policy=None, rail_elevation_deg=None, burnout_time_s: float | None = None
) -> dict:
    """Fly to apogee in RocketPy; the figures tellsim's summary has, by the same names."""
    from rocketpy import Flight

    env = _environment(rocket, atmosphere, wind)
    launch = rocket.launch
    flight = Flight(
        rocket=rocketpy_rocket(rocket, brake_policy, burnout_time_s),
        environment=env,
        rail_length=rocket.rail_guided_travel_m if rocket.rail_button_aft_m is None else launch.rail_length_m,
        inclination=launch.rail_elevation_deg if rail_elevation_deg is None else rail_elevation_deg,
        heading=launch.rail_azimuth_deg,
        terminate_on_apogee=True,
    )
    return {
        "apogee_agl_m": float(flight.apogee - launch.elevation_m),
        "apogee_time_s": float(flight.apogee_time),
        "rail_exit_speed_mps": float(flight.out_of_rail_velocity),
        "max_mach": float(flight.max_mach_number),
        "apogee_east_m": float(flight.x(flight.apogee_time)),
        "apogee_north_m": float(flight.y(flight.apogee_time)),
        "burnout_time_s": float(rocket.motor.curve.burn_time_s),
        "pitch_from_vertical_at_apogee_deg": float(90.0 - flight.path_angle(flight.apogee_time))
        if math.isfinite(flight.path_angle(flight.apogee_time))
        else float("nan"),
    }
