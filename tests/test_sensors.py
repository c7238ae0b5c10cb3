"""Sensor models against truth and closed forms; suite files; faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.errors import TellsimError
from sim.sensors.fault_plan import plan_faults
from sim.sensors.fault_plan_kernels import apply_fault_plan
from sim.sensors.faults import Fault, parse_fault
from sim.sensors.models import KINDS
from sim.sensors.sampling import realised_faults, sample_suite, sensor_rng
from sim.sensors.suite import DEFAULT_SUITE, SUITES_DIR, load_suite, with_faults

G0 = 9.80665


def write_suite(tmp_path, body, name="s.toml"):
    path = tmp_path / name
    path.write_text('[suite]\nname = "t"\n\n' + body)
    return path


WHITE_ACCEL = """
[sensors.acc]
kind = "accelerometer"
rate_hz = 1000.0
noise_density_per_rthz = 7.355e-4
bandwidth_hz = 250.0
range = 392.0
"""


def test_accelerometer_pad_and_coast(tmp_path, flights):
    record = flights("nominal")
    (acc,) = load_suite(write_suite(tmp_path, WHITE_ACCEL)).sensors
    s = acc.sample(record, np.random.default_rng(5))
    pad = s["time_s"] < -0.1
    g = np.linalg.norm([record.columns[f"specific_force_{a}_mps2"][0] for a in "xyz"])
    expected_x = g * math.sin(math.radians(84.0))
    sigma = 7.355e-4 * math.sqrt(250.0)
    assert s["accel_x_mps2"][pad].mean() == pytest.approx(expected_x, abs=5 * sigma / math.sqrt(pad.sum()))
    coast = (s["time_s"] > 8.0) & (s["time_s"] < 9.0)
    # coast: drag deceleration of a few m/s^2, nowhere near -1 g
    assert -6.0 < s["accel_x_mps2"][coast].mean() < -0.5
    ideal = acc.ideal(record, s["time_s"])
    noise = s["accel_x_mps2"] - ideal["accel_x_mps2"]
    assert np.std(noise) == pytest.approx(sigma, rel=0.10)


def test_barometers_sample_at_their_rates_and_give_back_the_altitude(flights):
    record = flights("nominal")
    suite = load_suite(DEFAULT_SUITE)
    samples = sample_suite(suite, record, seed=3)
    for sensor in suite.sensors:
        if sensor.spec.kind == "barometer":
            t = samples[sensor.spec.id]["time_s"]
            assert np.allclose(np.diff(t), 1.0 / sensor.spec.rate_hz, rtol=0, atol=1e-9)
    baro = samples["baro3"]  # white noise only (no coloured model)
    t_g, p_g = record.columns["temperature_k"][0], record.columns["pressure_pa"][0]
    # invert p = p_g (T/T_g)^(g0 M/(R L)) with L = 0.0065 (the scenario's ISA)
    exponent = G0 * 0.0289644 / (8.314462618 * 0.0065)
    dH = t_g / 0.0065 * (1 - (baro["pressure_pa"] / p_g) ** (1 / exponent))  # geopotential
    c = record.columns
    r0, h0 = 6356766.0, c["altitude_msl_m"][0]  # p_g, T_g are the truth at the CG on the pad
    H = r0 * h0 / (r0 + h0) + dH
    height = r0 * H / (r0 - H) - h0  # geometric, above the CG's pad position
    at = lambda col: np.interp(baro["time_s"], c["time_s"], c[col])  # noqa: E731
    # the sensor sits (cg - 1.02 m) ahead of the CG along the body axis
    truth = at("altitude_agl_m") + (at("cg_x_m") - 1.02) * np.cos(np.radians(at("pitch_from_vertical_deg")))
    err = height - truth
    # below Mach 0.5 the static-port error is zero (the suite's cp curve); 1.3 Pa of white noise
    # is ~0.12 m near the ground, ~0.17 m at 3 km
    subsonic = at("mach") < 0.5
    assert subsonic.sum() > 400  # of 667 samples at 25 Hz
    assert abs(np.mean(err[subsonic])) < 0.05
    assert np.std(err[subsonic]) < 0.25


def test_static_port_error_is_cp_times_dynamic_pressure(tmp_path, flights):
    record = flights("nominal")
    body = """
