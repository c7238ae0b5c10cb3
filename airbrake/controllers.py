"""Airbrake controllers: from the predicted apogee to a deployment command in [0, 1].

Every controller sees only the flight computer's estimate (FlightState), its own models and the
time; it is called at its own rate by airbrake.computer.AirbrakeComputer, which also decides when
it may act at all (after burnout, below the Mach limit, not in the last seconds before apogee).

| controller  | law                                                                                     |
|-------------|------------------------------------------------------------------------------------------|
| bang_bang   | 1 if the apogee predicted with the brakes closed is above target, else 0 (baseline)      |
| pid         | u = Kp e + Ki int e dt + Kd de/dt on e = apogee(current deployment) - target, clipped, with |
|             | anti-windup (the integral stops while u saturates)                                      |
| predictive  | the deployment d* with apogee(d*) = target: bisection on the closed-form predictor,     |
|             | corrected by the RK4 predictor's difference at the current deployment (refreshed every  |
|             | rk4_refresh_s; the actuator limits clip d* to [0, 1])                                   |
"""

from __future__ import annotations

from dataclasses import dataclass

from airbrake.aim import AIMS
from airbrake.model import AirModel, VehicleModel
from airbrake.predictor import ClosedForm, FlightState, apogee_rk4

CONTROLLERS = ("bang_bang", "pid", "predictive")


@dataclass(frozen=True)
class ControllerConfig:
    kind: str = "predictive"
    rate_hz: float = 100.0
    delay_s: float = 0.01  # decision -> actuator command (>= one period by default)
    target_agl_m: float = 3048.0  # on the scale of `aim`
    aim: str = "official"  # official: the COTS altimeter's reading (airbrake.aim); geometric
    mach_limit: float = 0.8  # brakes stay closed above this estimated Mach
    retract_before_apogee_s: float = 1.0  # brakes close when the time to apogee (v_z / g) is below this
    kp_per_m: float = 0.01  # PID gains on apogee error (deployment per metre)
    ki_per_m_s: float = 0.002
    kd_per_mps: float = 0.0
    rk4_refresh_s: float = 0.1  # predictive/PID: how often the RK4 prediction is refreshed
    no_data_timeout_s: float = 1.5  # brakes closed after this long without an accepted sample (> GPS period)
    # predictive: hold the deployment (no new command) while the predicted apogee is within
    # hold_deadband_m of the target, or while the brakes' whole authority (apogee closed minus
    # apogee full, closed form) is under hold_authority_m: small errors where the brakes can do
    # almost nothing would otherwise swing them through full strokes (0 = off). Measured on the
    # 200-flight campaign with the servo model (README, "An airbrake a servo can fly"): a 1 m
    # deadband and a 1 m authority floor cut the median travel from 1.78 to 0.86 strokes and the
    # reversals from 39 to 3, for 0.13 points.
    hold_deadband_m: float = 1.0
    hold_authority_m: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in CONTROLLERS:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}; got {self.kind!r}")
        if not self.rate_hz > 0:
            raise ValueError(f"controller rate_hz must be positive, got {self.rate_hz}")
        if not self.delay_s >= 0:
            raise ValueError(f"controller delay_s must be >= 0, got {self.delay_s}")
        if not 0 < self.mach_limit:
            raise ValueError("controller mach_limit must be positive")
        if not (self.hold_deadband_m >= 0 and self.hold_authority_m >= 0):
            raise ValueError("controller hold_deadband_m and hold_authority_m must be >= 0")
        if self.aim not in AIMS:
            raise ValueError(f"controller aim must be one of {', '.join(AIMS)}; got {self.aim!r}")


class RefreshedPrediction:
    """Apogee predictions at a controller's rate: RK4 every `every` calls, in between the closed
    form plus the last RK4 correction (the correction changes slowly: it is the closed form's model
    error along the coast)."""

    def __init__(self, vehicle: VehicleModel, every: int):
        self.vehicle = vehicle
        self.every = every
        self.bias = 0.0
        self._calls = 0

    def restart(self) -> None:
        """The next call refreshes with RK4 (after a gap, the last correction is stale)."""
        self._calls = 0

    def __call__(self, state: FlightState, deployment: float, air: AirModel, form: ClosedForm | None = None) -> float:
        """`form`, if given, is ClosedForm(state, vehicle, air), already made."""
        closed = (form if form is not None else ClosedForm(state, self.vehicle, air)).apogee(deployment)
        if self._calls % self.every == 0:
            self.bias = apogee_rk4(state, deployment, self.vehicle, air) - closed
        self._calls += 1
        return closed + self.bias


class Controller:
    def __init__(self, config: ControllerConfig, vehicle: VehicleModel):
        self.config = config
        self.vehicle = vehicle
        self._integral = 0.0
        self._last_error = None
        every = max(1, int(round(config.rk4_refresh_s * config.rate_hz)))
        self._prediction = RefreshedPrediction(vehicle, every)
        self._closed_prediction = RefreshedPrediction(vehicle, every)  # brakes held closed (reports)

    def predicted_apogee(self, state: FlightState, deployment: float, air: AirModel) -> float:
        return apogee_rk4(state, deployment, self.vehicle, air)

    def closed_brakes_apogee(self, state: FlightState, air: AirModel, restart: bool = False) -> float:
        """The apogee reported while the rules keep the brakes closed (Mach limit, retract);
        `restart` on the first call of such a stretch."""
        if restart:
            self._closed_prediction.restart()
        return self._closed_prediction(state, 0.0, air)

    def command(
        self, state: FlightState, current: float, air: AirModel, dt_s: float, target_m: float
    ) -> tuple[float, float]:
        """(deployment command, apogee predicted at the current deployment); target_m is the
        geometric target in the flight computer's frame (airbrake.aim)."""
        cfg = self.config
        form = ClosedForm(state, self.vehicle, air)
        predicted = self._prediction(state, current, air, form)
        if cfg.kind == "bang_bang":
            closed = predicted if current == 0.0 else self.predicted_apogee(state, 0.0, air)
            return (1.0 if closed > target_m else 0.0), predicted
        if cfg.kind == "pid":
            error = predicted - target_m
            derivative = 0.0 if self._last_error is None else (error - self._last_error) / dt_s
            self._last_error = error
            u = cfg.kp_per_m * error + cfg.ki_per_m_s * self._integral + cfg.kd_per_mps * derivative
            if 0.0 < u < 1.0 or (u >= 1.0 and error < 0) or (u <= 0.0 and error > 0):
                self._integral += error * dt_s
            return min(max(u, 0.0), 1.0), predicted
        # predictive: closed form + the RK4 correction at the current deployment
        if self._holds(form, predicted, target_m):
            return current, predicted
        goal = target_m - self._prediction.bias
        return form.deployment_for(goal), predicted

    def _holds(self, form: ClosedForm, predicted: float, target_m: float) -> bool:
        """The hold rules (ControllerConfig.hold_deadband_m, hold_authority_m), as the kernel."""
        cfg = self.config
        if cfg.hold_deadband_m > 0.0 and abs(predicted - target_m) < cfg.hold_deadband_m:
            return True
        return cfg.hold_authority_m > 0.0 and form.authority_m() < cfg.hold_authority_m
