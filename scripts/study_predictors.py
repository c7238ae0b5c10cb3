"""Study: how far off is each apogee predictor along the coast? (issue 5, item 2)

From the true state of JSBSim flights (brakes stowed, and brakes held fully open from burnout),
every second from burnout to apogee, both predictors' apogee minus JSBSim's apogee, with the
flight computer's own model (the rocket description) and the true pad air:
    .venv/bin/python scripts/study_predictors.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from airbrake.model import AirModel, normal_gravity  # noqa: E402
from airbrake.predictor import FlightState, apogee_closed_form, apogee_rk4  # noqa: E402
from sim.flight_computer import vehicle_model  # noqa: E402
from sim.model_files import DEFAULT_ROCKET  # noqa: E402
from sim.rocket import load_rocket  # noqa: E402
from sim.scenario import truth_scenario  # noqa: E402
from sim.truth import brakes_from_burnout, fly_truth  # noqa: E402
from sim.wind import Wind  # noqa: E402


def main() -> None:
    rocket = load_rocket(DEFAULT_ROCKET)
    vehicle = vehicle_model(rocket)
    g_pad = normal_gravity(rocket.launch.latitude_deg, rocket.launch.elevation_m)
    for label, deployment, wind in (
        ("stowed, calm", 0.0, 0.0),
        ("stowed, wind 6 m/s", 0.0, 6.0),
        ("full brakes, calm", 1.0, 0.0),
    ):
        policy = brakes_from_burnout(deployment) if deployment > 0 else None
        record = fly_truth(REPO, "tell", truth_scenario(rocket, wind=Wind(speed_mps=wind, from_deg=90.0)), policy)
        c = record.columns
        air = AirModel(float(c["pressure_pa"][0]), float(c["temperature_k"][0]), g_pad_mps2=g_pad)
        apogee = float(c["altitude_agl_m"].max())
        print(f"\n{label}: JSBSim apogee {apogee:.1f} m")
        print(f"{'t [s]':>6} {'rk4 [m]':>9} {'closed form [m]':>16}")
        start = record.events["burnout_time_s"] + (0.6 if deployment > 0 else 0.0)  # brakes need 0.5 s to open
        for ts in np.arange(start, record.events["apogee_time_s"] - 0.5, 2.0):
            i = int(np.argmin(np.abs(c["time_s"] - ts)))
            vh = np.hypot(c["v_north_mps"][i] - c["wind_north_mps"][i], c["v_east_mps"][i] - c["wind_east_mps"][i])
            state = FlightState(float(c["altitude_agl_m"][i]), float(-c["v_down_mps"][i]), float(vh))
            print(
                f"{ts:6.1f} {apogee_rk4(state, deployment, vehicle, air) - apogee:9.2f} "
                f"{apogee_closed_form(state, deployment, vehicle, air) - apogee:16.2f}"
            )


if __name__ == "__main__":
    main()
