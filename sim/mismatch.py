"""Model mismatch: the true rocket differs from what the flight computer believes.

    impulse_scale = true total impulse / nominal   (thrust scaled at every point, same burn time)
    drag_scale    = true drag / the flight computer's (clean Cd, power-on Cd and airbrake dCd)

The true rocket is built into its own JSBSim files (sim.model_files builds a temporary copy);
the flight computer keeps the nominal description. The lapse rate and the wind are scenario
settings the flight computer never sees either.
"""

from __future__ import annotations

import math
from dataclasses import replace

from sim.errors import TellsimError
from sim.motor import ThrustCurve
from sim.rocket import Rocket


def true_rocket(
    rocket: Rocket,
    impulse_scale: float = 1.0,
    drag_scale: float = 1.0,
    burn_time_scale: float = 1.0,
    mass_scale: float = 1.0,
    cg_shift_m: float = 0.0,
    servo_rate_scale: float = 1.0,
    servo_torque_scale: float = 1.0,
    servo_backlash: float | None = None,
) -> Rocket:
    """burn_time_scale stretches the curve in time at the same impulse; mass_scale and cg_shift_m
    change the dry airframe (the flight computer keeps the nominal mass in its model); the servo's
    no-load rate and stall torque scale, and its backlash is replaced, when given (a servo's
    spread from unit to unit)."""
    for name, value in (("servo_rate_scale", servo_rate_scale), ("servo_torque_scale", servo_torque_scale)):
        if not (math.isfinite(value) and 0.5 <= value <= 2.0):
            raise TellsimError(f"{name} must be within 0.5..2, got {value}")
    if rocket.airbrakes.servo is not None and (servo_rate_scale, servo_torque_scale, servo_backlash) != (
        1.0,
        1.0,
        None,
    ):
        servo = rocket.airbrakes.servo
        servo = replace(
            servo,
            stall_torque_nm=servo.stall_torque_nm * servo_torque_scale,
            backlash=servo.backlash if servo_backlash is None else max(servo_backlash, 0.0),
        )
        rocket = replace(
            rocket,
            airbrakes=replace(
                rocket.airbrakes, servo=servo, rate_limit_per_s=rocket.airbrakes.rate_limit_per_s * servo_rate_scale
            ),
        )
    for name, value in (
        ("impulse_scale", impulse_scale),
        ("drag_scale", drag_scale),
        ("burn_time_scale", burn_time_scale),
        ("mass_scale", mass_scale),
    ):
        if not (math.isfinite(value) and 0.5 <= value <= 2.0):
            raise TellsimError(f"{name} must be within 0.5..2, got {value}")
    if not (math.isfinite(cg_shift_m) and abs(cg_shift_m) < 0.5):
        raise TellsimError(f"cg_shift_m must be within +-0.5 m, got {cg_shift_m}")
    if (impulse_scale, drag_scale, burn_time_scale, mass_scale, cg_shift_m) == (1.0, 1.0, 1.0, 1.0, 0.0):
        return rocket
    curve = rocket.motor.curve
    motor = replace(
        rocket.motor,
        curve=ThrustCurve(
            curve.time_s * burn_time_scale,
            curve.thrust_n * impulse_scale / burn_time_scale,
            f"{curve.source} x{impulse_scale:g} impulse x{burn_time_scale:g} time",
        ),
    )
    brakes = replace(
        rocket.airbrakes, delta_cd=tuple(tuple(c * drag_scale for c in row) for row in rocket.airbrakes.delta_cd)
    )
    return replace(
        rocket,
        motor=motor,
        airbrakes=brakes,
        airframe_mass_kg=rocket.airframe_mass_kg * mass_scale,
        airframe_cg_m=rocket.airframe_cg_m + cg_shift_m,
        cd_power_off=tuple(c * drag_scale for c in rocket.cd_power_off),
        cd_power_on=None if rocket.cd_power_on is None else tuple(c * drag_scale for c in rocket.cd_power_on),
    )
