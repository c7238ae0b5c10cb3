"""Apogee prediction from the estimated state: where will the rocket top out if the airbrakes
hold `deployment` from now on?

State: height above the pad h, vertical speed v_z, horizontal speed v_h (from the estimated pitch
angle: v_h = v_z tan(pitch)); drag along the velocity, no wind (the flight computer cannot know it).

1. `apogee_closed_form`: the ballistic solution with quadratic drag and constant k,

       dv/dt = -g - k v^2   =>   apogee gain  dh = ln(1 + k v^2 / g) / (2 k),   k = rho Cd A / (2 m)

   with rho and Cd taken at a representative point of the rest of the climb, not at the current
   one: the height h + dh / 3 and the speed v / 2 (iterated twice from the vacuum dh = v^2 / 2g),
   and k divided by cos(pitch) for a slanted path, gravity at mid-climb. Microseconds: the controller's inner solve.
2. `apogee_rk4`: RK4 integration of the 2-D point mass (h, v_z, v_h) with Cd(Mach, deployment),
   rho(h) and g(h) along the way, `steps` steps of (time to apogee) / steps, the last one cut where
   v_z crosses zero (linear interpolation). The reference predictor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from airbrake.model import AirModel, VehicleModel, interp

REPRESENTATIVE_HEIGHT_FRACTION = 1.0 / 3.0
REPRESENTATIVE_SPEED_FRACTION = 0.5


@dataclass(frozen=True)
class FlightState:
    h_m: float
    vz_mps: float
    vh_mps: float = 0.0


def _k(rho: float, mach: float, deployment: float, vehicle: VehicleModel) -> float:
    return rho * vehicle.cd_total(mach, deployment) * vehicle.reference_area_m2 / (2.0 * vehicle.coast_mass_kg)


class ClosedForm:
    """`apogee_closed_form` for one state and air at many deployments (the controller's solve):
    the vacuum climb and the first iteration's representative point depend on the state alone and
    are computed once; each deployment then costs one drag lookup and the second iteration."""

    def __init__(self, state: FlightState, vehicle: VehicleModel, air: AirModel):
        self.state, self.vehicle, self.air = state, vehicle, air
        vz = state.vz_mps
        if vz <= 0.0:
            return
        speed = math.hypot(vz, state.vh_mps)
        self.slant = vz / speed if speed > 0 else 1.0          # cos(pitch)
        self.v_rep = REPRESENTATIVE_SPEED_FRACTION * speed
        dh = vz * vz / (2.0 * air.gravity(state.h_m))         # the vacuum climb
        h_rep = state.h_m + REPRESENTATIVE_HEIGHT_FRACTION * dh
        self.g_first = air.gravity(state.h_m + 0.5 * dh)
        self.rho_first = air.density(h_rep)
        self.mach_first = self.v_rep / air.speed_of_sound(h_rep)

    def apogee(self, deployment: float) -> float:
        state, air = self.state, self.air
        vz = state.vz_mps
        if vz <= 0.0:
            return state.h_m
        k = _k(self.rho_first, self.mach_first, deployment, self.vehicle) / self.slant
        dh = math.log1p(k * vz * vz / self.g_first) / (2.0 * k)
        h_rep = state.h_m + REPRESENTATIVE_HEIGHT_FRACTION * dh
        g = air.gravity(state.h_m + 0.5 * dh)
        k = _k(air.density(h_rep), self.v_rep / air.speed_of_sound(h_rep), deployment, self.vehicle) / self.slant
        dh = math.log1p(k * vz * vz / g) / (2.0 * k)
        return state.h_m + dh


def apogee_closed_form(state: FlightState, deployment: float, vehicle: VehicleModel, air: AirModel) -> float:
    return ClosedForm(state, vehicle, air).apogee(deployment)


def apogee_rk4(state: FlightState, deployment: float, vehicle: VehicleModel, air: AirModel, steps: int = 16) -> float:
    h, vz, vh = state.h_m, state.vz_mps, state.vh_mps
    if vz <= 0.0:
        return h
    area_over_2m = vehicle.reference_area_m2 / (2.0 * vehicle.coast_mass_kg)
    mach_grid, cd_grid = vehicle.cd_curve(deployment)

    def accel(h, vz, vh):
        speed = math.hypot(vz, vh)
        if speed <= 0.0:
            return -air.gravity(h), 0.0
        rho, speed_of_sound = air.density_and_speed_of_sound(h)
        drag = rho * interp(speed / speed_of_sound, mach_grid, cd_grid) * area_over_2m * speed
        return -air.gravity(h) - drag * vz, -drag * vh

    # time to apogee is below the vacuum value vz / g: step over that span
    dt = vz / air.gravity(h) / steps
    for _ in range(4 * steps):
        az1, ax1 = accel(h, vz, vh)
        az2, ax2 = accel(h + 0.5 * dt * vz, vz + 0.5 * dt * az1, vh + 0.5 * dt * ax1)
        vz2 = vz + 0.5 * dt * az1
        az3, ax3 = accel(h + 0.5 * dt * vz2, vz + 0.5 * dt * az2, vh + 0.5 * dt * ax2)
        vz3 = vz + 0.5 * dt * az2
        az4, ax4 = accel(h + dt * vz3, vz + dt * az3, vh + dt * ax3)
        vz4 = vz + dt * az3
        h_new = h + dt / 6.0 * (vz + 2 * vz2 + 2 * vz3 + vz4)
        vz_new = vz + dt / 6.0 * (az1 + 2 * az2 + 2 * az3 + az4)
        vh_new = vh + dt / 6.0 * (ax1 + 2 * ax2 + 2 * ax3 + ax4)
        if vz_new <= 0.0:
            # v_z falls almost linearly over the last step: it reaches 0 after tau, climbing vz tau / 2
            tau = dt * vz / (vz - vz_new)
            return h + 0.5 * vz * tau
        h, vz, vh = h_new, vz_new, vh_new
    return h
