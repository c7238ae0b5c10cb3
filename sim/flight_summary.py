"""The numbers a team reads first after a flight, as written to summary.json."""

from __future__ import annotations

import numpy as np

from estimator.constants import G0_MPS2
from sim.rocket import Rocket
from sim.scoring import DEFAULT_SCORING, apogee_points, scored_apogee_m
from sim.truth import TruthRecord


def official_summary(official, geometric_m: float) -> dict:
    """The official altimeter's reading beside the geometric apogee (sim.official_altimeter)."""
    return {
        "apogee_official_agl_m": official.apogee_agl_m,
        "official_minus_geometric_m": official.apogee_agl_m - geometric_m,
        "official_to_geometric_ratio": official.apogee_agl_m / geometric_m if geometric_m > 0 else None,
        "official_altimeter": {
            "product": official.product,
            "apogee_time_s": official.apogee_time_s,
            "ground_pressure_pa": official.ground_pressure_pa,
            "ejection_transients": official.transients,
            "ejection_time_s": official.ejection_time_s,
        },
    }


def truth_summary(record: TruthRecord, rocket: Rocket, official, scoring: str = DEFAULT_SCORING) -> dict:
    """`official`: the flight's OfficialReading. `apogee_agl_m` is always the geometric apogee;
    `points` and `apogee_error_m` are of the apogee `scoring` takes (sim.scoring)."""
    c, ev = record.columns, record.events
    i = record.apogee_index
    apogee = float(c["altitude_agl_m"][i])
    scored = scored_apogee_m(apogee, official.apogee_agl_m, scoring)
    target = rocket.target_apogee_agl_m
    flying = c["time_s"] >= 0
    return {
        "rocket": rocket.name,
        "target_agl_m": target,
        "scoring": scoring,
        "apogee_agl_m": apogee,
        **official_summary(official, apogee),
        "scored_apogee_agl_m": scored,
        "apogee_error_m": scored - target,
        "points": apogee_points(scored, target),
        "points_official": apogee_points(official.apogee_agl_m, target),
        "points_geometric": apogee_points(apogee, target),
        "apogee_time_s": float(c["time_s"][i]),
        "ignition_time_s": ev.get("ignition_time_s"),
        "rail_exit_time_s": ev.get("rail_exit_time_s"),
        "rail_exit_speed_mps": ev.get("rail_exit_speed_mps"),
        "burnout_time_s": ev.get("burnout_time_s"),
        "burnout_altitude_agl_m": record.at_event("altitude_agl_m", "burnout_time_s")
        if "burnout_time_s" in ev
        else None,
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
        "jsbsim_stepping": record.jsbsim_stepping,
    }
