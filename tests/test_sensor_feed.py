"""The closed loop's fast sensor path against its reference, flight by flight, bit for bit.

sim.sensor_feed hands the plain sensors' samples to the compiled estimator steps as arrays; the
reference hands every sample over as a Sample object per step (EstimateRecorder.run). The
faults here send periods back and forth between the two (spikes rejected at the gate, a
barometer that stops, the GPS), and a wind puts a height profile on the truth's stepping.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.loop import fly
from sim.scenario import truth_scenario
from sim.sensor_feed import SensorFeed
from sim.sensors.faults import parse_fault
from sim.sensors.suite import DEFAULT_SUITE, load_suite, with_faults
from sim.wind import Wind
from tests.conftest import REPO
from tests.test_closed_loop import setup_for


def _assert_same_estimate_and_control(fast, reference) -> None:
    """Two flights' estimates (columns, events, health) and control records, to the bit."""
    for name, values in reference.estimate.columns.items():
        assert np.array_equal(fast.estimate.columns[name], values, equal_nan=True), name
    assert fast.estimate.events == reference.estimate.events
    assert fast.estimate.health == reference.estimate.health
    for name, values in reference.control.items():
        assert np.array_equal(fast.control[name], values, equal_nan=True), name


@pytest.mark.parametrize(
    "faults, wind, pad_time_s",
    [
        ((), None, 1.0),
        (("accel:spikes@2-20=5", "baro1:dropout@5", "gps:dropout@8"), Wind(speed_mps=6.0, from_deg=200.0), 1.0),
        # 8 s on the pad: 80 calibration blocks, folded into the older blocks' total as they go
        ((), None, 8.0),
        # faults of every kind in the bank: a dropped accelerometer takes its steps out of the compiled
        # periods; a stuck, a NaN and a saturated barometer and a biased gyro stay in them
        (
            (
                "accel:dropout@6-6.05",
                "baro2:stuck@7-9",
                "baro3:nan@10-12",
                "baro1:saturation@14-14.2",
                "gyro:bias_step@3=0.01",
            ),
            None,
            1.0,
        ),
    ],
)
def test_arrays_to_the_compiled_steps_give_the_sample_lists_flight(tell, monkeypatch, faults, wind, pad_time_s):
    """The compiled pad and flight steps (the C flight code: ts_pad_steps, ts_flight_steps) against the
    Python loop (FlightEstimator.step) fed Sample lists."""
    suite = with_faults(load_suite(DEFAULT_SUITE), [parse_fault(f) for f in faults])
    scenario = truth_scenario(tell, pad_time_s=pad_time_s, **({"wind": wind} if wind is not None else {}))
    fast = fly(REPO, "tell", scenario, "closed", suite, 2, setup_for(tell))
    monkeypatch.setattr(SensorFeed, "arrays_to_compiled_steps", False)
    reference = fly(REPO, "tell", scenario, "closed", suite, 2, setup_for(tell))
    _assert_same_estimate_and_control(fast, reference)
    for name, values in reference.record.columns.items():
        assert np.array_equal(fast.record.columns[name], values, equal_nan=True), name
    for sid, columns in reference.samples.items():
        for name, values in columns.items():
            assert np.array_equal(fast.samples[sid][name], values, equal_nan=True), (sid, name)


@pytest.mark.parametrize(
    "faults",
    [
        (),
        # on the pad: a barometer 300 Pa off for 1.8 s (rejected at the gate and dropped while the others
        # agree; its pad mean took the offset in, so it stays out), a spiking one, a NaN accelerometer
        # and a saturated gyro for 0.1 s, a GPS 80 m off, the accelerometer's and the gyro's samples
        # dropped for 50 ms each (steps without them)
        (
            "baro1:bias_step@-1.8-0=300",
            "baro2:spikes@-1.8-0=400",
            "accel:nan@-1.2--1.1",
            "gyro:saturation@-0.8--0.7",
            "gps:bias_step@-1.5=80",
            "accel:dropout@-1.0--0.95",
            "gyro:dropout@-0.6--0.55",
        ),
    ],
    ids=["clean", "pad_faults"],
)
def test_the_c_pad_and_lift_off_are_the_python_references(tell, monkeypatch, faults):
    """The pad steps with their checks, gate and health rules, the GPS fixes, and the lift-off (the
    calibration's means, p0, the pad temperature, the gyro bias, the aligned attitude, the state
    reset) are the C's (ts_estimator.c's ts_pad_steps and lift_off), which fly on with the flight
    steps; FlightEstimator.step and _lift_off are their reference. The same flight both ways, bit for
    bit, and no Python step at all; with the faults, they acted on the pad."""
    from estimator.flight import FlightEstimator

    suite = with_faults(load_suite(DEFAULT_SUITE), [parse_fault(f) for f in faults])
    scenario = truth_scenario(tell, pad_time_s=2.0)
    python_steps = []
    real_step = FlightEstimator.step
    monkeypatch.setattr(FlightEstimator, "step", lambda self, t, s: (python_steps.append(t), real_step(self, t, s))[1])
    fast = fly(REPO, "tell", scenario, "closed", suite, 2, setup_for(tell))
    flown_in_python = list(python_steps)
    monkeypatch.setattr(FlightEstimator, "compiled_imu_steps", False)
    reference = fly(REPO, "tell", scenario, "closed", suite, 2, setup_for(tell))
    _assert_same_estimate_and_control(fast, reference)
    assert flown_in_python == []
    if faults:
        health = fast.estimate.health
        assert health["baro1"]["rejected"] >= 20 and health["baro1"]["dropped_at_end"]
        assert health["baro2"]["rejected"] > 0 and health["accel"]["invalid"] > 0
        assert health["gyro"]["invalid"] > 0 and health["gps"]["rejected"] > 0


