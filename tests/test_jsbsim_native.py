"""JSBSim stepped from compiled code (sim.jsbsim_native) against stepping it from Python: the same
C++ functions on the same objects, so the same flight to the bit; and the checks that keep the
compiled path off wherever its assumptions do not hold."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sim.jsbsim_native as native
from airbrake.controllers import ControllerConfig
from estimator.presets import DEFAULT_ESTIMATOR, preset
from sim.flight_computer import vehicle_model
from sim.loop import FlightComputerSetup, fly
from sim.scenario import truth_scenario
from sim.sensors.suite import DEFAULT_SUITE, load_suite
from sim.truth import TruthFlight, fly_truth
from sim.wind import Wind

REPO = Path(__file__).resolve().parent.parent


def platform_cannot_have_it() -> str | None:
    """Why this platform cannot step natively, or None: the layout was read for jsbsim's Linux
    x86-64 wheel of one release (sim/jsbsim_native.py)."""
    import platform
    import sys

    import jsbsim

    if sys.platform != "linux" or platform.machine() != "x86_64":
        return f"the native layout is read for Linux x86-64, this is {sys.platform} {platform.machine()}"
    if jsbsim.__version__ != native.LAYOUT_VERSION:
        return f"the native layout is read for jsbsim {native.LAYOUT_VERSION}, this is {jsbsim.__version__}"
    return None


def test_the_compiled_path_is_taken_on_this_machine(tell):
    """CI's machine (Linux x86-64, jsbsim 1.3.3) must step natively, for wind-free and windy flights;
    a platform that cannot have it skips, saying why."""
    reason = platform_cannot_have_it()
    if reason:
        pytest.skip(reason)
    for wind in (None, Wind(speed_mps=5.0, from_deg=200.0)):
        flight = TruthFlight(REPO, "tell", truth_scenario(tell, wind=wind))
        assert flight.rocket.native is not None, flight.rocket.native_unavailable
        assert flight.rocket.native.wind_varies == (wind is not None)


def test_switched_off_by_the_environment(tell, monkeypatch):
    monkeypatch.setenv(native.ENV_SWITCH, "0")
    flight = TruthFlight(REPO, "tell", truth_scenario(tell))
    assert flight.rocket.native is None and native.ENV_SWITCH in flight.rocket.native_unavailable


def records_equal(a, b) -> None:
    assert a.events == b.events
    assert list(a.columns) == list(b.columns)
    for name in a.columns:
        assert np.array_equal(a.columns[name], b.columns[name], equal_nan=True), name


@pytest.mark.parametrize(
    "wind",
    [
        Wind(speed_mps=6.0, from_deg=250.0, profile_exponent=0.15),
        Wind(speed_mps=4.0, from_deg=30.0, profile_exponent=0.0),
    ],
    ids=["wind_growing_with_height", "uniform_wind"],
)
def test_truth_flight_the_same_both_ways(tell, monkeypatch, wind):
    scenario = truth_scenario(tell, wind=wind)
    compiled = fly_truth(REPO, "tell", scenario)
    monkeypatch.setenv(native.ENV_SWITCH, "0")
    python = fly_truth(REPO, "tell", scenario)
    records_equal(compiled, python)
    assert compiled.columns["altitude_agl_m"].max() > 3000.0


def test_closed_loop_flight_the_same_both_ways(tell, monkeypatch):
    """Brake commands set between runs, the estimator and the controller on top: every record equal."""
    suite = load_suite(DEFAULT_SUITE)
    setup = FlightComputerSetup(
        preset(DEFAULT_ESTIMATOR, pad_elevation_m=tell.launch.elevation_m),
        ControllerConfig(target_agl_m=tell.target_apogee_agl_m),
        vehicle_model(tell),
        tell.launch.latitude_deg,
        tell.launch.elevation_m,
    )
    scenario = truth_scenario(tell, wind=Wind(speed_mps=3.0, from_deg=90.0))
    compiled = fly(REPO, "tell", scenario, "closed", suite, 4, setup)
    monkeypatch.setenv(native.ENV_SWITCH, "0")
    python = fly(REPO, "tell", scenario, "closed", suite, 4, setup)
    records_equal(compiled.record, python.record)
    assert np.max(compiled.control["command"]) > 0.2  # the brakes did work
    for key in compiled.control:
        assert np.array_equal(compiled.control[key], python.control[key], equal_nan=True), key
    for name in compiled.estimate.columns:
        assert np.array_equal(compiled.estimate.columns[name], python.estimate.columns[name], equal_nan=True), name


class NotAnFdm:
    """A Python object of another size than jsbsim's FGFDMExec."""

    def __init__(self):
        self.a, self.b = 1, 2


def test_the_checks_refuse_what_they_do_not_know(tell, monkeypatch):
    flight = TruthFlight(REPO, "tell", truth_scenario(tell))
    rocket = flight.rocket
    stepper, why = native.native_stepper(rocket._fdm, rocket._read_nodes)
    assert stepper is not None and why == ""

    stepper, why = native.native_stepper(NotAnFdm(), rocket._read_nodes)
    assert stepper is None and "FGFDMExec object size" in why

    stepper, why = native.native_stepper(rocket._fdm, [*rocket._read_nodes[:3], NotAnFdm()])
    assert stepper is None and "FGPropertyNode object size" in why

    import jsbsim

    monkeypatch.setattr(jsbsim, "__version__", "1.4.0")
    stepper, why = native.native_stepper(rocket._fdm, rocket._read_nodes)
    assert stepper is None and "jsbsim 1.4.0" in why

    monkeypatch.setattr(jsbsim, "__version__", native.LAYOUT_VERSION)
    monkeypatch.setitem(native.SYMBOLS, "get", "_ZNK14SGPropertyNode13noSuchFunctionEv")
    stepper, why = native.native_stepper(rocket._fdm, rocket._read_nodes)
    assert stepper is None and "symbols" in why


def test_two_properties_behind_one_pointer_are_refused(tell, monkeypatch):
    """Each property must have a node of its own: words read from the wrong place would not."""
    rocket = TruthFlight(REPO, "tell", truth_scenario(tell)).rocket
    real_words = native._words

    def same_node_everywhere(obj, count):
        words = real_words(obj, count)
        if type(obj).__basicsize__ == native.NODE_OBJECT_BYTES:
            words[3] = real_words(rocket._read_nodes[0], count)[3]
        return words

    monkeypatch.setattr(native, "_words", same_node_everywhere)
    stepper, why = native.native_stepper(rocket._fdm, rocket._read_nodes[:4])
    assert stepper is None and "a node each" in why
