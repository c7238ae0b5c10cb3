"""Estimators on a simulated flight: the issue's acceptance bar, failures, and the boundary
between the flight computer and the world."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from estimator import barometric
from estimator.config import EstimatorConfig, config_from_mapping, load_config
from estimator.errors import EstimatorConfigError
from estimator.presets import DEFAULT_ESTIMATOR, PRESETS, preset
from sim.atmosphere import Atmosphere
from sim.estimation import estimate_metrics, flops_per_step, run_estimator
from sim.estimator_study import offset_experiment
from sim.sensors.faults import parse_fault
from sim.sensors.sampling import sample_suite
from sim.sensors.suite import DEFAULT_SUITE, load_suite, with_faults
from tests.conftest import REPO

PAD_M = 1401.0  # Tell's launch site (aircraft/tell/rocket.toml)


@pytest.fixture(scope="module")
def run(flights):
    suite = load_suite(DEFAULT_SUITE)
    record = flights("nominal")
    cache = {}

    def go(name=DEFAULT_ESTIMATOR, faults=(), **overrides):
        key = (name, tuple(faults), tuple(sorted(overrides.items())))
        if key not in cache:
            faulty = with_faults(suite, [parse_fault(f) for f in faults])
            samples = sample_suite(faulty, record, seed=1)
            config = preset(name, pad_elevation_m=PAD_M, **overrides)
            est = run_estimator(config, faulty, samples, record)
            cache[key] = (est, faulty, samples, config)
        return cache[key]

    return go


def window_errors(est, record, start_after_burnout_s=1.0):
    c = record.columns
    t = est.columns["time_s"]
    window = (t >= record.events["burnout_time_s"] + start_after_burnout_s) & (t <= record.events["apogee_time_s"])
    alt = est.columns["h_m"] - np.interp(t, c["time_s"], c["altitude_agl_m"])
    vel = est.columns["v_mps"] - np.interp(t, c["time_s"], -c["v_down_mps"])
    return np.abs(alt[window]), np.abs(vel[window])


def test_default_estimator_meets_the_thesis_requirements(run, flights):
    record = flights("nominal")
    est, suite, samples, config = run()
    alt, vel = window_errors(est, record)
    assert alt.max() < 2.0 and vel.max() < 1.0
    mean_flops, max_flops = flops_per_step(config, suite, samples, record)
    assert 50 < mean_flops <= max_flops < 5000
    # it finds the flight's events from the data alone
    assert abs(est.events["launch_time_s"] - 0.0) < 0.05
    assert abs(est.events["apogee_time_s"] - record.events["apogee_time_s"]) < 0.1


def test_gps_and_a_barometer_failed_stays_within_5_m(run, flights):
    est, *_ = run(faults=("gps:dropout@2", "baro1:dropout@2"))
    alt, _ = window_errors(est, flights("nominal"), 0.0)
    assert alt.max() < 5.0


def test_accelerometer_failed_degrades_but_does_not_diverge(run, flights):
    nominal, *_ = run()
    est, *_ = run(faults=("accel:dropout@2",))
    alt, vel = window_errors(est, flights("nominal"), 0.0)
    alt_nominal, _ = window_errors(nominal, flights("nominal"), 0.0)
    assert alt.max() < 30.0 and np.all(np.isfinite(est.columns["h_m"]))
    assert alt.mean() > alt_nominal.mean()  # it does lose something
    assert est.health["accel"]["used"] < nominal.health["accel"]["used"]


@pytest.mark.parametrize("sensor", ["accel", "gyro", "baro1", "baro2", "baro3", "gps"])
def test_nan_spikes_and_saturation_never_reach_the_state(run, flights, sensor):
    """NaN, spikes, and half a second pinned at full scale in the coast (a saturated sample says
    nothing: a gyro at full scale for 25 ms turned the attitude by 100 degrees)."""
    record = flights("nominal")
    nominal, *_ = run()
    size = {"accel": 50.0, "gyro": 5.0, "gps": 200.0}.get(sensor, 500.0)
    for fault in (f"{sensor}:nan@4", f"{sensor}:spikes@1={size:g}", f"{sensor}:saturation@9-9.5"):
        est, *_ = run(faults=(fault,))
        states = np.column_stack([est.columns[k] for k in est.columns if not k.startswith("used_")])
        assert np.all(np.isfinite(states)), fault
        alt, _ = window_errors(est, record, 0.0)
        alt_nominal, _ = window_errors(nominal, record, 0.0)
        if fault.startswith(("accel:nan", "accel:saturation")):
            # NaN from the only accelerometer is losing it: the accelerometer-failed bound applies
            assert alt.max() < 30.0, fault
        else:
            assert alt.max() < alt_nominal.max() + 1.0, fault


def test_h_infinity_with_theta_zero_is_the_kalman_filter(run):
    # gating and transonic de-weighting off: the H-infinity core decides them on the prior of the
    # step, the sequential Kalman core on the prior updated by the samples before; the maths is the same
    same = dict(gate_nis=1e12, baro_deweight_mach=100.0)
    kf, *_ = run("offset_attitude", **same)
    hinf, *_ = run("hinf", hinf_theta=0.0, **same)
    # information form (one inverse per step) vs sequential scalar updates: equal up to rounding
    assert np.allclose(hinf.columns["h_m"], kf.columns["h_m"], rtol=1e-6, atol=1e-3)  # < 1 mm
    assert np.allclose(hinf.columns["h_var"], kf.columns["h_var"], rtol=1e-5, atol=1e-10)
    theta, *_ = run("hinf", **same)
    assert not np.allclose(theta.columns["h_var"], kf.columns["h_var"], rtol=1e-3)  # theta > 0 differs


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_flies_within_bounds(run, flights, name):
    est, suite, samples, config = run(name)
    alt, _ = window_errors(est, flights("nominal"), 0.0)
    # a sanity bound, not a requirement: the thesis's simpler variants (axial projection, no
    # offset) are meant to be worse; none may diverge
    assert alt.max() < 20.0, name


def test_the_costliest_preset_stays_within_the_flop_budget(run, flights):
    _, suite, samples, config = run("ukf")
    assert flops_per_step(config, suite, samples, flights("nominal"))[1] < 5000


def test_offset_experiment_shows_the_point_mass_degrading_and_the_offset_model_holding(flights):
    rows = offset_experiment(load_suite(DEFAULT_SUITE), flights("nominal"), PAD_M, factors=(1, 8))  # the ends
    by = {(r["estimator"], r["offset_factor"]): r["mean_error_m"] for r in rows}
    assert by[("point_mass", 8)] > 3 * by[("point_mass", 1)]
    assert by[("offset", 8)] < 1.5 * by[("offset", 1)] + 0.5
    assert by[("offset", 8)] < by[("point_mass", 8)] / 3


def test_barometric_formula_agrees_with_the_simulators_atmosphere():
    """Two independent implementations: the flight computer's (estimator/barometric.py) and the
    world's (sim/atmosphere.py), through geometric heights."""
    atm = Atmosphere.isa(PAD_M)
    p0, t0 = atm.pressure_pa(PAD_M), atm.temperature_k(PAD_M)
    for h in (10.0, 500.0, 3300.0):
        p = atm.pressure_pa(PAD_M + h)
        big_h = barometric.height_at(p, p0, t0)
        assert barometric.geometric_above_pad(big_h, PAD_M) == pytest.approx(h, rel=1e-9)
        assert barometric.pressure_at(barometric.geopotential_above_pad(h, PAD_M), p0, t0) == pytest.approx(
            p, rel=1e-12
        )
        # and without the geopotential conversion the height would be off by metres at apogee
        if h > 3000:
            assert abs(big_h - h) > 2.0


