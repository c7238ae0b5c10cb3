"""Compiled stretches of closed-loop periods (sim.compiled_periods) against flying every period
from Python (CompiledPeriods.enabled = False), bit for bit: the truth, the samples, the estimate
and the control. The cases send the loop in and out of the stretches every way it can go: GPS
fixes, a GPS that stops, the pad and the rail, a command delay that lands inside a period, no delay at all, a slower
controller, a short noise plan, dispersed campaign flights (one with a barometer rejected at the
gate inside stretches), and faulted sensors (in the stretches too)."""

from __future__ import annotations

import numpy as np
import pytest

import sim.loop
from airbrake.computer import STATE_CODES
from sim.compiled_periods import CompiledPeriods
from sim.loop import fly
from sim.scenario import truth_scenario
from sim.sensors.faults import parse_fault
from sim.sensors.suite import DEFAULT_SUITE, load_suite, with_faults
from sim.wind import Wind
from tests.conftest import REPO
from tests.test_closed_loop import setup_for


def counted(monkeypatch) -> dict:
    """Count what the stretches do during the next flights."""
    seen = {"stretches": 0, "periods": 0, "unfinished": 0}
    run = CompiledPeriods.run

    def counting(self, *args):
        flown, partial = run(self, *args)
        seen["stretches"] += flown > 0
        seen["periods"] += flown
        seen["unfinished"] += partial is not None
        return flown, partial

    monkeypatch.setattr(CompiledPeriods, "run", counting)
    return seen


def assert_same_flight(fast, reference) -> None:
    for name, values in reference.record.columns.items():
        assert np.array_equal(fast.record.columns[name], values, equal_nan=True), name
    assert fast.record.events == reference.record.events
    for name, values in reference.control.items():
        assert np.array_equal(fast.control[name], values, equal_nan=True), name
    for name, values in reference.estimate.columns.items():
        assert np.array_equal(fast.estimate.columns[name], values, equal_nan=True), name
    assert fast.estimate.events == reference.estimate.events
    assert fast.estimate.health == reference.estimate.health
    for sid, columns in reference.samples.items():
        for name, values in columns.items():
            assert np.array_equal(fast.samples[sid][name], values, equal_nan=True), (sid, name)


CASES = {
    "nominal": ((), {}, {}),
    "gps_lost_in_wind": (("gps:dropout@8",), {"wind": Wind(speed_mps=6.0, from_deg=200.0)}, {}),
    "delay_inside_a_period": ((), {}, {"delay_s": 0.0153}),  # off the 1 ms grid, too
    "no_delay": ((), {}, {"delay_s": 0.0}),
    "controller_at_50_hz": ((), {"time_after_apogee_s": 0.3}, {"rate_hz": 50.0, "delay_s": 0.02}),
    # the pad and the rail are flown in stretches too: a longer pad, a vertical rail
    "vertical_rail_long_pad": ((), {"rail_elevation_deg": 90.0, "pad_time_s": 3.0}, {}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_stretches_fly_the_python_loops_flight(tell, monkeypatch, case):
    faults, scenario_options, controller = CASES[case]
    suite = with_faults(load_suite(DEFAULT_SUITE), [parse_fault(f) for f in faults])
    scenario = truth_scenario(tell, **scenario_options)
    seen = counted(monkeypatch)
    fast = fly(REPO, "tell", scenario, "closed", suite, 3, setup_for(tell, **controller))
    monkeypatch.setattr(CompiledPeriods, "enabled", False)
    reference = fly(REPO, "tell", scenario, "closed", suite, 3, setup_for(tell, **controller))
    assert_same_flight(fast, reference)
    periods = len(reference.control["time_s"])
    assert seen["periods"] > 0.95 * periods  # nearly all the flight was flown in stretches
    # the GPS is a bank sensor: its fixes (about 1 Hz, taken by the estimate) no longer end a
    # stretch, nor does the lift-off (the stretch flies on in the flight state the C pad steps
    # hand over): a flight is one stretch
    assert seen["stretches"] == 1 and seen["unfinished"] == 0
    assert fast.estimate.columns["used_gps"].sum() >= (3 if faults else 10)


def test_faulted_sensors_fly_in_the_stretches_as_in_the_python_loop(tell, monkeypatch):
    """Faults are planned data inside the bank (sim.sensors.fault_plan): a spiking accelerometer and
    a barometer that drops out fly in the compiled stretches (before, each of their samples was a
    Python period), and the flight is the Python loop's to the bit."""
    suite = with_faults(load_suite(DEFAULT_SUITE), [parse_fault(f) for f in ("accel:spikes@2-20=5", "baro1:dropout@5")])
    seen = counted(monkeypatch)
    fast = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 3, setup_for(tell))
    monkeypatch.setattr(CompiledPeriods, "enabled", False)
    reference = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 3, setup_for(tell))
    assert_same_flight(fast, reference)
    assert seen["periods"] > 0.8 * len(reference.control["time_s"])