def test_noise_planned_on_in_flight_gives_the_same_flight(tell, monkeypatch):
    """The loop draws the sensors' noise for a horizon and plans on when the flight gets there;
    with a horizon of 3 s (planned on at 2, 5, 11 and 23 s) the flight is the one planned whole."""
    import sim.loop

    suite = with_faults(load_suite(DEFAULT_SUITE), [parse_fault("gps:dropout@8"), parse_fault("accel:spikes@2-20=5")])
    whole = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 5, setup_for(tell))
    monkeypatch.setattr(sim.loop, "PLAN_HORIZON_S", 3.0)
    replanned = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 5, setup_for(tell))
    for name, values in whole.estimate.columns.items():
        assert np.array_equal(replanned.estimate.columns[name], values, equal_nan=True), name
    for name, values in whole.control.items():
        assert np.array_equal(replanned.control[name], values, equal_nan=True), name
    for sid, columns in whole.samples.items():
        for name, values in columns.items():
            assert np.array_equal(replanned.samples[sid][name], values, equal_nan=True), (sid, name)
    assert replanned.faults.keys() == whole.faults.keys()


def test_a_dispersed_flight_whose_gate_drops_a_barometer_flies_the_same(monkeypatch):
    """Campaign flight 3 (default dispersions, seed 1): baro1, a plain sensor, is rejected at the
    gate 41 times and dropped for a while. While it is dropped its samples must go to the Python
    steps; a compiled entry reused past the drop once fed them to the kernel (0.03 m of apogee)."""
    from sim.campaign import CampaignSpec, fly_flight

    spec = CampaignSpec.default(with_oracle=False)
    fast = fly_flight(spec, 3)
    monkeypatch.setattr(SensorFeed, "arrays_to_compiled_steps", False)
    reference = fly_flight(spec, 3)
    assert fast["status"] == reference["status"] == "ok"
    for key in ("apogee_agl_m", "points", "alt_rms_error_m", "alt_max_error_m", "vel_rms_error_mps"):
        assert fast[key] == reference[key], key


def test_the_flight_does_not_depend_on_what_the_banks_memory_held(tell, monkeypatch):
    """The sensor bank's memory is not zeroed when made (sim.sensors.bank.new_memory): with it
    filled with NaN, a flight with faults in the bank, the GPS and its noise planned on in flight
    (a 3 s horizon: new banks, the emitted samples carried over) gives the same samples, estimate
    and control, to the bit."""
    import sim.loop
    import sim.sensors.bank as bank

    monkeypatch.setattr(sim.loop, "PLAN_HORIZON_S", 3.0)
    faults = ("accel:spikes@2-20=5", "baro2:stuck@7-9", "gps:dropout@8-12")
    suite = with_faults(load_suite(DEFAULT_SUITE), [parse_fault(f) for f in faults])
    clean = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 5, setup_for(tell))
    monkeypatch.setattr(bank, "new_memory", lambda rows, columns: np.full((rows, columns), np.nan))
    dirty = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 5, setup_for(tell))
    _assert_same_estimate_and_control(dirty, clean)
    for sid, columns in clean.samples.items():
        for name, values in columns.items():
            assert np.array_equal(dirty.samples[sid][name], values, equal_nan=True), (sid, name)


@pytest.mark.parametrize("steps_held", [None, 1], ids=["full_work_memory", "work_memory_for_one_step"])
def test_the_flight_does_not_depend_on_what_the_periods_work_memory_held(tell, monkeypatch, steps_held):
    """A period's compiled sensor side works in memory made once per stretch (sim.sensors.bank.
    PeriodWork), not in arrays of its own. With that memory filled with garbage (NaN, True, -7)
    before every stretch, or so small that each period makes its own arrays again, a flight gives
    the same samples, estimate and control, to the bit, and Python finishes no period of it (a
    stale sample would send a period back to Python, which flies it exactly: only the count shows
    it). The flight without faults: this flight computer's C takes every step of it."""
    import sim.sensor_feed
    import sim.sensors.bank as bank

    finished_in_python = []
    finish_period = SensorFeed.finish_period
    monkeypatch.setattr(
        SensorFeed, "finish_period", lambda feed, *a: (finished_in_python.append(1), finish_period(feed, *a))[1]
    )
    suite = load_suite(DEFAULT_SUITE)
    clean = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 5, setup_for(tell))
    assert finished_in_python == []

    def garbage_work(n_sensors, steps, n_baro):
        work = bank.period_work(n_sensors, steps if steps_held is None else steps_held, n_baro)
        for array in work:
            array.fill(True if array.dtype == np.bool_ else -7 if array.dtype == np.int64 else np.nan)
        return work

    monkeypatch.setattr(sim.sensor_feed, "period_work", garbage_work)
    dirty = fly(REPO, "tell", truth_scenario(tell), "closed", suite, 5, setup_for(tell))
    assert finished_in_python == []
    _assert_same_estimate_and_control(dirty, clean)
    for sid, columns in clean.samples.items():
        for name, values in columns.items():
            assert np.array_equal(dirty.samples[sid][name], values, equal_nan=True), (sid, name)