[sensors.b]
kind = "barometer"
rate_hz = 100.0
noise_std = 0.0
range = [30000.0, 110000.0]
temperature_noise_std_k = 0.0
static_port = { mach = [0.0, 0.6, 1.0], cp = [0.0, 0.0, -0.02] }
"""
    (with_port,) = load_suite(write_suite(tmp_path, body)).sensors
    (without,) = load_suite(write_suite(tmp_path, body.replace("static_port", "# static_port"), "b.toml")).sensors
    a = with_port.sample(record, np.random.default_rng(0))
    b = without.sample(record, np.random.default_rng(0))
    c = record.columns
    mach = np.interp(a["time_s"], c["time_s"], c["mach"])
    qbar = np.interp(a["time_s"], c["time_s"], c["dynamic_pressure_pa"])
    cp = np.where(mach > 0.6, -0.02 * (mach - 0.6) / 0.4, 0.0)  # the same table, written out
    assert np.allclose(a["pressure_pa"] - b["pressure_pa"], cp * qbar, atol=1e-6)
    assert (a["pressure_pa"] - b["pressure_pa"]).min() < -100.0  # Tell reaches Mach 0.87


def test_same_seed_same_samples_and_independent_streams(flights):
    record = flights("nominal")
    suite = load_suite(DEFAULT_SUITE)
    a, b, c = (sample_suite(suite, record, seed) for seed in (1, 1, 2))
    assert all(np.array_equal(a["baro1"][k], b["baro1"][k]) for k in a["baro1"])
    assert not np.array_equal(a["baro1"]["pressure_pa"], c["baro1"]["pressure_pa"])
    assert not np.array_equal(sensor_rng(1, "baro1").random(3), sensor_rng(1, "baro2").random(3))


def test_gps_has_no_fix_in_boost_and_a_slow_height_error(flights):
    record = flights("nominal")
    samples = sample_suite(load_suite(DEFAULT_SUITE), record, seed=4)["gps"]
    t = samples["time_s"]
    assert not np.any((t > 0.1) & (t < record.events["burnout_time_s"]))
    assert np.any(t > record.events["burnout_time_s"] + 2)
    assert np.all(np.diff(t) >= 1.0 - 1e-9)


@pytest.mark.parametrize("kind", ["dropout", "stuck", "bias_step", "spikes", "nan", "saturation"])
def test_every_fault_shows_exactly_from_its_start(kind):
    t = np.arange(0, 10, 0.1)
    clean = {"time_s": t, "x": np.sin(t)}
    fault = Fault(kind, start_s=5.0, value=3.0, probability=1.0)
    draws = [(np.zeros(len(t)), np.where(np.arange(len(t)) % 2, 1.0, -1.0))] if kind == "spikes" else []
    plan, spikes = plan_faults([fault], draws, len(t))
    y = clean["x"].copy()[None, :]
    keep = apply_fault_plan(t, y, 0, plan, spikes, np.full(1, np.nan), np.array([2.0]))
    out = {"time_s": t[keep], "x": y[0][keep]}
    before = out["time_s"] < 5.0 - 1e-9
    assert np.array_equal(out["x"][before], clean["x"][t < 5.0 - 1e-9])
    after = ~before
    if kind == "dropout":
        assert out["time_s"].max() < 5.0 and not np.any(after)
        return
    x = out["x"][after]
    expected = {
        "stuck": np.full(after.sum(), clean["x"][t < 5.0 - 1e-9][-1]),
        "bias_step": clean["x"][after] + 3.0,
        "saturation": np.full(after.sum(), 2.0),
    }
    if kind == "nan":
        assert np.all(np.isnan(x))
    elif kind == "spikes":
        assert np.allclose(np.abs(x - clean["x"][after]), 3.0)
    else:
        assert np.allclose(x, expected[kind])


def test_overlapping_faults_hold_the_last_sample_neither_dropped_nor_stuck():
    """The rule in sim.sensors.faults, worked by hand on x = t at 1 Hz: a dropout (2-4 s) then a
    stuck (3-6 s) hold the 1 s sample; a NaN (7-9 s) then a stuck (8-9.5 s, after it in the list)
    hold what was beneath the NaN at 7 s; in one window or sample by sample, the same."""
    t = np.arange(0.0, 11.0)
    faults = [Fault("dropout", 2.0, 4.0), Fault("stuck", 3.0, 6.0), Fault("nan", 7.0, 9.0), Fault("stuck", 8.0, 9.5)]
    plan, spikes = plan_faults(faults, [], len(t))
    expected = {0: 0.0, 1: 1.0, 4: 1.0, 5: 1.0, 6: 6.0, 7: np.nan, 8: 7.0, 9: 7.0, 10: 10.0}
    y = t.copy()[None, :]
    keep = apply_fault_plan(t, y, 0, plan, spikes, np.full(1, np.nan), np.array([np.inf]))
    assert t[keep].tolist() == sorted(expected)
    assert np.array_equal(y[0][keep], np.array([expected[k] for k in sorted(expected)]), equal_nan=True)
    held = np.full(1, np.nan)  # the same, one sample per call (as the closed loop's periods emit them)
    for k in range(len(t)):
        one = t[k : k + 1].copy()[None, :]
        kept = apply_fault_plan(t[k : k + 1], one, k, plan, spikes, held, np.array([np.inf]))
        assert bool(kept[0]) == (k in expected)
        if kept[0]:
            assert np.array_equal(one[0], [expected[k]], equal_nan=True)


def test_dropout_from_the_suite_file_yields_no_samples(tmp_path, flights):
    body = WHITE_ACCEL + 'faults = [{ kind = "dropout", start_s = 10.0, end_s = 12.0 }]\n'
    (acc,) = load_suite(write_suite(tmp_path, body)).sensors
    s = acc.sample(flights("nominal"), np.random.default_rng(0))
    assert not np.any((s["time_s"] >= 10.0) & (s["time_s"] < 12.0))
    assert np.any(s["time_s"] >= 12.0) and np.all(np.isfinite(s["accel_x_mps2"]))


@pytest.mark.parametrize(
    "edit, match",
    [
        (("range = 392.0", "range = 392.0\nrnage = 1"), "unknown key"),
        (("rate_hz = 1000.0", "rate_hz = -5.0"), "rate_hz must be positive"),
        (("rate_hz = 1000.0", "rate_hz = 2000.0"), "above the truth rate"),
        (("noise_density_per_rthz = 7.355e-4\n", ""), "noise_std is missing"),
        (('kind = "accelerometer"', 'kind = "lidar"'), "must be one of"),
    ],
)
def test_malformed_suite_names_file_key_and_problem(tmp_path, edit, match):
    path = write_suite(tmp_path, WHITE_ACCEL.replace(*edit))
    with pytest.raises(TellsimError, match=match) as err:
        load_suite(path)
    assert str(path) in str(err.value)


def test_shipped_suites_load_and_cover_the_kinds():
    tell = load_suite(SUITES_DIR / "tell2018.toml")
    cheap = load_suite(SUITES_DIR / "cheap.toml")
    assert {s.spec.kind for s in tell.sensors} == set(KINDS) - {"magnetometer"}  # optional, shipped disabled
    assert sorted(s.spec.kind for s in cheap.sensors) == ["accelerometer", "barometer", "gyroscope"]


def test_random_fault_happens_with_its_chance_and_in_its_window(tmp_path, flights):
    body = WHITE_ACCEL + 'faults = [{ kind = "nan", chance = 0.3, start_window_s = [5.0, 15.0], duration_s = 2.0 }]\n'
    suite = load_suite(write_suite(tmp_path, body))
    drawn = [realised_faults(suite, seed)["acc"] for seed in range(400)]
    happened = [f[0] for f in drawn if f]
    # binomial(400, 0.3): 120 +- 9.2, allow 4 sigma
    assert abs(len(happened) - 120) < 37
    starts = np.array([f.start_s for f in happened])
    assert starts.min() >= 5.0 and starts.max() <= 15.0 and np.ptp(starts) > 8.0
    assert all(f.end_s == pytest.approx(f.start_s + 2.0) for f in happened)
    # the samples show exactly the fault that realised_faults reports for that seed
    seed = next(i for i, f in enumerate(drawn) if f)
    fault = drawn[seed][0]
    s = sample_suite(suite, flights("nominal"), seed)["acc"]
    in_fault = (s["time_s"] >= fault.start_s) & (s["time_s"] < fault.end_s)
    assert np.all(np.isnan(s["accel_x_mps2"][in_fault])) and np.all(np.isfinite(s["accel_x_mps2"][~in_fault]))


@pytest.mark.parametrize(
    "text, expected",
    [
        ("baro1:stuck@5", ("baro1", "stuck", 5.0, math.inf, 0.0)),
        ("accel:bias_step@4.5=0.5", ("accel", "bias_step", 4.5, math.inf, 0.5)),
        ("gps:dropout@10-20", ("gps", "dropout", 10.0, 20.0, 0.0)),
        ("baro2:spikes@3=-200", ("baro2", "spikes", 3.0, math.inf, -200.0)),
    ],
)
def test_command_line_fault_parsing(text, expected):
    sensor, f = parse_fault(text)
    assert (sensor, f.kind, f.start_s, f.end_s, f.value) == expected


@pytest.mark.parametrize("text", ["baro1:melt@5", "baro1@5", "baro1:stuck", "baro1:bias_step@5", "baro1:dropout@9-3"])
def test_bad_command_line_faults_are_clear_errors(text):
    with pytest.raises(TellsimError, match="fault"):
        parse_fault(text)


def test_faults_added_to_a_suite_by_sensor_id():
    suite = load_suite(DEFAULT_SUITE)
    faulty = with_faults(suite, [parse_fault("baro1:stuck@5")])
    by_id = {s.spec.id: s for s in faulty.sensors}
    assert by_id["baro1"].spec.faults[-1].kind == "stuck"
    assert by_id["baro2"] is next(s for s in suite.sensors if s.spec.id == "baro2")
    with pytest.raises(TellsimError, match="unknown sensor 'baro9'"):
        with_faults(suite, [parse_fault("baro9:stuck@5")])


def test_magnetometer_sees_the_site_field_through_the_attitude(tmp_path, flights):
    text = DEFAULT_SUITE.read_text()
    start = text.index("[sensors.mag]")
    body = text[start:].replace("enabled = false", "enabled = true").replace("bias_std = 1.0e-6", "bias_std = 0.0")
    (mag,) = load_suite(write_suite(tmp_path, body)).sensors
    record = flights("crosswind_7")
    s = mag.sample(record, np.random.default_rng(2))
    field = np.array([23.6e-6, 3.4e-6, 41.9e-6])
    b = np.column_stack([s[f"mag_{a}_t"] for a in "xyz"])
    # a rotation keeps the field's magnitude (noise 0.32 uT per axis)
    assert np.allclose(np.linalg.norm(b, axis=1), np.linalg.norm(field), atol=2e-6)
    # on the pad the body x axis points along the rail: elevation 84 deg, azimuth 0 (north)
    el = math.radians(84.0)
    rail_axis_ned = np.array([math.cos(el), 0.0, -math.sin(el)])
    pad = s["time_s"] < -0.2
    assert np.mean(b[pad, 0]) == pytest.approx(field @ rail_axis_ned, abs=0.1e-6)
    # in flight the field seen along the body axis follows the pitch angle from vertical
    c = record.columns
    t = s["time_s"]
    up = np.interp(t, c["time_s"], np.cos(np.radians(c["pitch_from_vertical_deg"])))
    flying = t > 1.0
    # body x = up * (-down) + horizontal part; the down component of the field projects as -up * B_down
    horizontal = np.sqrt(np.maximum(1.0 - up**2, 0.0))
    bound = np.linalg.norm(field[:2]) * horizontal + 1.5e-6
    assert np.all(np.abs(b[flying, 0] + up[flying] * field[2]) < bound[flying])


def test_streaming_in_windows_gives_the_same_samples_as_the_whole_record(flights):
    """The closed loop emits samples 10 ms at a time from the truth rows so far; that must be the
    open-loop result to the last bit (noise planned up front, everything causal)."""
    from sim.sensors.stream import SensorStream
    from sim.truth import TruthRecord

    record = flights("nominal")
    suite = with_faults(
        load_suite(DEFAULT_SUITE),
        [
            parse_fault(f)
            for f in ("baro1:stuck@5", "accel:spikes@2=30", "gps:dropout@9-12", "baro2:nan@6-7", "gyro:bias_step@3=0.1")
        ],
    )
    t = record.columns["time_s"]
    whole = sample_suite(suite, record, seed=7)
    history = 150  # rows kept before each window: more than the GPS latency (0.1 s)
    for sensor in suite.sensors:
        # planned for a longer flight than this one, as the closed loop must (it cannot know the end)
        stream = SensorStream(sensor, sensor_rng(7, sensor.spec.id), float(t[0]), float(t[-1]) + 30.0)
        parts = []
        for end in range(10, len(t) + 10, 10):
            end = min(end, len(t))
            lo = max(0, end - 10 - history)
            window = TruthRecord({k: v[lo:end] for k, v in record.columns.items()}, record.events, record.dt_s)
            parts.append(stream.emit(window, float(t[end - 1])))
        for name, values in whole[sensor.spec.id].items():
            streamed = np.concatenate([p[name] for p in parts])
            assert np.array_equal(streamed, values, equal_nan=True), (sensor.spec.id, name)


def test_compiled_interpolation_is_numpy_interp_bit_for_bit():
    from sim.sensors.kernels import interp

    rng = np.random.default_rng(3)
    xp = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 200))
    fp = rng.normal(0.0, 50.0, 200)
    x = np.sort(np.concatenate([rng.uniform(xp[0] - 0.01, xp[-1] + 0.01, 500), xp[::7], [xp[0], xp[-1]]]))
    assert np.array_equal(interp(x, xp, fp), np.interp(x, xp, fp))
    assert np.isnan(interp(np.array([np.nan]), xp, fp)[0])


def test_accelerometer_off_the_cg_adds_the_lever_arm_terms(tmp_path, flights):
    """f = f_cg + alpha x r + w x (w x r) (rigid body), computed here with numpy's cross product on
    the truth rows, against the sensor model; the crosswind flight pitches, so the terms are not 0."""
    record = flights("crosswind_7")
    body = WHITE_ACCEL.replace("noise_density_per_rthz = 7.355e-4\nbandwidth_hz = 250.0\n", "noise_std = 0.0\n")
    (acc,) = load_suite(write_suite(tmp_path, body + "position_m = [0.3, 0.02, -0.05]\n")).sensors
    c = record.columns
    t = c["time_s"]
    rows = slice(3000, 9000)
    w = np.column_stack([c[f"{a}_rad_s"] for a in "pqr"])
    alpha = np.vstack([np.zeros(3), np.diff(w, axis=0) / np.diff(t)[:, None]])
    alpha[0] = alpha[1]
    r = np.column_stack([c["cg_x_m"] - 0.3, np.full(len(t), 0.02), np.full(len(t), 0.05)])
    f_cg = np.column_stack([c[f"specific_force_{a}_mps2"] for a in "xyz"])
    expected = f_cg + np.cross(alpha, r) + np.cross(w, np.cross(w, r))
    got = acc.ideal(record, t[rows])
    for i, axis in enumerate("xyz"):
        assert np.allclose(got[f"accel_{axis}_mps2"], expected[rows, i], rtol=0, atol=1e-9)
    assert np.abs(expected[rows] - f_cg[rows]).max() > 1e-4  # the lever arm matters in this flight


def test_coloured_noise_phases_must_be_flight_phases(tmp_path):
    body = WHITE_ACCEL + '\n[sensors.acc.coloured]\nmodel = "hedy_2025"\nphases = ["boost", "apogee"]\n'
    with pytest.raises(TellsimError, match="phases must be a list of flight phases"):
        load_suite(write_suite(tmp_path, body))
