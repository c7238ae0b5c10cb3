"""Fly rocket files in tellsim (JSBSim) and in RocketPy from the same inputs and print the difference.

    .venv/bin/pip install -e '.[crosscheck]'        # RocketPy, optional
    .venv/bin/python scripts/crosscheck_rocketpy.py [--cases tell_calm,tell_wind_n,...]

Cases: Tell unbraked in calm air and in a 5 m/s wind (1/7 power law, 10 m reference) from three
directions (the rail points north); Tell with full brakes from burnout; the gallery rockets
(Camoes with its flown actuation) on their validation days without wind.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def cases():
    from sim.atmosphere import Atmosphere
    from sim.truth import brakes_from_burnout, load_brake_schedule
    from sim.wind import Wind

    tell = REPO / "aircraft/tell/rocket.toml"
    isa_tell = Atmosphere.isa(1401.0)
    camoes_day = Atmosphere(295.59, 100000.0, 0.0065, 107.0)
    juno_day = Atmosphere(304.0, 86170.0, 0.0098, 1480.0)
    schedule = load_brake_schedule(REPO / "sim/data/flights/camoes_2023/actuation.csv").policy()
    return {
        "tell_calm": (tell, isa_tell, Wind(), None),
        "tell_wind_from_n": (tell, isa_tell, Wind(speed_mps=5.0, from_deg=0.0), None),
        "tell_wind_from_e": (tell, isa_tell, Wind(speed_mps=5.0, from_deg=90.0), None),
        "tell_wind_from_s": (tell, isa_tell, Wind(speed_mps=5.0, from_deg=180.0), None),
        "tell_full_brakes": (tell, isa_tell, Wind(), brakes_from_burnout(1.0)),
        "camoes_2023_flown": (REPO / "aircraft/camoes_2023/rocket.toml", camoes_day, Wind(), schedule),
        "juno3_2023": (REPO / "aircraft/juno3_2023/rocket.toml", juno_day, Wind(), None),
        "ndrt_2020": (REPO / "aircraft/ndrt_2020/rocket.toml", Atmosphere.isa(206.0), Wind(), None),
    }


def fly_tellsim(rocket, atmosphere, wind, policy) -> dict:
    from sim.model_files import model_files
    from sim.scenario import truth_scenario
    from sim.truth import fly_truth

    with model_files(rocket) as files:
        record = fly_truth(
            files.jsbsim_root, files.model_name, truth_scenario(rocket, wind=wind, atmosphere=atmosphere), policy
        )
    c, i = record.columns, record.apogee_index
    return {
        "apogee_agl_m": float(c["altitude_agl_m"][i]),
        "apogee_time_s": float(c["time_s"][i]),
        "rail_exit_speed_mps": record.events["rail_exit_speed_mps"],
        "max_mach": float(c["mach"].max()),
        "apogee_east_m": float(c["east_m"][i]),
        "apogee_north_m": float(c["north_m"][i]),
        "burnout_time_s": record.events["burnout_time_s"],
    }


def ideal_actuator(rocket):
    """RocketPy sets the deployment it is told at once: compare the aerodynamics with a servo
    that does too (no torque limit, 100 /s, no lag)."""
    from dataclasses import replace

    return replace(
        rocket, airbrakes=replace(rocket.airbrakes, servo=None, rate_limit_per_s=100.0, lag_time_constant_s=0.0)
    )


def main() -> int:
    from sim.rocket import load_rocket
    from sim.rocketpy_twin import rocketpy_flight

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=None, help="comma-separated case names (default all)")
    parser.add_argument("--json", type=Path, default=None, help="also write the table as JSON")
    args = parser.parse_args()
    table = cases()
    names = args.cases.split(",") if args.cases else list(table)
    rows = []
    print(
        f"{'case':<20} {'tellsim m':>10} {'RocketPy m':>11} {'diff %':>7} {'t_apo s':>15} {'rail exit m/s':>15}"
        f" {'apogee east/north m (tellsim | RocketPy)':>44}"
    )
    for name in names:
        path, atmosphere, wind, policy = table[name]
        rocket = load_rocket(path)
        if policy is not None and rocket.has_airbrakes:
            rocket = ideal_actuator(rocket)
        ours = fly_tellsim(rocket, atmosphere, wind, policy)
        theirs = rocketpy_flight(rocket, atmosphere, wind, policy, burnout_time_s=ours["burnout_time_s"])
        diff = 100.0 * (ours["apogee_agl_m"] / theirs["apogee_agl_m"] - 1.0)
        rows.append({"case": name, "tellsim": ours, "rocketpy": theirs, "apogee_difference_percent": diff})
        print(
            f"{name:<20} {ours['apogee_agl_m']:10.1f} {theirs['apogee_agl_m']:11.1f} {diff:+7.2f} "
            f"{ours['apogee_time_s']:7.2f}|{theirs['apogee_time_s']:<7.2f} "
            f"{ours['rail_exit_speed_mps']:7.1f}|{theirs['rail_exit_speed_mps']:<7.1f} "
            f"{ours['apogee_east_m']:8.1f} {ours['apogee_north_m']:8.1f} | "
            f"{theirs['apogee_east_m']:8.1f} {theirs['apogee_north_m']:8.1f}"
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
