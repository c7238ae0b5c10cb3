"""Recovery (issue 20): the descent against the closed-form terminal velocity, the flight
computer's deployments, the backup timers, a failed drogue, the landing ellipses."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from tests.test_reliability import run


@pytest.fixture(scope="module")
def nominal(tell):
    from sim.closed_loop import closed_loop_flights
    from sim.dispersions import load_dispersions
    from sim.sensors.suite import DEFAULT_SUITE, load_suite
    from tests.test_closed_loop import default_day, setup_for

    scenario = default_day(tell)
    results = closed_loop_flights(
        tell,
        scenario,
        load_suite(DEFAULT_SUITE),
        1,
        setup_for(tell, load_dispersions().mean_day()[2]),
        "closed",
        compare=False,
    )
    return results["closed"], scenario


def _rho(h_agl, atmosphere):
    """The day's density written out: T = Tg - L dH, p = pg (T/Tg)^(g M / (R L)), rho = p M / (R T)."""
    r0, g, m_air, r_gas = 6356766.0, 9.80665, 0.0289644, 8.31446261815324
    pad = atmosphere.pad_elevation_m
    dh = r0 * (pad + h_agl) / (r0 + pad + h_agl) - r0 * pad / (r0 + pad)
    t = atmosphere.ground_temperature_k - atmosphere.lapse_rate_k_per_m * dh
    p = atmosphere.ground_pressure_pa * (t / atmosphere.ground_temperature_k) ** (
        g * m_air / (r_gas * atmosphere.lapse_rate_k_per_m)
    )
    return p * m_air / (r_gas * t)


def test_the_descent_rates_are_the_closed_form_terminal_velocities(tell, nominal):
    result, scenario = nominal
    d = result.descent.columns
    mass = float(result.record.columns["mass_kg"][-1])
    body = tell.cd_at(0.1) * tell.reference_area_m2
    g = 9.791 * (6371000.0 / (6371000.0 + d["altitude_agl_m"])) ** 2
    for canopy, low, high in ((tell.recovery.drogue, 1500.0, 2500.0), (tell.recovery.main, 20.0, 150.0)):
        steady = (d["altitude_agl_m"] > low) & (d["altitude_agl_m"] < high) & (d["cd_s_m2"] == canopy.cd_s_m2)
        assert steady.sum() > 20
        terminal = np.sqrt(
            2 * mass * g[steady] / (_rho(d["altitude_agl_m"][steady], scenario.atmosphere) * (canopy.cd_s_m2 + body))
        )
        assert np.max(np.abs(d["v_down_mps"][steady] / terminal - 1.0)) < 0.02


def test_the_nominal_flight_lands_and_is_recovered(tell, nominal):
    result, _ = nominal
    r = result.recovery
    assert r["recovered"] and r["recovery_problems"] == ""
    assert abs(r["drogue_after_apogee_s"]) < 1.0 and r["drogue_fired_by"].startswith("apogee detected")
    assert abs(r["main_height_error_m"]) < 10.0 and r["main_fired_by"] == "barometric height"
    assert r["touchdown_s"] > 100.0 and 0.0 < r["drift_m"] < tell.recovery.range_radius_m
    assert 0 < r["drogue_peak_load_n"] < r["main_peak_load_n"]
    assert result.descent.columns["altitude_agl_m"][-1] <= 0.0


def test_barometers_failed_at_apogee_fire_the_backup_timers(tmp_path):
    out = tmp_path / "f"
    assert (
        run("fly", "--fail", "baro1@24", "--fail", "baro2@24", "--fail", "baro3@24", "--no-compare", "--out", out) == 0
    )
    r = json.loads((out / "summary.json").read_text())["recovery"]
    assert r["drogue_fired_by"].startswith("backup timer") and r["main_fired_by"] == "backup timer"
    assert r["drogue_after_apogee_s"] > 3.0  # 30 s after lift-off, apogee at about 25 s
    assert (out / "ground_track.png").read_bytes()[:4] == b"\x89PNG"


def test_a_flight_whose_drogue_fails_is_not_recovered(tmp_path, capsys):
    out = tmp_path / "f"
    assert run("fly", "--fail-drogue", "--no-compare", "--no-plots", "--out", out) == 0
    r = json.loads((out / "summary.json").read_text())["recovery"]
    assert not r["recovered"] and "the drogue failed" in r["recovery_problems"]
    assert "main fired at" in r["recovery_problems"]  # at over 100 m/s: beyond its limit
    assert "NOT recovered" in capsys.readouterr().out


def test_a_campaign_writes_its_landing_ellipses_as_kml_and_png(tmp_path):
    out = tmp_path / "c"
    assert run("score", "--runs", 6, "--workers", 2, "--no-oracle", "--out", out) == 0
    kml = ET.parse(out / "landing.kml").getroot()
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    names = [p.findtext("k:name", namespaces=ns) for p in kml.iter("{http://www.opengis.net/kml/2.2}Placemark")]
    assert "1-sigma landing ellipse" in names and "3-sigma landing ellipse" in names and "pad" in names
    assert (out / "landing.png").read_bytes()[:4] == b"\x89PNG"
    assert "6 of 6 flights recovered" in (out / "report.md").read_text()


def test_ellipse_and_coordinates_against_hand_calculations():
    from sim.landing import ellipse_points, to_lat_lon

    rng = np.random.default_rng(3)
    north, east = rng.normal(100.0, 40.0, 4000), rng.normal(-50.0, 10.0, 4000)
    one = ellipse_points(north, east, 1.0)
    assert np.max(one[:, 0]) == pytest.approx(100.0 + 40.0, rel=0.05)
    assert np.min(one[:, 1]) == pytest.approx(-50.0 - 10.0, rel=0.05)
    lat, lon = to_lat_lon(1000.0, 1000.0, 32.94, -106.91)
    # 1 km is about 0.009 deg of latitude and 0.0107 deg of longitude at 32.9 deg
    assert float(lat) - 32.94 == pytest.approx(1000.0 / 110_900.0, rel=0.01)
    assert float(lon) + 106.91 == pytest.approx(1000.0 / (111_320.0 * math.cos(math.radians(32.94))), rel=0.01)


def test_the_ejection_transients_follow_the_flight_computers_drogue(tell, nominal):
    """With the transients on, the altimeter's spikes are timed from the drogue's firing (not from
    its own apogee): a drogue fired 0.5 s late moves the spike 0.5 s later."""
    from sim.official_altimeter import JUNO3_EJECTION_TRANSIENTS, official_reading

    result, scenario = nominal
    drogue = result.recovery["drogue_fire_s"]
    for fired in (drogue, drogue + 0.5):
        reading = official_reading(
            result.record, tell, scenario.atmosphere, 1, ejection_transients=True, ejection_s=fired
        )
        assert reading.ejection_time_s == pytest.approx(fired)
        spike = max(JUNO3_EJECTION_TRANSIENTS, key=lambda tr: -tr[3])  # the pressure drop
        assert reading.apogee_time_s == pytest.approx(fired + spike[1], abs=0.1)