def one_stretch_against_the_python_reference(tell, monkeypatch, suite):
    """Fly `suite` closed-loop in stretches and as the all-Python reference (every period from
    Python, every estimator step FlightEstimator.step); require the same flight to the bit, one
    stretch and no Python estimator step. Returns (stretches' flight, reference)."""
    from estimator.flight import FlightEstimator

    seen = counted(monkeypatch)
    python_steps = []
    real_step = FlightEstimator.step
    monkeypatch.setattr(FlightEstimator, "step", lambda self, t, s: (python_steps.append(t), real_step(self, t, s))[1])
    fast = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 3, setup_for(tell))
    flown_in_python = list(python_steps)
    monkeypatch.setattr(CompiledPeriods, "enabled", False)
    monkeypatch.setattr(FlightEstimator, "compiled_imu_steps", False)
    reference = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 3, setup_for(tell))
    assert_same_flight(fast, reference)
    assert flown_in_python == [] and seen["stretches"] == 1 and seen["unfinished"] == 0
    return fast, reference


def test_steps_whose_imu_samples_a_fault_dropped_fly_in_the_stretch_as_pythons_estimator_flies_them(tell, monkeypatch):
    """A step without an accelerometer or a gyro sample (a fault dropped it) is the C's too
    (ts_flight_steps: a NaN time, no sample): the flight stays one stretch, no estimator step is
    Python's, and it is the Python reference's flight to the bit (every period flown from Python,
    every estimator step FlightEstimator.step). Before, each such period was finished in Python."""
    faults = ("accel:dropout@10-10.3", "gyro:dropout@12-12.05", "accel:dropout@2.0-2.01")  # boost and coast
    suite = with_faults(load_suite(DEFAULT_SUITE), [parse_fault(f) for f in faults])
    fast, reference = one_stretch_against_the_python_reference(tell, monkeypatch, suite)
    dropped = (reference.estimate.columns["time_s"] > 10.0) & (reference.estimate.columns["time_s"] < 10.3)
    assert not reference.estimate.columns["used_accel"][dropped].any()  # the steps had no accelerometer


def test_a_magnetometer_the_estimator_does_not_take_is_recorded_without_ending_a_stretch(tell, monkeypatch, tmp_path):
    """The optional magnetometer is outside the bank and no estimator takes it: its samples are
    recorded (emitted from the truth rows when Python next runs, and at the flight's end), so the
    flight stays one stretch with no Python estimator step. Before, each of its 100 Hz samples
    ended a stretch and its period was Python's. The flight and its samples are the reference's
    (every period from Python, every estimator step FlightEstimator.step) to the bit."""
    text = DEFAULT_SUITE.read_text()
    start = text.index("[sensors.mag]")
    enabled = text[:start] + text[start:].replace("enabled = false", "enabled = true", 1)
    (tmp_path / "with_mag.toml").write_text(enabled)
    suite = load_suite(tmp_path / "with_mag.toml")
    assert "mag" in [s.spec.id for s in suite.sensors]
    fast, reference = one_stretch_against_the_python_reference(tell, monkeypatch, suite)
    t_mag = fast.samples["mag"]["time_s"]
    t_end = fast.record.columns["time_s"][-1]
    assert len(t_mag) == pytest.approx(100.0 * (t_end - t_mag[0]), abs=2)  # 100 Hz to the end
    assert "mag" not in fast.estimate.health


