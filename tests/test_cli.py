"""`tellsim fly` end to end, and bad input: one clear line, exit 2, no traceback, nothing written."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sim.results import read_columns_csv
from tests.conftest import REPO

TELL_TOML = REPO / "aircraft/tell/rocket.toml"


def tellsim(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "sim.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd or REPO, timeout=300
    )


def test_fly_truth_writes_summary_csv_and_plots(tmp_path):
    out = tmp_path / "run"
    result = tellsim("fly", "--mode", "truth", "--out", out)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "apogee_agl_m",
        "apogee_time_s",
        "burnout_time_s",
        "rail_exit_speed_mps",
        "max_mach",
        "target_agl_m",
        "points",
    ):
        assert isinstance(summary[key], float), key
    truth = read_columns_csv(out / "truth.csv")
    assert summary["apogee_agl_m"] == pytest.approx(truth["altitude_agl_m"].max(), abs=1e-3)
    # scored on the official altimeter's reading by default, both apogees in the summary
    assert summary["scoring"] == "official"
    assert summary["points"] == pytest.approx(350 - 350 / (0.3 * 3048) * abs(3048 - summary["apogee_official_agl_m"]))
    assert summary["official_minus_geometric_m"] == pytest.approx(
        summary["apogee_official_agl_m"] - summary["apogee_agl_m"]
    )
    altimeter = read_columns_csv(out / "altimeter.csv")
    assert np.nanmax(altimeter["altitude_agl_m"]) == pytest.approx(summary["apogee_official_agl_m"])
    assert np.all(np.diff(truth["time_s"]) > 0)
    assert np.median(np.diff(truth["time_s"])) == pytest.approx(0.001, rel=1e-6)
    for name in ("flight.png", "ground_track.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "apogee" in result.stdout and "points" in result.stdout


def test_fly_with_brakes_and_wind_changes_the_flight(tmp_path):
    base = tellsim("fly", "--mode", "truth", "--no-plots", "--out", tmp_path / "a")
    braked = tellsim(
        "fly",
        "--mode",
        "truth",
        "--brakes",
        "0.5",
        "--wind-speed",
        "5",
        "--wind-from",
        "270",
        "--no-plots",
        "--out",
        tmp_path / "b",
    )
    assert base.returncode == 0 and braked.returncode == 0, braked.stderr
    a = json.loads((tmp_path / "a/summary.json").read_text())
    b = json.loads((tmp_path / "b/summary.json").read_text())
    assert b["apogee_agl_m"] < a["apogee_agl_m"] - 200
    assert b["apogee_east_m"] < -50  # wind from the west: turned upwind, to the west
    assert not (tmp_path / "a/flight.png").exists()


def _bad_rocket(tmp_path, old, new):
    text = TELL_TOML.read_text()
    assert old in text
    path = tmp_path / "rocket.toml"
    path.write_text(text.replace(old, new).replace('"data/', f'"{REPO}/aircraft/tell/data/'))
    return path


@pytest.mark.parametrize(
    "case, expect",
    [
        ("missing", "not found"),
        ("malformed", "not valid TOML"),
        ("negative_mass", "mass_kg must be positive"),
        ("unknown_motor", "thrust curve not found"),
        ("unknown_key", "unknown key"),
        ("wind_nan", "finite"),
        ("brakes_range", "within 0..1"),
    ],
)
def test_bad_input_is_one_clear_line(tmp_path, case, expect):
    out = tmp_path / "out"
    args = ["fly", "--mode", "truth", "--no-plots", "--out", out]
    if case == "missing":
        args += ["--rocket", tmp_path / "nope.toml"]
    elif case == "malformed":
        (tmp_path / "bad.toml").write_text("[rocket\nname = 'x'\n")
        args += ["--rocket", tmp_path / "bad.toml"]
    elif case == "negative_mass":
        args += ["--rocket", _bad_rocket(tmp_path, "mass_kg = 18.05", "mass_kg = -18.05")]
    elif case == "unknown_motor":
        args += ["--rocket", _bad_rocket(tmp_path, "AeroTech_M2400T.csv", "AeroTech_M9999.csv")]
    elif case == "unknown_key":
        args += ["--rocket", _bad_rocket(tmp_path, "rate_limit_per_s", "rate_limt_per_s")]
    elif case == "wind_nan":
        args += ["--wind-speed", "nan"]
    elif case == "brakes_range":
        args += ["--brakes", "1.5"]
    result = tellsim(*args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("tellsim: error:") and expect in lines[0]
    assert "Traceback" not in result.stderr + result.stdout
    assert not out.exists()


def test_failed_run_leaves_earlier_results_untouched(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text('{"apogee_agl_m": 1}\n')
    result = tellsim("fly", "--mode", "truth", "--out", out, "--rocket", tmp_path / "missing.toml")
    assert result.returncode == 2
    assert (out / "summary.json").read_text() == '{"apogee_agl_m": 1}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no staging directory left behind


def test_build_check_reports_sync():
    result = tellsim("build", "--check")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "in sync" in result.stdout


def test_open_mode_writes_one_csv_per_sensor_for_either_suite(tmp_path):
    for suite, ids, baro_id in (
        ("tell2018", ["accel", "baro1", "baro2", "baro3", "gps", "gyro"], "baro1"),
        ("cheap", ["baro", "imu_accel", "imu_gyro"], "baro"),
    ):
        out = tmp_path / suite
        result = tellsim(
            "fly", "--mode", "open", "--no-plots", "--out", out, "--sensors", REPO / f"sim/sensors/suites/{suite}.toml"
        )
        assert result.returncode == 0, result.stderr
        assert sorted(p.stem for p in (out / "sensors").glob("*.csv")) == ids
        baro = read_columns_csv(out / "sensors" / f"{baro_id}.csv")
        assert list(baro)[0] == "time_s" and "pressure_pa" in baro


def test_bad_suite_file_is_one_line(tmp_path):
    bad = tmp_path / "suite.toml"
    bad.write_text('[suite]\nname = "x"\n[sensors.b]\nkind = "barometer"\nrate_hz = -1.0\n')
    result = tellsim("fly", "--mode", "open", "--sensors", bad, "--out", tmp_path / "o")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "rate_hz must be positive" in result.stderr
    assert not (tmp_path / "o").exists()


def test_open_mode_with_command_line_faults_writes_faulty_samples_and_plots(tmp_path):
    out = tmp_path / "faulty"
    result = tellsim(
        "fly",
        "--mode",
        "open",
        "--out",
        out,
        "--fault",
        "baro1:stuck@5",
        "--fail",
        "baro2@8",
        "--fault",
        "accel:bias_step@6-7=2.5",
    )
    assert result.returncode == 0, result.stderr
    baro1 = read_columns_csv(out / "sensors" / "baro1.csv")
    after = baro1["time_s"] >= 5.0
    assert np.ptp(baro1["pressure_pa"][after]) == 0.0 and np.ptp(baro1["pressure_pa"][~after]) > 1000.0
    assert read_columns_csv(out / "sensors" / "baro2.csv")["time_s"].max() < 8.0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["sensor_faults"]["baro2"] == [{"kind": "dropout", "start_s": 8.0, "end_s": None, "value": 0.0}]
    assert summary["sensor_faults"]["accel"][0]["end_s"] == 7.0
    pngs = sorted(p.name for p in (out / "sensors").glob("*.png"))
    assert pngs == ["accel.png", "baro1.png", "baro2.png", "baro3.png", "gps.png", "gyro.png", "noise_psd.png"]
    assert all((out / "sensors" / name).stat().st_size > 20_000 for name in pngs)


@pytest.mark.parametrize(
    "args, expect",
    [
        (["--mode", "open", "--fault", "baro9:stuck@5"], "unknown sensor 'baro9'"),
        (["--mode", "open", "--fault", "baro1:melt@5"], "kind must be one of"),
        (["--mode", "open", "--fail", "baro1"], "expected SENSOR@TIME_S"),
        (["--mode", "truth", "--fail", "baro1@5"], "need a mode with sensors"),
    ],
)
def test_bad_faults_are_one_line(tmp_path, args, expect):
    result = tellsim("fly", "--no-plots", "--out", tmp_path / "o", *args)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and expect in result.stderr, result.stderr
    assert not (tmp_path / "o").exists()


def test_fit_noise_writes_models_from_a_log(tmp_path):
    out = tmp_path / "juno.toml"
    result = tellsim("fit-noise", REPO / "sim/data/flights/juno3_2023", "--format", "rrc3", "--out", out)
    assert result.returncode == 0, result.stderr
    assert "[pressure_pa.coast]" in out.read_text()
    missing = tellsim("fit-noise", tmp_path / "nolog", "--out", tmp_path / "x.toml")
    assert missing.returncode == 2 and "not found" in missing.stderr and not (tmp_path / "x.toml").exists()


def test_fly_open_with_estimator_writes_estimate_and_summary(tmp_path):
    out = tmp_path / "est"
    result = tellsim("fly", "--mode", "open", "--estimator", "ekf", "--fail", "gps@5", "--out", out)
    assert result.returncode == 0, result.stderr
    est = read_columns_csv(out / "estimate.csv")
    assert {"time_s", "h_m", "v_mps", "h_var", "used_baro1", "used_gps"} <= set(est)
    assert est["used_gps"][est["time_s"] > 5.5].sum() == 0 and est["used_baro1"].sum() > 1000
    summary = json.loads((out / "summary.json").read_text())["estimator"]
    for key in (
        "flops_per_step",
        "alt_rms_error_m",
        "alt_max_error_m",
        "vel_rms_error_mps",
        "settling_time_s",
        "apogee_time_error_s",
    ):
        assert isinstance(summary[key], (int, float)), key
    assert summary["alt_max_error_m"] < 2.0 and (out / "estimate.png").stat().st_size > 20_000


@pytest.mark.parametrize(
    "args, expect",
    [
        (["--estimator", "kalmann"], "unknown estimator 'kalmann'"),
        (["--estimator-config", "missing.toml"], "not found"),
    ],
)
def test_bad_estimator_on_the_command_line_is_one_line(tmp_path, args, expect):
    result = tellsim("fly", "--mode", "open", "--no-plots", "--out", tmp_path / "o", *args)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and expect in result.stderr, result.stderr


def test_estimators_table_has_the_issue_columns(tmp_path):
    out = tmp_path / "table"
    result = tellsim(
        "estimators",
        "--estimators",
        "ekf,point_mass",
        "--scenarios",
        "nominal,fail_accel",
        "--no-offset-experiment",
        "--workers",
        "1",
        "--out",
        out,
    )
    assert result.returncode == 0, result.stderr
    lines = (out / "estimators.csv").read_text().splitlines()
    header = lines[0].split(",")
    for column in (
        "estimator",
        "scenario",
        "flops_per_step",
        "alt_rms_error_m",
        "alt_max_error_m",
        "vel_rms_error_mps",
        "settling_time_s",
        "apogee_time_error_s",
    ):
        assert column in header
    rows = [dict(zip(header, line.split(","))) for line in lines[1:]]
    assert {(r["estimator"], r["scenario"]) for r in rows} == {
        ("ekf", "nominal"),
        ("ekf", "fail_accel"),
        ("point_mass", "nominal"),
        ("point_mass", "fail_accel"),
    }
    assert "| ekf | nominal |" in (out / "estimators.md").read_text()
    bad = tellsim("estimators", "--scenarios", "nominal,moon", "--out", tmp_path / "bad")
    assert bad.returncode == 2 and "unknown scenario 'moon'" in bad.stderr


def test_estimate_log_on_the_hedy_flight(tmp_path):
    out = tmp_path / "hedy"
    result = tellsim("estimate-log", REPO / "sim/data/flights/hedy_2025", "--out", out)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    # the CATS computer's own apogee is 5230 m at 33.3 s; an independent estimate from the same raw
    # data should land within 1 % and 0.5 s of it
    assert abs(summary["apogee_m"] - summary["log_apogee_m"]) < 0.01 * summary["log_apogee_m"]
    assert abs(summary["apogee_time_difference_s"]) < 0.5
    assert (out / "estimate_log.png").exists()


def test_estimate_log_generic_csv_with_a_column_mapping(tmp_path):
    log = REPO / "sim/data/flights/juno3_2023/cots_altimeter.csv"
    out = tmp_path / "juno"
    result = tellsim(
        "estimate-log",
        log,
        "--format",
        "csv",
        "--columns",
        "time=time,pressure=pressure:hpa,height=altitude",
        "--pad-elevation",
        "1480",
        "--out",
        out,
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    # the RRC3's smooth peak is 3151.5 m at about 26 s (its maximum, 3213 m, is the ejection charge's
    # pressure pulse); barometer-only at 20 Hz and 0.1 hPa should land within 1 %
    assert abs(summary["apogee_m"] - 3151.5) < 32.0
    assert 25.0 < summary["apogee_time_s"] < 27.5
    bad = tellsim(
        "estimate-log", log, "--format", "csv", "--columns", "time=time,pressure=nope", "--out", tmp_path / "x"
    )
    assert bad.returncode == 2 and "column 'nope' missing" in bad.stderr


def test_print_config_flies_again_to_the_same_result(tmp_path):
    first = tmp_path / "a"
    printed = tellsim(
        "fly", "--print-config", "--wind-speed", "3", "--fail", "baro2@6", "--no-compare", "--no-plots", "--out", first
    )
    assert printed.returncode == 0, printed.stderr
    config = tmp_path / "run.toml"
    config.write_text(printed.stdout)
    assert 'estimator = "ekf"' in printed.stdout and "wind_speed = 3.0" in printed.stdout
    assert tellsim("fly", "--config", config).returncode == 0
    again = tellsim("fly", "--config", config, "--out", tmp_path / "b")
    assert again.returncode == 0, again.stderr
    a = json.loads((first / "summary.json").read_text())
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert a["apogee_agl_m"] == b["apogee_agl_m"] and a["wind_speed_mps"] == 3.0


@pytest.mark.parametrize(
    "text, expect",
    [
        ("[fly]\nwind_sped = 3.0\n", "fly.wind_sped: unknown key"),
        ("[fly]\nwind_speed = -3.0\n", "must not be negative"),
        ("[fly]\nmode = 'warp'\n", "must be one of"),
        ("[flight]\nmode = 'closed'\n", "unknown table [flight]"),
    ],
)
def test_bad_run_configuration_is_one_line(tmp_path, text, expect):
    config = tmp_path / "run.toml"
    config.write_text(text)
    result = tellsim("fly", "--config", config, "--out", tmp_path / "o")
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and expect in result.stderr, result.stderr
    assert not (tmp_path / "o").exists()


def test_closed_loop_is_the_default_and_reports_the_comparisons(tmp_path):
    out = tmp_path / "closed"
    result = tellsim("fly", "--out", out)
    assert result.returncode == 0, result.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["mode"] == "closed" and abs(s["apogee_error_m"]) < 3.0
    for key in ("points", "points_unbraked", "points_oracle", "points_lost_to_estimation", "apogee_agl_m"):
        assert isinstance(s[key], float), key
    assert {"closed_loop.png", "estimate.csv", "control.csv", "truth.csv"} <= {p.name for p in out.iterdir()}
    control = read_columns_csv(out / "control.csv")
    assert {"time_s", "command", "predicted_apogee_m", "state_code"} <= set(control)


@pytest.mark.parametrize(
    "args, problem",
    [
        (("--seconds", "-1"), "--seconds must be a positive number"),  # was a numpy warning and exit 1
        (("--precision", "quad"), "--precision takes float, double or both"),
        (("--flight-code", "lib.so"), "needs the flight code's C source"),
    ],
)
def test_bad_target_bench_options_are_one_line(tmp_path, args, problem):
    result = tellsim("target-bench", *args, "--out", tmp_path / "tb")
    assert result.returncode == 2 and problem in result.stderr and result.stderr.count("\n") == 1
    assert not (tmp_path / "tb").exists()


def test_target_bench_precision_both_is_both_builds():
    """The help's 'float, double or both': `both` had been refused as not a precision."""
    from sim.cli_target_bench import builds_asked
    from sim.errors import TellsimError

    assert builds_asked("both") == builds_asked("float,double") == ["float", "double"]
    assert builds_asked(" double ") == ["double"]
    with pytest.raises(TellsimError, match="--precision takes float, double or both"):
        builds_asked("both,quad")


