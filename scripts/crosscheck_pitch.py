"""The pitch oscillation after rail exit, tellsim (JSBSim) against RocketPy, on the same rocket file.

    .venv/bin/pip install -e '.[crosscheck]'        # RocketPy, optional
    .venv/bin/python scripts/crosscheck_pitch.py

Tell in a 5 m/s headwind (1/7 power law), ISA at the site. Prints each full period of the pitch
rate over the first 3.2 s off the rail in both (zero crossing k to k + 2: the gravity turn's mean
pitch rate alternates the half periods), their ratio, RocketPy's lift slope and CP at the cycle's
Mach (tellsim's are constant: the rocket file's Barrowman values), and the apogee and early pitch
rate with RocketPy 1.13's nozzle gyration term as shipped (a quarter of the exit-plane value;
RocketPy PR #1188) and corrected. tests/test_truth_physics.py holds tellsim's periods to the
closed-form short-period mode.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def crossings(t, y):
    i = np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def rocketpy_flight(rocket, atmosphere, wind, nozzle_factor: float):
    """RocketPy's flight of the rocket file, its nozzle gyration's parallel-axis term scaled to
    `nozzle_factor` x (nozzle to dry-mass centre)^2 (RocketPy 1.13 ships 0.25)."""
    import rocketpy.rocket.rocket as rocket_module
    from rocketpy import Flight
    from rocketpy.mathutils.vector_matrix import Matrix

    import sim.rocketpy_twin as twin

    shipped = rocket_module.Rocket.evaluate_nozzle_gyration_tensor

    def scaled(self):
        shipped(self)
        s33 = 0.5 * self.motor.nozzle_radius**2
        s11 = 0.5 * s33 + nozzle_factor * self.nozzle_to_cdm**2
        self.nozzle_gyration_tensor = Matrix([[s11, 0, 0], [0, s11, 0], [0, 0, s33]])
        return self.nozzle_gyration_tensor

    rocket_module.Rocket.evaluate_nozzle_gyration_tensor = scaled
    try:
        launch = rocket.launch
        return Flight(
            rocket=twin.rocketpy_rocket(rocket),
            environment=twin._environment(rocket, atmosphere, wind),
            rail_length=rocket.rail_guided_travel_m if rocket.rail_button_aft_m is None else launch.rail_length_m,
            inclination=launch.rail_elevation_deg,
            heading=launch.rail_azimuth_deg,
            terminate_on_apogee=True,
        )
    finally:
        rocket_module.Rocket.evaluate_nozzle_gyration_tensor = shipped


def main() -> int:
    from sim.atmosphere import Atmosphere
    from sim.model_files import model_files
    from sim.rocket import load_rocket
    from sim.scenario import truth_scenario
    from sim.truth import fly_truth
    from sim.wind import Wind

    rocket = load_rocket(REPO / "aircraft/tell/rocket.toml")
    atmosphere, wind = Atmosphere.isa(rocket.launch.elevation_m), Wind(speed_mps=5.0, from_deg=0.0)
    with model_files(rocket) as files:
        record = fly_truth(
            files.jsbsim_root, files.model_name, truth_scenario(rocket, wind=wind, atmosphere=atmosphere)
        )
    c, t_exit = record.columns, record.events["rail_exit_time_s"]
    window = (c["time_s"] >= t_exit) & (c["time_s"] <= t_exit + 3.2)
    ours = crossings(c["time_s"][window], c["q_rad_s"][window])
    flights = {factor: rocketpy_flight(rocket, atmosphere, wind, factor) for factor in (0.25, 1.0)}
    theirs_flight = flights[0.25]
    te = theirs_flight.out_of_rail_time
    tt = np.linspace(te, te + 3.2, 6401)
    theirs = crossings(tt, np.array([theirs_flight.w1(x) for x in tt]))
    print(
        "cycle | tellsim period s | RocketPy period s | ratio | RocketPy Mach, CNa /rad, CP m (tellsim: CNa "
        f"{rocket.normal_force_slope_per_rad:.2f}, CP {rocket.cp_m:.3f})"
    )
    for k in range(min(len(ours), len(theirs)) - 2):
        mid = 0.5 * (theirs[k] + theirs[k + 2])
        mach = float(theirs_flight.mach_number(mid))
        cna = float(theirs_flight.rocket.total_lift_coeff_der(mach))
        cp = float(theirs_flight.rocket.cp_position(mach))
        ours_p, theirs_p = ours[k + 2] - ours[k], theirs[k + 2] - theirs[k]
        print(
            f"{k:5d} | {ours_p:16.4f} | {theirs_p:17.4f} | {theirs_p / ours_p:5.3f} | {mach:.2f}, {cna:.2f}, {cp:.3f}"
        )
    tellsim_apogee = float(c["altitude_agl_m"][record.apogee_index])
    print(f"apogee: tellsim {tellsim_apogee:.1f} m")
    for factor, flight in flights.items():
        rate = math.degrees(flight.w1(flight.out_of_rail_time + 0.2))
        apogee = flight.apogee - rocket.launch.elevation_m
        print(
            f"RocketPy, nozzle term {factor:g} x l^2: apogee {apogee:.1f} m, "
            f"pitch rate 0.2 s off the rail {rate:.2f} deg/s"
        )
    print(
        "tellsim pitch rate 0.2 s off the rail "
        f"{math.degrees(np.interp(t_exit + 0.2, c['time_s'], c['q_rad_s'])):.2f} deg/s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
