"""When the airbrakes may act, and the controller called at its rate: the flight computer's side
of the closed loop.

Rules (the issue's, and what a range safety officer wants): closed during boost (until the
estimator has seen burnout), closed above `mach_limit` (estimated), closed again once the time
to apogee v_z / g is under `retract_before_apogee_s` (the recovery system deploys at apogee), and
closed when the estimator has accepted no sample for `no_data_timeout_s` (every sensor failed:
nothing to trust; `hold_closed`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from airbrake import c_layout as flight_code
from airbrake.aim import air_target_m
from airbrake.controllers import Controller, ControllerConfig
from airbrake.model import AirModel, VehicleModel
from airbrake.predictor import FlightState
from estimator.jitable import jitable
from estimator.lazy_module import lazy

_c_calls = lazy("airbrake.c_calls")  # predictive_decision, when Python decides (compiled code calls it itself)


@jitable
def no_data_holds_closed(burnout, t_now_s, last_measurement_s, timeout_s):
    """The no-data rule: after burnout, an estimate that has accepted no sample for longer than
    timeout_s (every sensor failed) is not worth braking on, and the brakes stay closed
    (AirbrakeComputer.hold_closed). sim.loop's decision and the compiled stretches both ask here."""
    return burnout and t_now_s - last_measurement_s > timeout_s


class Decision(NamedTuple):
    command: float
    predicted_apogee_m: float
    state: str  # boost, mach_limit, control, retract


STATE_NAMES = {  # the decision's state codes (airbrake/c/ts_predict.h's enum ts_code) and their names
    flight_code.S_OFF: "off",
    flight_code.S_BOOST: "boost",
    flight_code.S_MACH_LIMIT: "mach_limit",
    flight_code.S_CONTROL: "control",
    flight_code.S_RETRACT: "retract",
    flight_code.S_NO_DATA: "no_data",
}
STATE_CODES = {name: code for code, name in STATE_NAMES.items()}  # control.csv's state column


class AirbrakeComputer:
    """The rules and the controller. The predictive controller's decisions are the C flight code's
    (airbrake/c/ts_predict.c: ts_predictive_decision, the same arithmetic); `compiled_predictive =
    False` runs the Python below, which stays the reference."""

    compiled_predictive = True

    def __init__(self, config: ControllerConfig, vehicle: VehicleModel, pad_elevation_m: float = 0.0):
        self.config = config
        self.pad_elevation_m = pad_elevation_m
        self.fixed_target_m: float | None = None  # set: aim here whatever the air (the oracle's truth)
        self._targets: dict[tuple, float] = {}
        self.controller = Controller(config, vehicle)
        self.vehicle = vehicle
        self.commanded = 0.0
        self.last_state = ""
        self._compiled = None
        if config.kind == "predictive" and self.compiled_predictive:
            fc = flight_code
            state = np.zeros(fc.N_DECISION_STATE)
            state[fc.DS_LAST_STATE] = -1.0  # no state yet
            inputs = np.zeros(fc.N_DECISION_IN)  # the rules and the vehicle; the flight state and the air per call
            inputs[fc.D_MACH_LIMIT], inputs[fc.D_RETRACT_S] = config.mach_limit, config.retract_before_apogee_s
            inputs[fc.D_EVERY] = max(1, int(round(config.rk4_refresh_s * config.rate_hz)))
            inputs[fc.D_HOLD_DEADBAND], inputs[fc.D_HOLD_AUTHORITY] = config.hold_deadband_m, config.hold_authority_m
            inputs[fc.D_AIR + fc.A_AREA_M2] = vehicle.reference_area_m2
            inputs[fc.D_AIR + fc.A_MASS_KG] = vehicle.coast_mass_kg
            self._compiled = (state, inputs, vehicle.c_tables)
            self._out_buffer = np.zeros(2)

    @property
    def compiled(self) -> tuple | None:
        """(state, inputs, tables) of the C predictive decision (airbrake.c_calls.predictive_decision;
        the inputs hold the rules and the vehicle, the caller fills in the flight state, the target
        and the air), None when decisions run in Python."""
        return self._compiled

    def target_m(self, p0_pa: float, t0_k: float, lapse_k_per_m: float) -> float:
        """The geometric target in the flight computer's frame for this pad calibration and air
        model (airbrake.aim; the configured target itself when aiming geometric)."""
        if self.fixed_target_m is not None:
            return self.fixed_target_m
        key = (p0_pa, t0_k, lapse_k_per_m)
        if key not in self._targets:
            cfg = self.config
            self._targets[key] = air_target_m(
                cfg.target_agl_m, cfg.aim == "official", p0_pa, t0_k, lapse_k_per_m, self.pad_elevation_m
            )
        return self._targets[key]

    def decide(self, state: FlightState, burnout_detected: bool, air: AirModel) -> Decision:
        target = self.target_m(air.p0_pa, air.t0_k, air.lapse_k_per_m)
        if self._compiled is not None:
            fc, (memory, inputs, tables), out = flight_code, self._compiled, self._out_buffer
            inputs[fc.D_H], inputs[fc.D_VZ], inputs[fc.D_VH] = state.h_m, state.vz_mps, state.vh_mps
            inputs[fc.D_BURNOUT], inputs[fc.D_TARGET] = bool(burnout_detected), target
            inputs[fc.D_AIR + fc.A_P0], inputs[fc.D_AIR + fc.A_T0] = air.p0_pa, air.t0_k
            inputs[fc.D_AIR + fc.A_LAPSE], inputs[fc.D_AIR + fc.A_G_PAD] = air.lapse_k_per_m, air.g_pad_mps2
            code = _c_calls.predictive_decision(memory, inputs, tables, out)
            command, predicted = float(out[0]), float(out[1])
            self.commanded, self.last_state = command, STATE_NAMES[code]
            return Decision(command, predicted, self.last_state)
        cfg = self.config
        predicted = float("nan")
        if not burnout_detected:
            return self._out(0.0, predicted, "boost")
        speed = math.sqrt(state.vz_mps * state.vz_mps + state.vh_mps * state.vh_mps)  # as the kernel
        if speed / air.speed_of_sound(state.h_m) > cfg.mach_limit:
            return self._closed(state, air, "mach_limit")
        if state.vz_mps / air.gravity(state.h_m) < cfg.retract_before_apogee_s:
            return self._closed(state, air, "retract")
        command, predicted = self.controller.command(state, self.commanded, air, 1.0 / cfg.rate_hz, target)
        return self._out(command, predicted, "control")

    def hold_closed(self, rule: str = "no_data") -> Decision:
        """Brakes closed and no prediction: the estimate has had no sample to lean on for longer
        than `no_data_timeout_s` (every sensor failed), so nothing it says is worth braking on."""
        if self._compiled is not None:
            memory = self._compiled[0]
            memory[flight_code.DS_COMMANDED], memory[flight_code.DS_LAST_STATE] = 0.0, flight_code.S_NO_DATA
        return self._out(0.0, float("nan"), rule)

    def _closed(self, state: FlightState, air: AirModel, rule: str) -> Decision:
        predicted = self.controller.closed_brakes_apogee(state, air, restart=self.last_state != rule)
        return self._out(0.0, predicted, rule)

    def _out(self, command: float, predicted: float, state: str) -> Decision:
        self.commanded = command
        self.last_state = state
        return Decision(command, predicted, state)
