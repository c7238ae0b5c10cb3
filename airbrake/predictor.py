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
from typing import NamedTuple

import numpy as np

from airbrake.model import AirModel, VehicleModel
from estimator.lazy_module import lazy

c_calls = lazy("airbrake.c_calls")  # the C predictors: numba loads only when Python calls one

REPRESENTATIVE_HEIGHT_FRACTION = 1.0 / 3.0
REPRESENTATIVE_SPEED_FRACTION = 0.5


class FlightState(NamedTuple):
    """What the predictors and the controller know of the flight: height above the pad, vertical
    and horizontal speed (a NamedTuple: the loop makes one per controller period)."""

    h_m: float
    vz_mps: float
    vh_mps: float = 0.0


class ClosedForm:
    """`apogee_closed_form` for one state and air at many deployments (the controller's solve):
    the vacuum climb and the first iteration's representative point depend on the state alone and
    are computed once; each deployment then costs one drag lookup and the second iteration."""

    def __init__(self, state: FlightState, vehicle: VehicleModel, air: AirModel):
        self.state, self.vehicle, self.air = state, vehicle, air
        vz = state.vz_mps
        if vz <= 0.0:
            return
        # the speed as sqrt(vz^2 + vh^2), not math.hypot: the same bits in Python and in compiled
        # code (CPython's hypot is its own algorithm and can differ from the C library's in the
        # last bit); no overflow is possible at a rocket's speeds
        speed = math.sqrt(vz * vz + state.vh_mps * state.vh_mps)
        self.slant = vz / speed if speed > 0 else 1.0  # cos(pitch)
        self.v_rep = REPRESENTATIVE_SPEED_FRACTION * speed
        dh = vz * vz / (2.0 * air.gravity(state.h_m))  # the vacuum climb
        h_rep = state.h_m + REPRESENTATIVE_HEIGHT_FRACTION * dh
        self.g_first = air.gravity(state.h_m + 0.5 * dh)
        self.rho_first = air.density(h_rep)
        self.mach_first = self.v_rep / air.speed_of_sound(h_rep)
        self._first = np.array(
            [state.h_m, vz, self.slant, self.v_rep, self.g_first, self.rho_first, self.mach_first], dtype=float
        )  # ts_predict.h's TS_F_* order
        self._air = np.array(
            [vehicle.reference_area_m2, vehicle.coast_mass_kg, air.p0_pa, air.t0_k, air.lapse_k_per_m, air.g_pad_mps2],
            dtype=float,
        )  # TS_A_* order
        self._tables = vehicle.c_tables

    def apogee(self, deployment: float) -> float:
        """The second iteration at `deployment` (the flight code's ts_closed_form_apogee)."""
        if self.state.vz_mps <= 0.0:
            return self.state.h_m
        return c_calls.closed_form_apogee(deployment, self._first, self._tables, self._air)

    def authority_m(self) -> float:
        """The brakes' whole authority now: apogee closed minus apogee fully open (closed form;
        0 at or past apogee)."""
        if self.state.vz_mps <= 0.0:
            return 0.0
        first, tables, air = self._first, self._tables, self._air
        return c_calls.closed_form_apogee(0.0, first, tables, air) - c_calls.closed_form_apogee(1.0, first, tables, air)

    def deployment_for(self, goal_m: float, bisections: int = 12) -> float:
        """The deployment whose apogee is `goal_m`, by bisection to 2^-bisections (0 if even closed
        brakes stay under the goal, 1 if full brakes stay over it): the predictive controller's solve."""
        if self.state.vz_mps <= 0.0:  # at or past apogee: the apogee is the height now
            return 0.0 if self.state.h_m <= goal_m else 1.0
        return c_calls.closed_form_deployment(goal_m, bisections, self._first, self._tables, self._air)


def apogee_closed_form(state: FlightState, deployment: float, vehicle: VehicleModel, air: AirModel) -> float:
    return ClosedForm(state, vehicle, air).apogee(deployment)


def apogee_rk4(state: FlightState, deployment: float, vehicle: VehicleModel, air: AirModel, steps: int = 16) -> float:
    """RK4 on (h, v_z, v_h) with dv_z/dt = -g(h) - D v_z, dv_h/dt = -D v_h,
    D = rho(h) Cd(M, deployment) A |v| / (2 m): steps of (vacuum time to apogee) / steps, the last
    one cut where v_z crosses 0 (v_z falls almost linearly over it: it reaches 0 after tau, having
    climbed v_z tau / 2). The integration is the flight code's (ts_apogee_rk4)."""
    mach_grid, cd_grid = vehicle.cd_curve(deployment)
    return c_calls.apogee_rk4(
        (state.h_m, state.vz_mps, state.vh_mps),
        steps,
        (mach_grid, cd_grid, vehicle.reference_area_m2 / (2.0 * vehicle.coast_mass_kg)),
        (air.p0_pa, air.t0_k, air.lapse_k_per_m, air.g_pad_mps2),
    )
