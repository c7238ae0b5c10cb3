"""The predictive controller's decision in C (airbrake/c/ts_predict.c, ts_predictive_decision) against the
Python rules and controller (airbrake.computer, airbrake.controllers), decision by decision."""

from __future__ import annotations

import math

import numpy as np
import pytest

from airbrake.computer import AirbrakeComputer
from airbrake.controllers import ControllerConfig
from airbrake.model import AirModel
from airbrake.predictor import FlightState
from sim.flight_computer import vehicle_model
from sim.loop import fly
from sim.scenario import truth_scenario
from sim.sensors.suite import DEFAULT_SUITE, load_suite
from sim.wind import Wind
from tests.conftest import REPO
from tests.test_closed_loop import setup_for


@pytest.mark.parametrize(
    "holds",
    [dict(), dict(hold_deadband_m=0.0), dict(hold_deadband_m=0.3, hold_authority_m=20.0)],
    ids=["default_holds", "no_holds", "deadband_and_authority"],
)
def test_compiled_decisions_equal_the_python_ones_along_made_up_coasts(tell, monkeypatch, holds):
    """Coasts from many starts, with the rules switching (boost, Mach limit, control, retract, the
    hold rules) and the estimate jumping about, through both, decision for decision to the bit."""
    config = ControllerConfig(target_agl_m=tell.target_apogee_agl_m, **holds)
    vehicle = vehicle_model(tell)
    rng = np.random.default_rng(11)
    for _ in range(20):
        compiled = AirbrakeComputer(config, vehicle)
        monkeypatch.setattr(AirbrakeComputer, "compiled_predictive", False)
        python = AirbrakeComputer(config, vehicle)
        monkeypatch.setattr(AirbrakeComputer, "compiled_predictive", True)
        assert compiled._compiled is not None and python._compiled is None
        air = AirModel(rng.uniform(84000, 88000), rng.uniform(280, 310), rng.uniform(0.004, 0.008), 9.79)
        h, vz = rng.uniform(300, 900), rng.uniform(180, 320)
        for k in range(400):
            state = FlightState(h, vz, abs(vz) * math.tan(rng.uniform(0, 0.3)))
            burnout = k > 5
            a, b = compiled.decide(state, burnout, air), python.decide(state, burnout, air)
            assert (a.command, a.state) == (b.command, b.state)
            assert a.predicted_apogee_m == b.predicted_apogee_m or (
                math.isnan(a.predicted_apogee_m) and math.isnan(b.predicted_apogee_m)
            )
            h, vz = h + 0.05 * vz + rng.normal(0, 0.5), vz - 0.5 - rng.uniform(0, 0.2)


def test_compiled_decisions_fly_the_python_controllers_flight(tell, monkeypatch):
    scenario = truth_scenario(tell, wind=Wind(speed_mps=5.0, from_deg=180.0))
    suite = load_suite(DEFAULT_SUITE)
    fast = fly(REPO, "tell", scenario, "closed", suite, 4, setup_for(tell))
    monkeypatch.setattr(AirbrakeComputer, "compiled_predictive", False)
    reference = fly(REPO, "tell", scenario, "closed", suite, 4, setup_for(tell))
    for name, values in reference.control.items():
        assert np.array_equal(fast.control[name], values, equal_nan=True), name
    assert fast.record.columns["altitude_agl_m"].max() == reference.record.columns["altitude_agl_m"].max()


def test_the_target_made_at_a_lift_off_inside_a_stretch_is_pythons_to_the_bit():
    """The stretches make the controller's target at the lift-off with airbrake.aim.air_target_m
    compiled (estimator/jitable.py); Python's AirbrakeComputer.target_m runs the same function. The
    two must agree to the bit over the days a campaign draws (pad pressure, temperature, lapse rate),
    or a flight would aim differently in a stretch than in the Python loop."""
    import numpy as np
    from numba import njit

    from airbrake.aim import air_target_m, geometric_target_m
    from estimator import jitable

    jitable.register_all()

    @njit
    def compiled(target, p0, t0, lapse, pad):
        return air_target_m(target, True, p0, t0, lapse, pad)

    rng = np.random.default_rng(7)
    for p0, t0, lapse in zip(
        rng.uniform(84e3, 88e3, 200), rng.uniform(285.0, 315.0, 200), rng.uniform(0.004, 0.011, 200)
    ):
        python = geometric_target_m(3048.0, "official", p0, t0, lapse, 1401.0)
        assert compiled(3048.0, p0, t0, lapse, 1401.0) == python
