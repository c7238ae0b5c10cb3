"""compare-log: the log readers on real logs, the time shift and speed estimates against closed
forms, and the command end to end on the Camoes validation case."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sim.errors import TellsimError
from sim.log_compare import (
    HeightLog,
    best_time_shift,
    compare_with_log,
    read_height_log,
    vertical_speed,
)
from tests.conftest import REPO

FLIGHTS = REPO / "sim/data/flights"


def tellsim(*args):
    return subprocess.run(
        [sys.executable, "-m", "sim.cli", *map(str, args)], capture_output=True, text=True, cwd=REPO, timeout=300
    )


def test_the_readers_give_the_apogees_the_data_description_states():
    # the flight cards and the data notes: Juno III's RRC3 reads the official 3213 m at about 26 s (the corrupt
    # drogue rows dropped); its GNSS 15637 ft against a 4583 ft pad; NDRT's log 4331.9 ft at 17.1 s
    rrc3 = read_height_log(FLIGHTS / "juno3_2023/cots_altimeter.csv", "rrc3")
    assert rrc3.height_agl_m.max() == pytest.approx(3213.0, abs=0.5)
    assert 25.0 < rrc3.time_s[np.argmax(rrc3.height_agl_m)] < 27.0
    assert rrc3.height_agl_m.min() > -50.0  # the -2490 m garbage row is gone
    gnss = read_height_log(FLIGHTS / "juno3_2023/cots_GNSS.csv", "gnss_ft_msl")
    assert np.all(np.diff(gnss.time_s) > 0)  # out-of-order stamps sorted
    assert gnss.height_agl_m.max() == pytest.approx((15637 - 4583) * 0.3048, abs=1.0)
    ndrt = read_height_log(
        FLIGHTS / "ndrt_2020/ndrt_2020_flight_data.csv", "csv", "time=Time (s),height=Altitude (Ft-AGL):ft"
    )
    assert ndrt.height_agl_m.max() == pytest.approx(4331.9 * 0.3048, abs=0.2)
    assert ndrt.time_s[np.argmax(ndrt.height_agl_m)] == pytest.approx(17.1, abs=0.1)


@pytest.mark.parametrize(
    "mapping, problem",
    [
        ("time=ts", "needs height"),
        ("time=ts,height=nope", "no column 'nope'"),
        ("time=ts,height=filtered_altitude_AGL:furlong", "unit for height"),
        ("speed=ts,height=filtered_altitude_AGL", "roles"),
    ],
)
def test_a_bad_column_mapping_is_named(mapping, problem):
    with pytest.raises(TellsimError, match=problem):
        read_height_log(FLIGHTS / "camoes_2023/flight_data.csv", "csv", mapping)


def test_the_best_time_shift_and_the_vertical_speed_recover_a_known_trajectory():
    # h(t) = 300 t - 4.9 t^2 from 0 to 30 s; the log is the same flight on a clock 0.37 s late
    t = np.arange(0.0, 30.0, 0.01)
    h = 300 * t - 4.9 * t**2
    log_t = np.arange(0.5, 29.0, 0.05)
    log_h = 300 * (log_t - 0.37) - 4.9 * (log_t - 0.37) ** 2
    tau, rms = best_time_shift(t, h, log_t, log_h)
    assert tau == pytest.approx(0.37, abs=2e-3) and rms < 0.5
    vz = vertical_speed(log_t, log_h)
    inner = (log_t > 1) & (log_t < 28)
    assert np.allclose(vz[inner], 300 - 9.8 * (log_t[inner] - 0.37), atol=1e-6)  # a line fits a parabola's slope
    result = compare_with_log(t, h, 300 - 9.8 * t, HeightLog("synthetic", log_t, log_h), 3.0)
    assert result["apogee_error_m"] == pytest.approx(h.max() - log_h.max())
    assert result["best_time_shift_s"] == pytest.approx(0.37, abs=2e-3)


def test_compare_log_flies_the_camoes_case_and_writes_its_comparison(tmp_path):
    out = tmp_path / "camoes"
    result = tellsim("compare-log", REPO / "aircraft/camoes_2023/validation.toml", "--out", out)
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "compare.json").read_text())["logs"][0]
    log = read_height_log(FLIGHTS / "camoes_2023/flight_data.csv", "csv", "time=ts,height=filtered_altitude_AGL")
    assert report["log_apogee_agl_m"] == pytest.approx(log.height_agl_m.max())
    flight = json.loads((out / "flight/summary.json").read_text())
    assert report["sim_apogee_agl_m"] == pytest.approx(flight["apogee_official_agl_m"], abs=0.01)  # barometric log
    assert flight["brake_schedule"].endswith("actuation.csv")
    assert report["official_apogee_agl_m"] == 3015.0
    assert (
        abs(report["best_time_shift_s"]) < 3.0
        and report["ascent_height_rms_shifted_m"] <= report["ascent_height_rms_m"]
    )
    assert (out / "compare_barometric.png").read_bytes()[:4] == b"\x89PNG"
    assert "ascent RMS" in result.stdout


def test_a_bad_case_file_is_one_line(tmp_path):
    case = tmp_path / "case.toml"
    case.write_text('[fly]\nmode = "truth"\n')
    result = tellsim("compare-log", case, "--out", tmp_path / "o")
    assert result.returncode == 2 and "[log] is missing" in result.stderr and result.stderr.count("\n") == 1
    case.write_text(
        '[fly]\nmode = "truth"\n[log]\nfile = "x.csv"\nformat = "csv"\nheight = "barometric"\n'
        'columns = "time=t,height=h"\n[extra]\n'
    )
    result = tellsim("compare-log", case, "--out", tmp_path / "o")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert not (tmp_path / "o").exists()


def write_altos_csv(path):
    """An AltosUI export as its writer lays it out (altoslib AltosCSV): comment lines, a `#version,...`
    header, time from boost with repeated stamps, `altitude` twice (baro MSL, then GPS MSL), pressure
    in Pa from the ISA at a 1400 m pad (T0 279.05 K), acceleration with gravity removed."""
    header = (
        "#version,serial,flight,call,time,clock,rssi,lqi,state,state_name,acceleration,pressure,altitude,"
        "height,accel_speed,baro_speed,temperature,battery_voltage,drogue_voltage,main_voltage,"
        "connected,locked,nsat,latitude,longitude,altitude,year,month,day,hour,minute,second,pad_dist,"
        "pad_range,pad_az,pad_el,hdop"
    )
    lines = ["# comment: log from a TeleMega", header]
    for i in range(-50, 300):
        t = i * 0.1
        # 3 s at 80 m/s^2, then a drag-free coast: apogee 360 + 240^2 / 19.6 = 3298.8 m at 27.5 s
        h = 0.0 if t <= 0 else 40 * t * t if t <= 3 else 360 + 240 * (t - 3) - 4.9 * (t - 3) ** 2
        v = 0.0 if t <= 0 else 80 * t if t <= 3 else 240 - 9.8 * (t - 3)
        for _ in range(2 if i % 10 == 0 else 1):  # repeated timestamps
            locked = 1 if i > -40 else 0
            accel = 0.0 if t <= 0 else 80.0 if t <= 3 else -9.8
            pressure = 86000.0 * (1 - 0.0065 * h / 279.05) ** 5.25588
            lines.append(
                f"5,1234,7,N0CALL,{t:8.2f},{t:8.2f},-70,10,3,boost,{accel:8.2f},{pressure:10.2f},"
                f"{1400 + h:8.2f},{h:8.2f},0,{v:8.2f},20.0,3.9,3.8,3.8,1,{locked},8,"
                f"32.9,-106.9,{1405.0 + 1.02 * h:8.1f},2026,6,20,14,0,0,0,0,0,0,1.0"
            )
    path.write_text("\n".join(lines) + "\n")
    return path


def test_an_altos_csv_export_reads_its_barometric_and_gps_heights(tmp_path):
    path = write_altos_csv(tmp_path / "telemega.csv")
    baro = read_height_log(path, "altos")
    assert np.all(np.diff(baro.time_s) > 0)
    assert baro.height_agl_m.max() == pytest.approx(360 + 240**2 / 19.6, abs=1.0)
    assert baro.vertical_speed_mps is not None and baro.accel_mps2 is not None
    gps = read_height_log(path, "altos_gps")
    assert gps.height_agl_m.max() == pytest.approx(1.02 * (360 + 240**2 / 19.6), abs=1.5)  # less the pad's 1405 m
    with pytest.raises(TellsimError, match="no header line starting with '#version'"):
        read_height_log(FLIGHTS / "camoes_2023/flight_data.csv", "altos")


def test_estimate_log_reads_the_rrc3_and_altos_exports_through_the_same_mappings(tmp_path):
    rrc3 = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "estimate-log",
            FLIGHTS / "juno3_2023/cots_altimeter.csv",
            "--format",
            "rrc3",
            "--pad-elevation",
            "1480",
            "--no-plots",
            "--out",
            tmp_path / "r",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert rrc3.returncode == 0, rrc3.stderr
    apogee = json.loads((tmp_path / "r/summary.json").read_text())["apogee_m"]
    assert 0.95 * 3213 < apogee < 1.02 * 3213
    path = write_altos_csv(tmp_path / "telemega.csv")
    altos = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "estimate-log",
            path,
            "--format",
            "altos",
            "--pad-elevation",
            "1400",
            "--no-plots",
            "--out",
            tmp_path / "a",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert altos.returncode == 0, altos.stderr
    apogee = json.loads((tmp_path / "a/summary.json").read_text())["apogee_m"]
    assert apogee == pytest.approx(360 + 240**2 / 19.6, rel=0.02)  # the pressure is ISA's for that height