def test_estimators_table_takes_the_measured_cycles_of_the_c_estimator(tmp_path):
    """--cycles puts target-bench's measured float cycles beside the default estimator's counted flops
    (the only estimator in C), '-' for the others; a file that is not target-bench's is one line."""
    import json

    bench = tmp_path / "target_bench.json"
    bench.write_text(json.dumps({"builds": [
        {"real": "float", "estimator_step_cycles_mean": 6341.0, "estimator_step_cycles_worst": 15854.0},
        {"real": "double", "estimator_step_cycles_mean": 44795.0, "estimator_step_cycles_worst": 118510.0},
    ]}))  # fmt: skip
    out = tmp_path / "table"
    options = ["--no-offset-experiment", "--no-plots", "--workers", "1", "--cycles", bench, "--out", out]
    result = tellsim("estimators", "--estimators", "ekf,point_mass", "--scenarios", "nominal", *options)
    assert result.returncode == 0, result.stderr
    lines = [line.split(" | ") for line in (out / "estimators.md").read_text().splitlines() if line.startswith("| ")]
    header = lines[0]
    rows = {cells[0].strip("| "): dict(zip(header, cells)) for cells in lines[1:]}
    assert (
        rows["ekf"]["m4f_float_cycles_per_step"] == "6341" and rows["ekf"]["m4f_float_cycles_max_per_step"] == "15854"
    )
    assert rows["point_mass"]["m4f_float_cycles_per_step"] == "-"
    bench.write_text("{}")
    bad = tellsim("estimators", "--cycles", bench, "--out", tmp_path / "bad")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--cycles" in bad.stderr
    assert not (tmp_path / "bad").exists()