def test_the_no_data_rule_is_applied_inside_the_stretch_as_the_python_loop_applies_it(tell, monkeypatch):
    """Every sensor drops out at 5 s: 1.5 s later the no-data rule closes the brakes
    (airbrake.computer.no_data_holds_closed, on the C state's last accepted sample). The stretch
    applies it itself: the flight is one stretch with no Python estimator step, and the Python
    reference's flight to the bit. Before, the stretch stopped where the rule would act and Python
    applied it."""
    suite = load_suite(DEFAULT_SUITE)
    suite = with_faults(suite, [parse_fault(f"{s.spec.id}:dropout@5") for s in suite.sensors])
    fast, reference = one_stretch_against_the_python_reference(tell, monkeypatch, suite)
    c = reference.control
    held = np.asarray(c["state"]) == STATE_CODES["no_data"]
    assert held.any() and np.all(np.asarray(c["time_s"])[held] > 6.5)
    assert np.all(np.asarray(c["command"])[held] == 0.0)


def test_a_short_noise_plan_ends_stretches_where_it_is_planned_on(tell, monkeypatch):
    suite = with_faults(load_suite(DEFAULT_SUITE), [parse_fault("gps:dropout@3")])  # no GPS fix after 3 s
    monkeypatch.setattr(sim.loop, "PLAN_HORIZON_S", 3.0)
    seen = counted(monkeypatch)
    fast = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 5, setup_for(tell))
    monkeypatch.setattr(CompiledPeriods, "enabled", False)
    reference = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 5, setup_for(tell))
    assert_same_flight(fast, reference)
    assert seen["periods"] > 0.8 * len(reference.control["time_s"])


def test_a_dispersed_campaign_flight_flies_the_same(monkeypatch):
    from sim.campaign import CampaignSpec, fly_flight

    spec = CampaignSpec.default(with_oracle=False)
    for index in (0, 4):
        seen = counted(monkeypatch)
        fast = fly_flight(spec, index)
        if index == 4:  # its samples rejected at the gate (22 periods' worth) are the C's health rules'
            assert seen["periods"] > 1500
        monkeypatch.setattr(CompiledPeriods, "enabled", False)
        reference = fly_flight(spec, index)
        monkeypatch.setattr(CompiledPeriods, "enabled", True)
        assert fast["status"] == reference["status"] == "ok"
        for key in (
            "apogee_agl_m",
            "apogee_official_agl_m",
            "points",
            "alt_rms_error_m",
            "alt_max_error_m",
            "vel_rms_error_mps",
        ):
            assert fast[key] == reference[key], (index, key)


def test_a_closed_flight_too_short_for_apogee_is_a_clear_error(tell):
    """The stretch hands the period that would overfill the record to Python, which raises."""
    from sim.errors import TellsimError

    with pytest.raises(TellsimError, match="did not reach apogee within max_time_s = 6.0 s"):
        fly(REPO, "tell", truth_scenario(tell, max_time_s=6.0), "closed", load_suite(DEFAULT_SUITE), 3, setup_for(tell))


@pytest.mark.parametrize("wind", [None, Wind(speed_mps=7.0, from_deg=120.0)], ids=["calm", "wind"])
def test_oracle_stretches_fly_the_python_loops_flight(tell, monkeypatch, wind):
    """The oracle's decision from the truth's last row (height above the pad, vertical speed, the
    horizontal airspeed) and the true pad air, compiled."""
    suite = load_suite(DEFAULT_SUITE)
    scenario = truth_scenario(tell, **({"wind": wind} if wind is not None else {}))
    seen = counted(monkeypatch)
    fast = fly(REPO, "tell", scenario, "oracle", suite, 3, setup_for(tell))
    monkeypatch.setattr(CompiledPeriods, "enabled", False)
    reference = fly(REPO, "tell", scenario, "oracle", suite, 3, setup_for(tell))
    assert_same_flight(fast, reference)
    assert seen["periods"] > 0.8 * len(reference.control["time_s"])
    assert np.max(fast.control["command"]) > 0.2
