"""What the flight computer aims at: the reading of the official altimeter, not the geometric height.

The judges score the COTS altimeter, which reports H_std(p_apogee) - H_std(p_pad) with the
standard atmosphere (estimator.barometric, eq. 6). Reaching an official reading of `target_m`
therefore means reaching the pressure

    p* = p_std(H_std(p_pad) + target_m)

and the flight computer flies in its own height frame: its estimator turns pressure into height
with the pad calibration (p0, T0) and an assumed lapse rate L, eq. (2) and (5). The controller's
geometric target is the height its own model gives p*:

    h* = h_geometric(H(p*; p0, T0, L))

Aiming at h* makes the barometers' reading the target, whatever the day's air: the height the
estimator gives a pressure and the target it aims at use the same model, so a wrong T0 or L moves
both together. What remains is the model's scale error over the climb still to go when the brakes
lose authority (sim-side measurements in the README).

`aim = "geometric"` keeps the old target: h* = target_m.
"""

from __future__ import annotations

import math

from estimator import barometric
from estimator.jitable import jitable

AIMS = ("official", "geometric")


def geometric_target_m(
    target_m: float, aim: str, p0_pa: float, t0_k: float, lapse_k_per_m: float, pad_elevation_m: float
) -> float:
    """h* above (module docstring) for the flight computer's pad calibration and atmosphere model."""
    if aim == "geometric":
        return target_m
    if aim != "official":
        raise ValueError(f"aim must be one of {', '.join(AIMS)}; got {aim!r}")
    return official_target_m(target_m, p0_pa, t0_k, lapse_k_per_m, pad_elevation_m)


@jitable
def air_target_m(
    target_m: float, official: bool, p0_pa: float, t0_k: float, lapse_k_per_m: float, pad_elevation_m: float
):
    """The controller's geometric target for a pad calibration (p0, T0) and lapse rate: h* when
    aiming at the official reading, target_m when aiming geometric, NaN without a calibration (no
    target is needed before burnout). AirbrakeComputer.target_m's rule; the closed loop's compiled
    stretches call this very function at the lift-off (sim.compiled_periods)."""
    if not (math.isfinite(p0_pa) and math.isfinite(t0_k)):
        return math.nan
    if not official:
        return target_m
    return official_target_m(target_m, p0_pa, t0_k, lapse_k_per_m, pad_elevation_m)


@jitable
def official_target_m(target_m: float, p0_pa: float, t0_k: float, lapse_k_per_m: float, pad_elevation_m: float):
    """h* for an official-altimeter target (module docstring)."""
    p_target = barometric.standard_pressure_pa(barometric.standard_altitude_m(p0_pa) + target_m)
    return barometric.geometric_above_pad(barometric.height_at(p_target, p0_pa, t0_k, lapse_k_per_m), pad_elevation_m)


def official_reading_m(
    height_m: float, p0_pa: float, t0_k: float, lapse_k_per_m: float, pad_elevation_m: float
) -> float:
    """The official altimeter's reading at a height of the flight computer's frame: the inverse of
    geometric_target_m (what the controller's predicted apogee will read on the judges' altimeter)."""
    p = barometric.pressure_at(barometric.geopotential_above_pad(height_m, pad_elevation_m), p0_pa, t0_k, lapse_k_per_m)
    return barometric.standard_altitude_m(p) - barometric.standard_altitude_m(p0_pa)
