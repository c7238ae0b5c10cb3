"""The numbers a team reads first after a flight, as written to summary.json."""

from __future__ import annotations

import numpy as np

from sim.rocket import Rocket
from sim.scoring import apogee_points
from sim.truth import TruthRecord

G0_MPS2 = 9.80665


def truth_summary(record: TruthRecord, rocket: Rocket) -> dict:
    c, ev = record.columns, record.events
    i = record.apogee_index
    apogee = float(c["altitude_agl_m"][i])
    target = rocket.target_apogee_agl_m
    flying = c["time_s"] >= 0
    return {
        "rocket": rocket.name,
        "target_agl_m": target,
        "apogee_agl_m": apogee,
        "apogee_error_m": apogee - target,
        "points": apogee_points(apogee, target),
        "apogee_time_s": float(c["time_s"][i]),
        "ignition_time_s": ev.get("ignition_time_s"),
        "rail_exit_time_s": ev.get("rail_exit_time_s"),
        "rail_exit_speed_mps": ev.get("rail_exit_speed_mps"),
        "burnout_time_s": ev.get("burnout_time_s"),
        "burnout_altitude_agl_m": record.at_event("altitude_agl_m", "burnout_time_s") if "burnout_time_s" in ev else None,
        "burnout_mass_kg": record.at_event("mass_kg", "burnout_time_s") if "burnout_time_s" in ev else None,
        "liftoff_mass_kg": float(c["mass_kg"][0]),
        "max_mach": float(np.max(c["mach"])),
        "max_speed_mps": float(np.max(c["airspeed_mps"])),
        "max_acceleration_g": float(np.max(c["specific_force_x_mps2"][flying]) / G0_MPS2),
        "pitch_from_vertical_at_apogee_deg": float(c["pitch_from_vertical_deg"][i]),
        "apogee_north_m": float(c["north_m"][i]),
        "apogee_east_m": float(c["east_m"][i]),
        "static_margin_liftoff_cal": rocket.static_margin_cal(rocket.motor.propellant_mass_kg),
        "static_margin_burnout_cal": rocket.static_margin_cal(0.0),
        "flight_steps": len(record),
        "dt_s": record.dt_s,
    }
