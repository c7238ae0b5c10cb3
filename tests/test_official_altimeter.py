"""The official altimeter against real data and independent calculations.

- the standard atmosphere against the 1976 standard's own table, and the flight computer's copy
  against the world's;
- the RRC3 conversion against the Juno III log (its own pressure column converted gives its own
  altitude column within 1.5 m over the whole ascent);
- a noise-free altimeter on a truth flight against the barometric formula and the standard
  atmosphere written out here;
- the free fall past the record's end against a truth flight flown on past apogee;
- the ejection transient's size against the closed form.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from estimator import barometric
from sim import standard_atmosphere as sa
from sim.altimeter_products import AltimeterProduct, load_product, product_path
from sim.atmosphere import Atmosphere
from sim.errors import TellsimError
from sim.official_altimeter import JUNO3_EJECTION_TRANSIENTS, read_altimeter
from sim.rocket import OfficialAltimeterMount

ROOT = Path(__file__).resolve().parent.parent
JUNO3_RRC3 = ROOT / "sim" / "data" / "flights" / "juno3_2023" / "cots_altimeter.csv"

# The standard written out independently: H = T0 / L (1 - (p / p0)^(R L / g0)), R = 8.31432 / 0.0289644
_T0, _P0, _L, _G = 288.15, 101325.0, 0.0065, 9.80665
_R = 8.31432 / 0.0289644


def _std_height(p):
    return _T0 / _L * (1.0 - (np.asarray(p) / _P0) ** (_R * _L / _G))


def _ideal_product(rate_hz: float = 1000.0) -> AltimeterProduct:
    return AltimeterProduct(
        name="ideal",
        description="",
        sample_rate_hz=rate_hz,
        pressure_noise_std_pa=0.0,
        pressure_resolution_pa=0.0,
        altitude_resolution_m=0.0,
        ground_average_s=0.5,
        apogee_filter="none",
    )


def test_standard_atmosphere_matches_the_1976_table():
    # U.S. Standard Atmosphere 1976, table I (geopotential altitude, pressure)
    for h, p in (
        (0.0, 101325.0),
        (1000.0, 89874.57),
        (3000.0, 70108.55),
        (5000.0, 54019.9),
        (11000.0, 22632.06),
        (15000.0, 12044.57),
    ):
        assert sa.pressure_pa(h) == pytest.approx(p, rel=2e-6)
        assert sa.altitude_m(p) == pytest.approx(h, abs=0.05)


def test_the_flight_computers_standard_atmosphere_is_the_worlds():
    p = np.linspace(30000.0, 105000.0, 200)
    assert np.max(np.abs(barometric.standard_altitude_m(p) - sa.altitude_m(p))) < 1e-6
    h = np.linspace(-300.0, 10000.0, 200)
    assert np.max(np.abs(barometric.standard_pressure_pa(h) / sa.pressure_pa(h) - 1.0)) < 1e-12


def _juno3_log():
    data = np.genfromtxt(JUNO3_RRC3, delimiter=",", names=True, dtype=None, encoding=None)
    t = data["time"].astype(float)
    keep = t < 30.45  # the last two rows are corrupt (sim/data/flights/SOURCES.md)
    return t[keep], data["altitude"].astype(float)[keep], data["pressure"].astype(float)[keep] * 100.0


def test_rrc3_conversion_reproduces_the_juno3_logs_altitude_column():
    t, altitude, pressure = _juno3_log()
    product = load_product(product_path("rrc3"))
    ascent = t <= 24.6  # from the pad to the log's maximum, before the ejection
    ground = pressure[0]  # 861.7 hPa, the pad's
    converted = sa.height_above_ground_m(pressure[ascent], ground)
    error = converted - altitude[ascent]
    assert np.max(np.abs(error)) < 1.5
    assert product.pressure_resolution_pa == 10.0
    assert product.sample_rate_hz == pytest.approx(1.0 / np.median(np.diff(t)))
    # the same pressures converted to geometric height (or with the pad taken as sea level) do not
    # match: the test can tell the conversions apart
    r0 = 6356766.0
    h_msl = sa.altitude_m(pressure[ascent])
    geometric = r0 * h_msl / (r0 - h_msl) - r0 * h_msl[0] / (r0 - h_msl[0])
    assert np.max(np.abs(geometric - altitude[ascent])) > 2.5


def test_juno3_official_reading_is_65_percent_below_its_gnss():
    t, altitude, pressure = _juno3_log()
    gnss_climb_m = (15637 - 4583) * 0.3048
    before_ejection = altitude[t <= 24.6].max()
    assert before_ejection / gnss_climb_m == pytest.approx(0.935, abs=0.002)
    assert altitude.max() == pytest.approx(3213.4, abs=0.1)  # the flight card's 3213 m: the transient


@pytest.fixture(scope="module")
def calm_truth():
    from sim.model_files import model_files
    from sim.rocket import load_rocket
    from sim.scenario import truth_scenario
    from sim.truth import fly_truth

    rocket = load_rocket(ROOT / "aircraft" / "tell" / "rocket.toml")
    hot = Atmosphere(304.0, 86130.0, 0.0098, rocket.launch.elevation_m)
    out = {}
    with model_files(rocket) as files:
        for after in (0.0, 3.0):
            scenario = truth_scenario(rocket, atmosphere=hot, rail_elevation_deg=90.0, time_after_apogee_s=after)
            out[after] = fly_truth(files.jsbsim_root, files.model_name, scenario)
    return rocket, hot, out


def test_noise_free_altimeter_reads_the_standard_height_of_the_true_pressures(calm_truth):
    rocket, hot, records = calm_truth
    record = records[0.0]
    c = record.columns
    mount = OfficialAltimeterMount("ideal", position_m=float(c["cg_x_m"][0]))
    reading = read_altimeter(record, mount, _ideal_product(), hot, np.random.default_rng(1))
    # independently: the barometric formula of the day's air at the pad and at the apogee (the
    # CG's geometric height turned geopotential), each converted with the standard written above
    r0 = 6356766.0

    def day_pressure(h_msl):
        dh = r0 * h_msl / (r0 + h_msl) - r0 * 1401.0 / (r0 + 1401.0)
        return 86130.0 * (1.0 - 0.0098 * dh / 304.0) ** (_G * 0.0289644 / (8.31446261815324 * 0.0098))

    pad_h = float(c["altitude_msl_m"][0])
    apogee_h = float(np.max(c["altitude_msl_m"]))
    expected = float(_std_height(day_pressure(apogee_h)) - _std_height(day_pressure(pad_h)))
    assert reading.apogee_agl_m == pytest.approx(expected, abs=0.3)  # the port sits 0.2 m off the CG at apogee
    geometric = float(np.max(c["altitude_agl_m"]))
    assert 0.93 < reading.apogee_agl_m / geometric < 0.945  # a hot day reads 6-7 % low


def test_free_fall_past_the_record_matches_a_flight_flown_on(calm_truth):
    from sim.official_altimeter import _port_pressure

    rocket, hot, records = calm_truth
    short, long = records[0.0], records[3.0]
    mount = OfficialAltimeterMount("ideal", position_m=1.0)
    times, port = _port_pressure(short, mount, hot)
    t_long = long.columns["time_s"]
    past = (t_long > short.columns["time_s"][-1]) & (t_long < t_long[-1] - 0.01)
    times_long, port_long = _port_pressure(long, mount, hot)
    extrapolated = np.interp(t_long[past], times, port)
    flown = np.interp(t_long[past], times_long, port_long)
    # 0.3 m of height is about 2.2 Pa up there
    assert np.max(np.abs(extrapolated - flown)) < 2.2


def test_ejection_transient_raises_the_reading_by_its_pressure_drop(calm_truth):
    rocket, hot, records = calm_truth
    record = records[0.0]
    mount = OfficialAltimeterMount("ideal", position_m=1.0)
    plain = read_altimeter(record, mount, _ideal_product(), hot, np.random.default_rng(1))
    spiked = read_altimeter(
        record, replace(mount, ejection_transients=True), _ideal_product(), hot, np.random.default_rng(1)
    )
    assert plain.ejection_time_s is None and spiked.ejection_time_s is not None
    drop = -min(d for *_, d in JUNO3_EJECTION_TRANSIENTS)
    p_top = sa.pressure_pa(sa.altitude_m(plain.ground_pressure_pa) + plain.apogee_agl_m)
    # the rocket has fallen about 14 m by the spike (1.7 s after apogee): the closed form from
    # the apogee pressure is an upper bound, and the spike must come close to it
    upper = float(_std_height(p_top - drop) - _std_height(p_top))
    rise = spiked.apogee_agl_m - plain.apogee_agl_m
    assert upper - 20.0 < rise < upper


def test_products_round_and_average_as_documented(calm_truth):
    rocket, hot, records = calm_truth
    record = records[0.0]
    mount = OfficialAltimeterMount("rrc3", position_m=1.0)
    ideal = read_altimeter(record, mount, _ideal_product(), hot, np.random.default_rng(1)).apogee_agl_m
    for name in ("rrc3", "altos"):
        product = load_product(product_path(name))
        readings = [read_altimeter(record, mount, product, hot, np.random.default_rng(seed)) for seed in range(8)]
        apogees = np.array([r.apogee_agl_m for r in readings])
        assert np.all(np.abs(apogees - ideal) < 3.0)
        samples = readings[0].samples
        assert np.median(np.diff(samples["time_s"])) == pytest.approx(1.0 / product.sample_rate_hz)
        if product.pressure_resolution_pa:
            steps = samples["pressure_pa"] / product.pressure_resolution_pa
            assert np.allclose(steps, np.round(steps))
        if product.altitude_resolution_m:
            assert np.allclose(apogees, np.round(apogees))
    # the raw maximum of noisy samples reads high; AltOS's average much less so
    rrc3 = np.mean(
        [
            read_altimeter(
                record, mount, load_product(product_path("rrc3")), hot, np.random.default_rng(s)
            ).apogee_agl_m
            for s in range(8)
        ]
    )
    assert rrc3 > ideal


def test_unknown_or_broken_products_are_clear_errors(tmp_path):
    with pytest.raises(TellsimError, match="unknown official altimeter 'nonsense'"):
        product_path("nonsense")
    broken = tmp_path / "broken.toml"
    broken.write_text('[altimeter]\nname = "x"\nsample_rate_hz = 20.0\napogee_filter = "none"\n')
    with pytest.raises(TellsimError, match="pressure_noise_std_pa"):
        load_product(broken)


def test_an_altimeter_with_no_pressure_is_a_clear_error(calm_truth):
    rocket, hot, records = calm_truth
    record = records[0.0]
    empty = replace(record, columns={**record.columns, "pressure_pa": np.zeros_like(record.columns["pressure_pa"])})
    with pytest.raises(TellsimError, match="no positive pressure"):
        read_altimeter(
            empty, OfficialAltimeterMount("ideal", position_m=1.0), _ideal_product(), hot, np.random.default_rng(1)
        )


# -- the command line -------------------------------------------------------------------------------
def _tellsim(*args):
    from tests.test_cli import tellsim

    return tellsim(*args)


def test_scoring_geometric_on_the_old_design_and_day_reproduces_the_geometric_era(tmp_path):
    """The README's figures before the official altimeter (3048.5 m, 349.8 points, unbraked
    3270.6 m, oracle 349.9) from the old design on an ISA day, scored and aimed geometric, the
    controller without its hold rules (issue 21)."""
    import json

    result = _tellsim(
        "fly",
        "--rocket",
        ROOT / "tests/data/tell_geometric_era.toml",
        "--isa",
        "--scoring",
        "geometric",
        "--hold-deadband",
        "0",
        "--hold-authority",
        "0",
        "--no-plots",
        "--out",
        tmp_path / "old",
    )
    assert result.returncode == 0, result.stderr
    s = json.loads((tmp_path / "old" / "summary.json").read_text())
    assert s["scoring"] == "geometric"
    assert s["apogee_agl_m"] == pytest.approx(3048.5, abs=0.05)
    assert round(s["points"], 1) == 349.8 and round(s["points_oracle"], 1) == 349.9
    assert s["apogee_unbraked_agl_m"] == pytest.approx(3270.6, abs=0.05)
    assert s["points"] == pytest.approx(350 - 350 / (0.3 * 3048) * abs(3048 - s["apogee_agl_m"]))


@pytest.mark.parametrize(
    "args, message",
    [
        (("--scoring", "nonsense"), "invalid choice: 'nonsense'"),
        (("--altimeter", "nonsense"), "unknown official altimeter 'nonsense'"),
        (("--altimeter", "missing.toml"), "official altimeter product file not found"),
        (("--ejection-transients", "maybe"), "invalid choice: 'maybe'"),
    ],
)
def test_bad_altimeter_and_scoring_options_are_one_line_errors(tmp_path, args, message):
    out = tmp_path / "run"
    result = _tellsim("fly", "--mode", "truth", "--no-plots", "--out", out, *args)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("tellsim: error:") and message in result.stderr
    assert not out.exists()


def test_a_rocket_file_naming_an_unknown_altimeter_is_a_one_line_error(tmp_path):
    text = (ROOT / "aircraft/tell/rocket.toml").read_text().replace('product = "rrc3"', 'product = "stratologger"')
    text = text.replace('"data/', f'"{ROOT}/aircraft/tell/data/')
    (tmp_path / "r.toml").write_text(text)
    result = _tellsim("fly", "--mode", "truth", "--rocket", tmp_path / "r.toml", "--out", tmp_path / "run")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "official_altimeter.product" in result.stderr and "stratologger" in result.stderr


def test_score_rejects_an_unknown_altimeter_before_flying(tmp_path):
    result = _tellsim("score", "--runs", "2", "--altimeter", "nonsense", "--out", tmp_path / "c")
    assert result.returncode == 2 and "unknown official altimeter" in result.stderr
    assert not (tmp_path / "c" / "flights.csv").exists()


# -- the flight computer aims at the reading -------------------------------------------------------
def test_a_flight_computer_with_the_wrong_air_loses_official_points_on_a_hot_day(tell):
    """A hot day (305 K, 0.0085 K/m). Configured for it, the flight computer reads the target; with
    its pad temperature 10 K off and the standard lapse rate it aims with the wrong air and lands
    lower (README: the points it costs)."""
    from sim.closed_loop import closed_loop_flights, closed_loop_summary
    from sim.scenario import truth_scenario
    from sim.sensors.suite import DEFAULT_SUITE, load_suite
    from tests.test_closed_loop import setup_for

    hot = Atmosphere(305.0, 86130.0, 0.0085, tell.launch.elevation_m)
    scenario = truth_scenario(tell, atmosphere=hot)
    suite = load_suite(DEFAULT_SUITE)
    right = setup_for(tell, 0.0085)
    wrong = replace(right, estimator=replace(right.estimator, lapse_rate_k_per_m=0.0065, ground_temperature_k=315.0))
    summaries = {}
    for name, setup in (("right", right), ("wrong", wrong)):
        results = closed_loop_flights(tell, scenario, suite, 1, setup, "closed")
        summaries[name] = closed_loop_summary(results, tell, "closed")
    assert abs(summaries["right"]["apogee_official_agl_m"] - 3048.0) < 3.0
    assert summaries["right"]["points_lost_to_estimation"] < 1.0
    lost = summaries["right"]["points"] - summaries["wrong"]["points"]
    assert lost > 4.0  # 8.3 points on this tree
    assert summaries["wrong"]["apogee_official_agl_m"] < 3048.0 - 10.0
    # the oracle knows the air either way: its reading is the target
    assert abs(summaries["wrong"]["apogee_oracle_official_agl_m"] - 3048.0) < 3.0


def test_the_aim_converts_the_official_target_with_the_flight_computers_air():
    """airbrake.aim against the closed forms written here: on a standard day the aim is the
    target in geopotential metres turned geometric; on any day the reading of the aim is the target."""
    from airbrake.aim import geometric_target_m, official_reading_m

    p0 = float(sa.pressure_pa(1401.0 * 6356766.0 / (6356766.0 + 1401.0)))
    t0 = 288.15 - 0.0065 * 1401.0 * 6356766.0 / (6356766.0 + 1401.0)
    standard = geometric_target_m(3048.0, "official", p0, t0, 0.0065, 1401.0)
    r0, hp = 6356766.0, 6356766.0 * 1401.0 / (6356766.0 + 1401.0)
    # within 0.1 m: the flight computer's gas constant is CODATA's 8.314463, the standard's 8.31432
    assert standard == pytest.approx(r0 * (hp + 3048.0) / (r0 - hp - 3048.0) - 1401.0, abs=0.1)
    for t, lapse in ((300.0, 0.0084), (305.0, 0.0098), (290.0, 0.004)):
        aim = geometric_target_m(3048.0, "official", 86130.0, t, lapse, 1401.0)
        assert official_reading_m(aim, 86130.0, t, lapse, 1401.0) == pytest.approx(3048.0, abs=1e-6)
        assert aim > 3048.0  # a warm day: more metres for the same reading
    assert geometric_target_m(3048.0, "geometric", 86130.0, 300.0, 0.0084, 1401.0) == 3048.0
