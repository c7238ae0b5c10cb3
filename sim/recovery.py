"""Recovery: the rocket file's parachutes, the flight computer's deployment decisions, and whether
the flight counts as recovered.

The competition asks a rocket to reach its apogee *and return safely* (the thesis, 1.1).

- The drogue fires at the flight computer's apogee detection, when its barometers confirm it (a
  barometer sample accepted within BARO_CONFIRM_S before it, as COTS flight computers fire on the
  barometer). When the record ends before the detection (the truth stops at apogee), the detection
  is where the estimate's vertical speed, falling at g in the coast, crosses zero:
  t_end + v_est / g. Without barometers it fires on its backup timer, `drogue_backup_s` after
  lift-off.
- The main fires where the flight computer's barometric height (its own model: pad calibration,
  assumed lapse rate) reaches `main_deploy_agl_m`; that height is converted here to the true
  height the barometers give it on this day. Without barometers it fires `main_backup_s` after
  the drogue.
- Recovered: the drogue opened at no more than its `max_opening_speed_mps` of air speed, the main
  fired above `main_min_agl_m` at no more than its own limit, and the rocket landed within
  `range_radius_m` of the pad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimator.constants import G0_MPS2 as G0
from sim.config_reader import Section

BARO_CONFIRM_S = 0.5


@dataclass(frozen=True)
class Canopy:
    cd_s_m2: float  # drag coefficient x area, m^2
    inflation_s: float  # from firing to full CdS, linear
    max_opening_speed_mps: float  # design limit of the air speed when it fires


@dataclass(frozen=True)
class Recovery:
    drogue: Canopy
    main: Canopy
    main_deploy_agl_m: float
    main_min_agl_m: float
    drogue_backup_s: float  # after lift-off
    main_backup_s: float  # after the drogue
    range_radius_m: float
    body_cd_s_m2: float | None = None  # the tumbling rocket's own drag; None: its Cd at Mach 0.1 x area


def read_recovery(doc: Section) -> Recovery | None:
    """[recovery] of a rocket file (optional: without it a flight ends at apogee, as before)."""
    if not doc.has("recovery"):
        return None
    r = doc.section("recovery")

    def canopy(name: str) -> Canopy:
        c = r.section(name)
        out = Canopy(
            cd_s_m2=c.number("cd_s_m2", positive=True, maximum=500.0),
            inflation_s=c.number("inflation_s", positive=True, maximum=10.0),
            max_opening_speed_mps=c.number("max_opening_speed_mps", positive=True, maximum=1000.0),
        )
        c.finish()
        return out

    recovery = Recovery(
        drogue=canopy("drogue"),
        main=canopy("main"),
        main_deploy_agl_m=r.number("main_deploy_agl_m", positive=True, maximum=5000.0),
        main_min_agl_m=r.number("main_min_agl_m", minimum=0.0, maximum=5000.0),
        drogue_backup_s=r.number("drogue_backup_s", positive=True, maximum=600.0),
        main_backup_s=r.number("main_backup_s", positive=True, maximum=1200.0),
        range_radius_m=r.number("range_radius_m", positive=True, maximum=1e6),
        body_cd_s_m2=r.optional_number("body_cd_s_m2", positive=True, maximum=10.0),
    )
    if recovery.main_min_agl_m >= recovery.main_deploy_agl_m:
        raise r.error("main_min_agl_m", f"must be below main_deploy_agl_m ({recovery.main_deploy_agl_m:g} m)")
    if recovery.main.cd_s_m2 <= recovery.drogue.cd_s_m2:
        raise r.error("main", "cd_s_m2 must be larger than the drogue's (the main slows the rocket further)")
    r.finish()
    return recovery


def drogue_fire_time_s(result, recovery: Recovery) -> tuple[float, str]:
    """(time, why) the flight computer fires the drogue (module docstring); a truth-only flight
    (no estimate) fires at its true apogee, as an ideal altimeter would."""
    record, estimate = result.record, result.estimate
    if estimate is None:
        return float(record.events["apogee_time_s"]), "true apogee (no flight computer)"
    cols = estimate.columns
    t = cols["time_s"]
    baro = [k for k in cols if k.startswith("used_") and "baro" in k]
    launch = estimate.events.get("launch_time_s")
    if launch is None:  # its timers start at lift-off: nothing fires, the rocket falls
        return math.inf, "nothing (the flight computer never saw the lift-off)"

    def baro_confirms(at_s: float) -> bool:
        window = (t > at_s - BARO_CONFIRM_S) & (t <= at_s + 1e-9)
        return any(np.any(cols[k][window] > 0) for k in baro)

    apogee = estimate.events.get("apogee_time_s")
    if apogee is not None and baro_confirms(apogee):
        return float(apogee), "apogee detected"
    if apogee is None and baro_confirms(float(t[-1])):
        v_end = float(cols["v_mps"][-1])
        return float(t[-1]) + max(v_end, 0.0) / G0, "apogee detected (speed crossing zero after the record)"
    return float(launch) + recovery.drogue_backup_s, "backup timer (no barometer confirms the apogee)"


def main_fire_height_m(result, recovery: Recovery, atmosphere) -> tuple[float, str]:
    """(true height above the pad, why) where the flight computer's barometric height reads the
    main's deploy altitude; -inf when it has no barometers (then the main's timer fires it)."""
    from estimator import barometric

    if result.estimate is None:
        return recovery.main_deploy_agl_m, "true height (no flight computer)"
    cols = result.estimate.columns
    t = cols["time_s"]
    window = t > t[-1] - BARO_CONFIRM_S
    if not any(np.any(cols[k][window] > 0) for k in cols if k.startswith("used_") and "baro" in k):
        return -math.inf, "backup timer (no barometer)"
    p0, t0, lapse, pad_m = result.air
    p_star = barometric.pressure_at(barometric.geopotential_above_pad(recovery.main_deploy_agl_m, pad_m), p0, t0, lapse)
    return true_height_of_pressure(p_star, atmosphere) - (pad_m - atmosphere.pad_elevation_m), "barometric height"


def true_height_of_pressure(pressure_pa: float, atmosphere) -> float:
    """The height above the pad (geometric) where the day's air has this pressure: the inverse of
    sim.atmosphere.Atmosphere.pressure_pa, T = T_g (p / p_g)^(R L / (g0 M)), H = (T_g - T) / L."""
    from sim.atmosphere import geopotential_m
    from sim.jsbsim_build import (
        AIR_MOLAR_MASS_KG_PER_MOL,
        EARTH_RADIUS_GEOPOTENTIAL_M,
        G0_MPS2,
        GAS_CONSTANT_J_PER_MOL_K,
    )

    lapse = atmosphere.effective_lapse_rate_k_per_m
    t = atmosphere.ground_temperature_k * (pressure_pa / atmosphere.ground_pressure_pa) ** (
        GAS_CONSTANT_J_PER_MOL_K * lapse / (G0_MPS2 * AIR_MOLAR_MASS_KG_PER_MOL)
    )
    big_h = geopotential_m(atmosphere.pad_elevation_m) + (atmosphere.ground_temperature_k - t) / lapse
    r0 = EARTH_RADIUS_GEOPOTENTIAL_M
    return r0 * big_h / (r0 - big_h) - atmosphere.pad_elevation_m


def assess(descent, recovery: Recovery, drogue_works: bool = True) -> dict:
    """The recovery's figures for summary.json and flights.csv, and whether it counts."""
    reasons = []
    if not math.isfinite(descent.drogue_fire_s):
        reasons.append("the drogue never fired")
    elif not drogue_works:
        reasons.append("the drogue failed")
    elif descent.drogue_opening_speed_mps > recovery.drogue.max_opening_speed_mps:
        reasons.append(
            f"drogue fired at {descent.drogue_opening_speed_mps:.0f} m/s "
            f"(limit {recovery.drogue.max_opening_speed_mps:g})"
        )
    if math.isnan(descent.main_fire_s):
        reasons.append("the main never fired")
    else:
        if descent.main_fire_height_m < recovery.main_min_agl_m:
            reasons.append(f"main fired at {descent.main_fire_height_m:.0f} m (minimum {recovery.main_min_agl_m:g})")
        speed = _air_speed_at(descent, descent.main_fire_s)
        if speed > recovery.main.max_opening_speed_mps:
            reasons.append(f"main fired at {speed:.0f} m/s (limit {recovery.main.max_opening_speed_mps:g})")
    if descent.drift_m > recovery.range_radius_m:
        reasons.append(f"landed {descent.drift_m:.0f} m from the pad (range {recovery.range_radius_m:g})")
    return {
        "recovered": not reasons,
        "recovery_problems": "; ".join(reasons),
        "drogue_fire_s": descent.drogue_fire_s,
        "main_fire_s": descent.main_fire_s,
        "drogue_opening_speed_mps": descent.drogue_opening_speed_mps,
        "main_fire_height_agl_m": descent.main_fire_height_m,
        "drogue_peak_load_n": descent.drogue_peak_load_n,
        "main_peak_load_n": descent.main_peak_load_n,
        "drogue_descent_rate_mps": descent.drogue_rate_mps,
        "main_descent_rate_mps": descent.main_rate_mps,
        "touchdown_s": descent.touchdown_s,
        "landing_north_m": descent.landing_north_m,
        "landing_east_m": descent.landing_east_m,
        "drift_m": descent.drift_m,
    }


