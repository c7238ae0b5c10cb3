"""When the airbrakes may act, and the controller called at its rate: the flight computer's side
of the closed loop.

Rules (the issue's, and what a range safety officer wants): closed during boost (until the
estimator has seen burnout), closed above `mach_limit` (estimated), closed again once the time
to apogee v_z / g is under `retract_before_apogee_s` (the recovery system deploys at apogee).
"""

from __future__ import annotations

from dataclasses import dataclass

from airbrake.controllers import Controller, ControllerConfig
from airbrake.model import AirModel, VehicleModel
from airbrake.predictor import FlightState


@dataclass(frozen=True)
class Decision:
    command: float
    predicted_apogee_m: float
    state: str            # boost, mach_limit, control, retract


class AirbrakeComputer:
    def __init__(self, config: ControllerConfig, vehicle: VehicleModel):
        self.config = config
        self.controller = Controller(config, vehicle)
        self.vehicle = vehicle
        self.commanded = 0.0
        self.last_state = ""

    def decide(self, state: FlightState, burnout_detected: bool, air: AirModel) -> Decision:
        cfg = self.config
        predicted = float("nan")
        if not burnout_detected:
            return self._out(0.0, predicted, "boost")
        speed = (state.vz_mps ** 2 + state.vh_mps ** 2) ** 0.5
        if speed / air.speed_of_sound(state.h_m) > cfg.mach_limit:
            return self._closed(state, air, "mach_limit")
        if state.vz_mps / air.gravity(state.h_m) < cfg.retract_before_apogee_s:
            return self._closed(state, air, "retract")
        command, predicted = self.controller.command(state, self.commanded, air, 1.0 / cfg.rate_hz)
        return self._out(command, predicted, "control")

    def _closed(self, state: FlightState, air: AirModel, rule: str) -> Decision:
        predicted = self.controller.closed_brakes_apogee(state, air, restart=self.last_state != rule)
        return self._out(0.0, predicted, rule)

    def _out(self, command: float, predicted: float, state: str) -> Decision:
        self.commanded = command
        self.last_state = state
        return Decision(command, predicted, state)