@pytest.mark.parametrize(
    "mapping, match",
    [
        ({"estimator": {"modle": "offset"}}, "estimator.modle: unknown key"),
        ({"estimator": {"model": "kite"}}, "model must be one of"),
        ({"process_noise": {"coast": {"jerk": -1.0}}}, "process_noise.coast.jerk must be a positive"),
        ({"process_noise": {"coast": {"matrix": [[1.0, 2.0], [2.0, 1.0]]}}}, "not|positive definite"),
        ({"process_noise": {"coast": {"matrix": [[1.0]]}}}, "must be 2x2"),
        ({"measurement_std": {"boost": {"baro_pa": 0.0}}}, "measurement_std.boost.baro_pa must be a positive"),
        ({"measurement_std": {"landing": {"baro_pa": 1.0}}}, "unknown phase"),
        ({"estimator": {"filter": "ukf", "model": "pitch", "projection": "pitch"}}, "must be offset or point_mass"),
    ],
)
def test_bad_estimator_configuration_is_a_clear_error(mapping, match):
    with pytest.raises(EstimatorConfigError, match=match):
        config_from_mapping(mapping, EstimatorConfig())


def test_unknown_estimator_and_config_file_errors(tmp_path):
    with pytest.raises(EstimatorConfigError, match="unknown estimator 'kalmann'"):
        preset("kalmann")
    with pytest.raises(EstimatorConfigError, match="not found"):
        load_config(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[estimator]\ngate_nis = -3.0\n")
    with pytest.raises(EstimatorConfigError, match=f"{re.escape(str(bad))}: gate_nis must be a positive"):
        load_config(bad)


def test_the_q_schedule_preset_loads_its_shipped_file():
    config = preset("offset_q_schedule")
    assert len(config.q_schedule_time_s) > 100 and max(config.q_schedule_jerk) > 100 * min(config.q_schedule_jerk)


def test_the_flight_computer_never_imports_the_world():
    for package in ("estimator", "airbrake"):
        for path in (REPO / package).rglob("*.py"):
            text = path.read_text()
            assert not re.search(r"^\s*(from|import)\s+sim\b", text, re.M), path


def _faulted_run(flights, flight: str, suite_file, faults, estimator: str, seed: int):
    """(suite with the faults, its samples over the truth flight, the flight, the estimator's config)."""
    suite = with_faults(load_suite(suite_file), [parse_fault(f) for f in faults])
    record = flights(flight)
    return suite, sample_suite(suite, record, seed=seed), record, preset(estimator, pad_elevation_m=PAD_M)


def _python_steps(monkeypatch) -> list[float]:
    """The times of the steps FlightEstimator.step (the Python reference) takes from now on."""
    from estimator.flight import FlightEstimator

    times = []
    real_step = FlightEstimator.step
    monkeypatch.setattr(FlightEstimator, "step", lambda self, t, s: (times.append(t), real_step(self, t, s))[1])
    return times


@pytest.mark.parametrize(
    "faults, suite_file, expect",
    [
        # baro1 off by 300 Pa (~30 m) from 6 s: rejected, then dropped (baro2 and baro3 agree); baro2 spiking
        (("baro1:bias_step@6=300", "baro2:spikes@4-20=400"), DEFAULT_SUITE, "dropped"),
        # the only barometer left off by 500 Pa (the others and the GPS silent from 5 s): forced
        (("baro1:bias_step@8=500", "baro2:dropout@5", "baro3:dropout@5", "gps:dropout@5"), DEFAULT_SUITE, "forced"),
        # the GPS off by 80 m (and 80 m/s) from 6 s: its fixes rejected, then dropped (the barometers agree)
        (("gps:bias_step@6=80",), DEFAULT_SUITE, "dropped"),
    ],
    ids=["drop", "force", "gps_drop"],
)
def test_the_c_health_rules_are_the_python_references(flights, monkeypatch, faults, suite_file, expect):
    """The gate's health rules (drop, readmit, force) run in the C flight steps
    (estimator/c/ts_estimator.c's gate_rule); FlightEstimator._gate is their reference. The same
    samples both ways give the same estimate to the bit and the same health, and the faults did
    act: samples were rejected and a barometer was dropped or forced."""
    from estimator.flight import FlightEstimator

    suite, samples, record, config = _faulted_run(flights, "nominal", suite_file, faults, DEFAULT_ESTIMATOR, 3)
    steps = _python_steps(monkeypatch)
    compiled = run_estimator(config, suite, samples, record)
    python_steps = len(steps)
    monkeypatch.setattr(FlightEstimator, "compiled_imu_steps", False)
    python = run_estimator(config, suite, samples, record)
    for key, values in python.columns.items():
        assert np.array_equal(compiled.columns[key], values, equal_nan=True), key
    assert compiled.events == python.events and compiled.health == python.health
    baro = faults[0][: faults[0].index(":")]
    assert compiled.health[baro]["rejected"] >= config.drop_after  # the rule acted
    # dropped while the others agree; forced (followed, never dropped) when it is the only one
    assert compiled.health[baro]["dropped_at_end"] == (expect == "dropped")
    # the rejections were the C's: the Python steps are the pad's, the GPS fixes' and a few more
    assert python_steps < len(steps) / 4


def test_metrics_settling_time_is_inf_when_never_settled(run, flights):
    est, *_ = run()
    record = flights("nominal")
    shifted = type(est)({**est.columns, "h_m": est.columns["h_m"] + 5.0}, est.states, est.events, est.health)
    assert math.isinf(estimate_metrics(shifted, record)["settling_time_s"])
    assert estimate_metrics(est, record)["settling_time_s"] < 1.0


@pytest.mark.parametrize(
    "name, faults",
    [
        (DEFAULT_ESTIMATOR, ()),
        (DEFAULT_ESTIMATOR, ("accel:spikes@2-20=5", "gyro:stuck@9-9.5", "accel:bias_step@1.5=2", "gyro:nan@12-12.2")),
        # steps without an accelerometer or a gyro sample (dropped): the C's too, from Sample lists
        (DEFAULT_ESTIMATOR, ("accel:dropout@6-6.2", "gyro:dropout@7-7.1", "accel:dropout@2.5-2.52")),
        ("offset_attitude", ("gps:dropout@5-30", "accel:saturation@3-3.1")),
    ],
)
def test_compiled_imu_steps_give_the_python_loops_estimate_bit_for_bit(flights, monkeypatch, name, faults):
    """The C flight code (ts_flight_steps) runs the plain IMU steps; FlightEstimator.step is its reference. Both
    over the same samples, with faults that send steps back and forth between them."""
    from estimator.flight import FlightEstimator

    suite, samples, record, config = _faulted_run(flights, "crosswind_7", DEFAULT_SUITE, faults, name, 4)
    python_steps = _python_steps(monkeypatch)
    compiled = run_estimator(config, suite, samples, record)
    if name == DEFAULT_ESTIMATOR:
        # in flight the C takes every step (its checks skip the bad samples, stuck, NaN or saturated,
        # its gate rules the rejected ones, and it takes the GPS fixes); this record's pad is 20 ms,
        # shorter than the three calibration blocks the C's lift-off needs, so the lift-off step is
        # Python's (tests/test_sensor_feed.py has the C's)
        lift_off_step_s = compiled.events["launch_time_s"] + 4 * config.dt_s  # detected on the 5th sample
        assert [t for t in python_steps if t > lift_off_step_s + 1e-9] == []
    monkeypatch.setattr(FlightEstimator, "compiled_imu_steps", False)
    python = run_estimator(config, suite, samples, record)
    assert compiled.columns.keys() == python.columns.keys()
    for key, values in python.columns.items():
        assert np.array_equal(compiled.columns[key], values, equal_nan=True), key
    assert compiled.events == python.events and compiled.health == python.health


def test_the_pad_calibration_in_fixed_memory_gives_the_block_lists_means():
    """_Calibration keeps the total of every block but the newest two, and those two (fixed memory,
    as the C's pad state); its means are those of all the 100 ms blocks kept as a list, summed in
    block order, to the bit: with the two newest dropped and with none, after 1 to 40 blocks."""
    from estimator.flight import BLOCK_S, _Calibration

    rng = np.random.default_rng(7)
    for n_blocks in (1, 2, 3, 4, 40):
        cal, blocks = _Calibration(), []
        t = -5.0
        for _ in range(n_blocks):
            blocks.append({})
            for _ in range(int(rng.integers(1, 30))):
                key = str(rng.choice(["accel", "gyro", "baro1"]))
                values = [float(v) for v in rng.normal(size=3 if key != "baro1" else 2) * 1e3]
                cal.add(t, key, values)
                entry = blocks[-1].setdefault(key, [0, None])
                entry[0] += 1
                entry[1] = values if entry[1] is None else [a + b for a, b in zip(entry[1], values)]
                t += 0.001
            t = -5.0 + len(blocks) * BLOCK_S + 1e-6  # the next sample opens the next block
        for drop in (2, 0):
            use = blocks[: len(blocks) - drop] if len(blocks) > drop else blocks[:1]
            totals = {}
            for block in use:
                for key, (n, values) in block.items():
                    if key in totals:
                        totals[key] = [totals[key][0] + n, [a + b for a, b in zip(totals[key][1], values)]]
                    else:
                        totals[key] = [n, list(values)]
            expected = {key: [v / n for v in values] for key, (n, values) in totals.items()}
            assert cal.means(drop_newest=drop) == expected, (n_blocks, drop)


@pytest.mark.parametrize("compiled_steps", [True, False], ids=["c_steps", "python_steps"])
def test_the_estimate_does_not_depend_on_what_the_recorders_memory_held(flights, monkeypatch, compiled_steps):
    """EstimateRecorder's log is not zeroed when made: every row it counts is written whole, by the C
    steps or by add() (which writes each sensor's used flag, 0 or 1). With its memory filled with
    NaN first, the estimate is the same to the bit, the C steps' and the Python loop's alike."""
    from estimator.flight import FlightEstimator
    from sim.estimation import EstimateRecorder

    faults = ("accel:dropout@6-6.2", "gyro:dropout@7-7.1", "baro1:bias_step@6=300")
    suite, samples, record, config = _faulted_run(flights, "crosswind_7", DEFAULT_SUITE, faults, DEFAULT_ESTIMATOR, 4)
    monkeypatch.setattr(FlightEstimator, "compiled_imu_steps", compiled_steps)
    clean = run_estimator(config, suite, samples, record)
    made = EstimateRecorder.__init__

    def made_on_garbage(self, *args, **kwargs):
        made(self, *args, **kwargs)
        self.log.fill(np.nan)

    monkeypatch.setattr(EstimateRecorder, "__init__", made_on_garbage)
    dirty = run_estimator(config, suite, samples, record)
    assert clean.columns.keys() == dirty.columns.keys()
    for key, values in clean.columns.items():
        assert np.array_equal(dirty.columns[key], values, equal_nan=True), key
    assert any(np.any(clean.columns[key] == 0.0) for key in clean.columns if key.startswith("used_"))
