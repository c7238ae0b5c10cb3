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


def true_rocket(rocket: Rocket, impulse_scale: float = 1.0, drag_scale: float = 1.0) -> Rocket:
    for name, value in (("impulse_scale", impulse_scale), ("drag_scale", drag_scale)):
        if not (math.isfinite(value) and 0.5 <= value <= 2.0):
            raise TellsimError(f"{name} must be within 0.5..2, got {value}")
    if impulse_scale == 1.0 and drag_scale == 1.0:
        return rocket
    curve = rocket.motor.curve
    motor = replace(rocket.motor, curve=ThrustCurve(curve.time_s, curve.thrust_n * impulse_scale,
                                                    f"{curve.source} x{impulse_scale:g}"))
    brakes = replace(rocket.airbrakes, delta_cd=tuple(tuple(c * drag_scale for c in row)
                                                       for row in rocket.airbrakes.delta_cd))
    return replace(
        rocket, motor=motor, airbrakes=brakes,
        cd_power_off=tuple(c * drag_scale for c in rocket.cd_power_off),
        cd_power_on=None if rocket.cd_power_on is None else tuple(c * drag_scale for c in rocket.cd_power_on),
    )