def _air_speed_at(descent, t_s: float) -> float:
    c = descent.columns
    k = min(int(np.searchsorted(c["time_s"], t_s)), len(c["time_s"]) - 1)
    return float(math.sqrt(c["v_north_mps"][k] ** 2 + c["v_east_mps"][k] ** 2 + c["v_down_mps"][k] ** 2))


def fly_recovery(result, rocket, scenario, g_pad_mps2: float, drogue_works: bool = True):
    """The descent of a flight that reached apogee (its LoopResult), and its figures (`assess`,
    plus the deployment errors: the drogue's time after the true apogee and its vertical and
    horizontal speed when it fires, the main's height error against its deploy altitude)."""
    from sim.descent import fly_descent

    recovery = rocket.recovery
    record = result.record
    drogue_s, drogue_why = drogue_fire_time_s(result, recovery)
    main_h, main_why = main_fire_height_m(result, recovery, scenario.atmosphere)
    body = recovery.body_cd_s_m2 if recovery.body_cd_s_m2 is not None else rocket.cd_at(0.1) * rocket.reference_area_m2
    descent = fly_descent(
        record,
        scenario.atmosphere,
        scenario.wind,
        float(record.columns["mass_kg"][-1]),
        g_pad_mps2,
        body,
        drogue_s,
        recovery.drogue,
        main_h,
        drogue_s + recovery.main_backup_s,
        recovery.main,
        drogue_works,
    )
    out = assess(descent, recovery, drogue_works)
    c = descent.columns
    k = min(int(np.searchsorted(c["time_s"], drogue_s)), len(c["time_s"]) - 1)
    out.update(
        {
            "drogue_fired_by": drogue_why,
            "main_fired_by": (
                ""
                if math.isnan(descent.main_fire_s)
                else "backup timer"
                if descent.main_fire_s >= drogue_s + recovery.main_backup_s - 1e-6
                else main_why
            ),
            "drogue_after_apogee_s": drogue_s - float(record.events["apogee_time_s"]),
            "drogue_vertical_speed_mps": float(c["v_down_mps"][k]),
            "drogue_horizontal_speed_mps": float(math.hypot(c["v_north_mps"][k], c["v_east_mps"][k])),
            "main_height_error_m": descent.main_fire_height_m - recovery.main_deploy_agl_m,
            "descent_time_s": descent.touchdown_s - float(record.columns["time_s"][-1]),
        }
    )
    return descent, out
