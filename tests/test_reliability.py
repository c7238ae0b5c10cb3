"""Issue 16: campaigns that cannot lie, flights that fail safe, one line instead of a traceback.

Each test is named after the failure it guards against; each failed before its fix.
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sim.campaign import ROW_KEYS, fly_flight, read_rows
from sim.cli import main
from sim.errors import TellsimError
from tests.conftest import REPO
from tests.test_campaign import comparable, spec

TELL = REPO / "aircraft/tell/rocket.toml"
TELL_TEXT = TELL.read_text().replace('"data/', f'"{REPO}/aircraft/tell/data/')


def run(*args) -> int:
    """The CLI in this process (its one-line errors on stderr, capsys captures them); argparse's
    usage errors exit through SystemExit."""
    try:
        return main([str(a) for a in args])
    except SystemExit as exc:
        return exc.code


def rocket_file(tmp_path: Path, *replacements: tuple[str, str], name: str = "r.toml") -> Path:
    text = TELL_TEXT
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return path


def one_line_error(capsys, rc: int, *fragments: str) -> str:
    """Exit 2 and one line `tellsim: error: ...` (a campaign's progress lines may come before it)."""
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.splitlines()
    assert "Traceback" not in err and lines and lines[-1].startswith("tellsim: error:"), err
    assert sum(line.startswith("tellsim: error:") for line in lines) == 1, err
    assert all("flights/min" in line for line in lines[:-1]), err
    for fragment in fragments:
        assert fragment in lines[-1], err
    return lines[-1]


def truth_campaign(out: Path, runs: int, *extra) -> int:
    return run(
        "score", "--runs", runs, "--mode", "truth", "--workers", 1, "--seed", 11, "--no-plots", "--out", out, *extra
    )


# -- 1. a torn last row ---------------------------------------------------------------------------
def test_a_torn_last_row_is_cut_off_and_its_flight_flown_again(tmp_path):
    out = tmp_path / "camp"
    assert truth_campaign(out, 3) == 0
    whole = (out / "flights.csv").read_text()
    lines = whole.splitlines(keepends=True)
    torn = "".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2]  # a full disk mid-row
    (out / "flights.csv").write_text(torn)
    assert truth_campaign(out, 3, "--resume") == 0
    rows = read_rows(out / "flights.csv")
    assert len(rows) == 3 and sorted(int(r["index"]) for r in rows) == [0, 1, 2]
    assert comparable(rows) == comparable(read_rows_text(whole, tmp_path))


def test_a_finished_campaign_writes_its_rows_in_flight_order(tmp_path):
    """Rows are appended as the workers finish them (0, 1, 3, 2 with two workers); a finished
    campaign rewrites them in flight order, cell for cell, so two runs write the same file."""
    out = tmp_path / "camp"
    assert truth_campaign(out, 3) == 0
    header, *rows = (out / "flights.csv").read_text().splitlines(keepends=True)
    (out / "flights.csv").write_text(header + rows[2] + rows[0] + rows[1])  # completion order
    assert truth_campaign(out, 4, "--resume") == 0
    header_after, *after = (out / "flights.csv").read_text().splitlines(keepends=True)
    assert header_after == header and after[:3] == rows
    assert [int(line.split(",", 1)[0]) for line in after] == [0, 1, 2, 3]


def read_rows_text(text: str, tmp_path: Path) -> list[dict]:
    path = tmp_path / "reference.csv"
    path.write_text(text)
    return read_rows(path)


def test_reports_are_written_whole_or_not_at_all(tmp_path, monkeypatch):
    from sim import campaign_store

    target = tmp_path / "summary.json"
    target.write_text('{"before": true}\n')

    def full_disk(fd, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(campaign_store.os, "fsync", full_disk)
    with pytest.raises(TellsimError, match="No space left"):
        campaign_store.write_atomically(target, '{"after": true}\n')
    assert target.read_text() == '{"before": true}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]  # no temporary file left


# -- 2. resume with other options --------------------------------------------------------------------
def test_resume_with_another_configuration_is_refused_naming_the_option(tmp_path, capsys):
    out = tmp_path / "camp"
    assert truth_campaign(out, 2) == 0
    capsys.readouterr()
    one_line_error(
        capsys, truth_campaign(out, 3, "--resume", "--seed", 7), "--resume with another configuration", "seed"
    )
    one_line_error(
        capsys,
        run(
            "score",
            "--runs",
            3,
            "--resume",
            "--mode",
            "closed",
            "--controller",
            "bang_bang",
            "--seed",
            11,
            "--no-plots",
            "--out",
            out,
            "--workers",
            1,
        ),
        "another configuration",
    )
    assert len(read_rows(out / "flights.csv")) == 2  # nothing was flown or written
    assert truth_campaign(out, 3, "--resume", "--workers", 2) == 0  # more flights and workers may change
    assert len(read_rows(out / "flights.csv")) == 3
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["configuration"]["seed"] == 11 and len(manifest["hash"]) == 16


def test_resume_of_a_campaign_whose_rocket_file_changed_is_refused(tmp_path, capsys):
    rocket = rocket_file(tmp_path, ("mass_kg = 18.05", "mass_kg = 18.05"))
    out = tmp_path / "camp"
    assert truth_campaign(out, 1, "--rocket", rocket) == 0
    rocket.write_text(rocket.read_text().replace("mass_kg = 18.05", "mass_kg = 18.5"))
    capsys.readouterr()
    one_line_error(capsys, truth_campaign(out, 2, "--resume", "--rocket", rocket), "rocket_sha256")


# -- 3. two campaigns on one --out ---------------------------------------------------------------------
def test_a_second_campaign_on_the_same_directory_is_refused(tmp_path, capsys):
    """The lock is a process's: another process holds it here, as a running campaign would."""
    out = tmp_path / "camp"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\nfrom sim.campaign_store import CampaignDirectory\n"
            f"with CampaignDirectory({str(out)!r}, {{}}, resume=False):\n    print('held', flush=True)\n"
            "    time.sleep(60)\n",
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        one_line_error(capsys, truth_campaign(out, 2, "--resume"), "another campaign is writing into")
    finally:
        holder.kill()
        holder.wait()
    assert not (out / "flights.csv").exists()


# -- 4. every flight failed --------------------------------------------------------------------------
def test_a_campaign_in_which_every_flight_failed_exits_non_zero_with_its_errors(tmp_path, capsys):
    dispersions = tmp_path / "wide.toml"
    dispersions.write_text("[airframe]\ndrag_std = 1000.0\n")  # every drag scale out of range
    out = tmp_path / "camp"
    rc = truth_campaign(out, 3, "--dispersions", dispersions)
    one_line_error(capsys, rc, "every one of its 3 flights failed")
    report = (out / "report.md").read_text()
    assert "Failed flights: 3 of 3, by error" in report and "drag_scale must be within" in report
    figures = json.loads((out / "summary.json").read_text())
    assert figures["failed"] == 3 and figures["failures"][0]["flights"] == 3


@pytest.mark.parametrize(
    "option",
    [("--mach-limit", "nan"), ("--controller-rate", "nan"), ("--controller-rate", "1e6"), ("--controller-rate", "300")],
)
def test_score_validates_its_options_as_fly_does(tmp_path, capsys, option):
    rc = run("score", "--runs", 2, "--out", tmp_path / "camp", *option)
    one_line_error(capsys, rc)
    assert not (tmp_path / "camp" / "flights.csv").exists()


def test_a_suite_the_estimator_cannot_fly_on_is_refused_before_flying(tmp_path, capsys):
    suite = tmp_path / "no_gyro.toml"
    text = (REPO / "sim/sensors/suites/tell2018.toml").read_text()
    start = text.index("[sensors.gyro]")
    suite.write_text(text[:start] + text[text.index("[sensors.baro1]") :])
    one_line_error(capsys, run("score", "--runs", 2, "--sensors", suite, "--out", tmp_path / "camp"), "gyroscope")
    one_line_error(capsys, run("fly", "--sensors", suite, "--no-plots", "--out", tmp_path / "fly"), "gyroscope")


# -- 5. one command per directory --------------------------------------------------------------------
def test_a_campaign_is_not_written_over_a_flights_results_nor_a_flight_over_a_campaign(tmp_path, capsys):
    flight = tmp_path / "flight"
    assert run("fly", "--mode", "truth", "--no-plots", "--out", flight) == 0
    before = (flight / "summary.json").read_text()
    capsys.readouterr()
    one_line_error(capsys, truth_campaign(flight, 2), "another command's results")
    assert (flight / "summary.json").read_text() == before
    camp = tmp_path / "camp"
    assert truth_campaign(camp, 1) == 0
    capsys.readouterr()
    one_line_error(capsys, run("fly", "--mode", "truth", "--no-plots", "--out", camp), "not a flight's results")
    assert (camp / "flights.csv").exists() and (camp / "report.md").exists()


# -- 6. every sensor failed ----------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["closed", "oracle"])
@pytest.mark.parametrize("at_s", [0.0, 5.0])
def test_every_sensor_failed_keeps_the_brakes_closed_and_the_flight_scores(tell, mode, at_s):
    from sim.closed_loop import closed_loop_flights, closed_loop_summary
    from sim.scenario import truth_scenario
    from sim.sensors.faults import parse_fault
    from sim.sensors.suite import DEFAULT_SUITE, load_suite, with_faults
    from tests.test_closed_loop import setup_for

    suite = load_suite(DEFAULT_SUITE)
    suite = with_faults(suite, [parse_fault(f"{s.spec.id}:dropout@{at_s:g}") for s in suite.sensors])
    results = closed_loop_flights(tell, truth_scenario(tell), suite, 1, setup_for(tell), mode, compare=False)
    summary = closed_loop_summary(results, tell, mode)
    assert np.isfinite(summary["points"]) and np.isfinite(summary["apogee_official_agl_m"])
    c = results[mode].control
    if mode == "closed":
        late = c["time_s"] > at_s + 1.6  # the no-data rule: 1.5 s without a sample
        assert np.all(c["command"][late] == 0.0)
        if at_s > 0:
            assert np.all(c["state"][late & (c["time_s"] > 4.0)] == 5)  # "no_data"


# -- 7. a non-flight must not score ---------------------------------------------------------------------
def test_a_rocket_that_never_leaves_the_rail_is_an_error_not_a_score(tmp_path, tell):
    from sim.model_files import model_files
    from sim.rocket import load_rocket
    from sim.scenario import truth_scenario
    from sim.truth import fly_truth

    heavy = load_rocket(rocket_file(tmp_path, ("mass_kg = 18.05", "mass_kg = 1000.0")))
    with model_files(heavy) as files, pytest.raises(TellsimError, match="never left the rail"):
        fly_truth(files.jsbsim_root, files.model_name, truth_scenario(heavy, max_time_s=6.0))
    with pytest.raises(TellsimError, match="rail_length_m must be at least 0.5"):
        load_rocket(rocket_file(tmp_path, ("rail_length_m = 5.18", "rail_length_m = 1e-9"), name="short.toml"))


def test_a_campaign_row_of_a_rocket_that_stays_on_the_rail_is_failed(tmp_path, monkeypatch):
    from sim.truth import TruthScenario

    heavy = rocket_file(tmp_path, ("mass_kg = 18.05", "mass_kg = 1000.0"))
    monkeypatch.setattr(TruthScenario, "max_time_s", 6.0)
    row = fly_flight(spec(rocket_path=str(heavy)), 0)
    assert row["status"] == "failed" and "never left the rail" in row["error"]


# -- 8. rates the loop cannot honour ----------------------------------------------------------------------
@pytest.mark.parametrize("rate", ["1e6", "300", "0.3"])
def test_a_controller_rate_the_loop_cannot_honour_is_refused(tmp_path, capsys, rate):
    one_line_error(
        capsys, run("fly", "--controller-rate", rate, "--no-plots", "--out", tmp_path / "f"), "controller rate"
    )


def test_a_telemetry_rate_above_the_loops_is_capped(tmp_path, capsys):
    tlog = tmp_path / "f.tlog"
    assert (
        run("fly", "--telemetry-rate", "1e6", "--tlog", tlog, "--no-compare", "--no-plots", "--out", tmp_path / "f")
        == 0
    )
    assert "so telemetry goes at 100 Hz" in capsys.readouterr().out
    assert tlog.stat().st_size < 20e6


# -- 9-10. bad data refused ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "row, message", [("0.5,nan", "not finite"), ("0.5,inf", "not finite"), ("1.1,0.001", "is not drag")]
)
def test_a_drag_table_with_nan_inf_or_a_corrupt_row_is_refused(tmp_path, capsys, row, message):
    from sim.rocket import load_rocket

    (tmp_path / "cd.csv").write_text(f"0.1,0.40\n{row}\n1.5,0.45\n")
    rocket = rocket_file(
        tmp_path,
        (f'file = "{REPO}/aircraft/tell/data/calisto_power_off_cd.csv", scale = 0.80', 'file = "cd.csv", scale = 1.0'),
    )
    with pytest.raises(TellsimError, match=message):
        load_rocket(rocket)
    one_line_error(capsys, run("build", "--rocket", rocket), message)
    assert not (tmp_path / "tell.xml").exists()


def test_a_negative_thrust_point_is_refused_and_logging_noise_is_clipped_and_said(tmp_path, capsys):
    from sim.motor import load_thrust_curve

    (tmp_path / "bad.csv").write_text("0,0\n0.1,2000\n1.0,-50\n2.0,1500\n3.0,0\n")
    with pytest.raises(TellsimError, match="negative beyond logging noise"):
        load_thrust_curve(tmp_path / "bad.csv")
    (tmp_path / "noisy.csv").write_text("0,0\n0.1,2000\n1.0,1800\n2.0,1500\n2.9,-5\n3.0,0\n")
    curve = load_thrust_curve(tmp_path / "noisy.csv")
    assert curve.clipped_points == 1 and curve.thrust_n.min() == 0.0


def test_a_reversed_barometer_range_is_refused(tmp_path):
    from sim.sensors.suite import load_suite

    suite = tmp_path / "s.toml"
    suite.write_text(
        (REPO / "sim/sensors/suites/tell2018.toml")
        .read_text()
        .replace("range = [30000.0, 110000.0]", "range = [110000.0, 30000.0]", 1)
    )
    with pytest.raises(TellsimError, match="range must be"):
        load_suite(suite)


# -- 11-13. logs --------------------------------------------------------------------------------------------
def _csv_log(path: Path, accel_offset: float, repeat: bool = False) -> Path:
    t = np.arange(-1.0, 30.0, 0.01)
    h = np.where(t < 0, 0.0, np.where(t < 3, 50 * t**2, 450 + 300 * (t - 3) - 4.9 * (t - 3) ** 2))
    p = 86000.0 * (1 - 0.0065 * h / 300.0) ** 5.26
    a = np.where(t < 0, 9.81, np.where(t < 3, 110.0, -2.0)) - accel_offset
    rows = [f"{x:.3f},{y:.2f},{z:.3f}" for x, y, z in zip(t, p, a)]
    if repeat:
        rows = [r for row in rows for r in (row, row)]  # every time stamp twice, as AltOS exports
    path.write_text("time,pressure,accel\n" + "\n".join(rows) + "\n")
    return path


def test_estimate_log_without_valid_pressure_is_an_error(tmp_path, capsys):
    log = tmp_path / "nopressure.csv"
    log.write_text("time,pressure\n" + "\n".join(f"{0.01 * i:.2f},nan" for i in range(100)) + "\n")
    one_line_error(
        capsys,
        run(
            "estimate-log", log, "--format", "csv", "--columns", "time=time,pressure=pressure", "--out", tmp_path / "e"
        ),
        "no valid pressure",
    )


def test_estimate_log_with_gravity_removed_from_the_accelerometer(tmp_path, capsys):
    log = _csv_log(tmp_path / "altos.csv", accel_offset=9.81, repeat=True)
    mapping = "time=time,pressure=pressure,accel=accel:mps2"
    one_line_error(
        capsys,
        run("estimate-log", log, "--format", "csv", "--columns", mapping, "--out", tmp_path / "e"),
        "gravity removed",
    )
    assert (
        run("estimate-log", log, "--format", "csv", "--columns", mapping + ":gravity_removed", "--out", tmp_path / "e")
        == 0
    )
    summary = json.loads((tmp_path / "e" / "summary.json").read_text())
    assert summary["apogee_m"] > 1000.0


def test_a_cats_log_whose_time_runs_backwards_is_refused_as_csv_logs_are(tmp_path, capsys):
    import shutil

    log = tmp_path / "cats"
    shutil.copytree(REPO / "sim/data/flights/hedy_2025", log)
    lines = (log / "baro.csv").read_text().splitlines(keepends=True)
    lines[200], lines[201] = lines[201], lines[200]
    (log / "baro.csv").write_text("".join(lines))
    one_line_error(capsys, run("estimate-log", log, "--out", tmp_path / "e"), "runs backwards")


# -- 14. one line, never a traceback ----------------------------------------------------------------------------
def test_one_line_errors_for_files_that_are_not_what_they_claim(tmp_path, capsys):
    (tmp_path / "motor.eng").write_bytes(b"\xff\xfe\x00binary")
    rocket = rocket_file(tmp_path, (f'"{REPO}/aircraft/tell/data/AeroTech_M2400T.csv"', '"motor.eng"'))
    one_line_error(capsys, run("fly", "--mode", "truth", "--rocket", rocket, "--out", tmp_path / "f"), "UTF-8")
    empty = tmp_path / "empty"
    empty.mkdir()
    for name in ("baro.csv", "imu.csv", "flightInfo.csv"):
        (empty / name).write_text("")
    one_line_error(capsys, run("estimate-log", empty, "--out", tmp_path / "e"), "empty")
    one_line_error(capsys, run("fit-noise", empty, "--out", tmp_path / "n.toml"), "empty")
    truncated = tmp_path / "cats"
    truncated.mkdir()
    for name in ("baro.csv", "imu.csv", "flightInfo.csv"):
        text = (REPO / "sim/data/flights/hedy_2025" / name).read_text()
        (truncated / name).write_text(text[: len(text) // 3].rsplit("\n", 1)[0] + "\n1.0,BARO0")
    rc = run("estimate-log", truncated, "--out", tmp_path / "e")
    one_line_error(capsys, rc)


def test_one_line_errors_for_a_truncated_tlog(tmp_path, capsys):
    tlog = tmp_path / "f.tlog"
    assert run("fly", "--tlog", tlog, "--no-compare", "--no-plots", "--out", tmp_path / "f") == 0
    data = tlog.read_bytes()
    (tmp_path / "torn.tlog").write_bytes(data[: len(data) // 2 + 3])
    capsys.readouterr()
    one_line_error(capsys, run("replay", tmp_path / "torn.tlog", "--mavlink", "udpout:127.0.0.1:9"), "truncated")


@pytest.mark.parametrize(
    "args, fragment",
    [
        (("fly", "--system-id", "300"), "1..255"),
        (("fly", "--tlog", "{tmp}"), "is a directory"),
        (("fly", "--mode", "truth", "--out", "{tmp}/" + "x" * 300), "File name too long"),
        (("score", "--runs", "2", "--out", "{tmp}/file"), "not a directory"),
        (("score", "--runs", "2", "--out", "/proc/tellsim"), "cannot create"),
        (("score", "--runs", "2", "--scheduler", "notaurl", "--out", "{tmp}/c"), "expected tcp://HOST:PORT"),
        (("tune", "--quantile", "150", "--out", "{tmp}/t"), "percentile within 0..100"),
    ],
)
def test_one_line_errors_for_bad_options(tmp_path, capsys, args, fragment):
    (tmp_path / "file").write_text("")
    rc = run(*(a.replace("{tmp}", str(tmp_path)) for a in args))
    one_line_error(capsys, rc, fragment)


def test_a_garbage_row_on_resume_is_one_line_naming_it(tmp_path, capsys):
    out = tmp_path / "camp"
    assert truth_campaign(out, 2) == 0
    with (out / "flights.csv").open("a") as handle:
        handle.write("garbage,row\n")
    capsys.readouterr()
    one_line_error(capsys, truth_campaign(out, 3, "--resume"), "line 4 is not a flight row")


def test_a_full_disk_during_fly_and_score_is_one_line_and_keeps_what_was_written(tmp_path, capsys, monkeypatch):
    from sim import campaign_store, results

    out = tmp_path / "f"
    assert run("fly", "--mode", "truth", "--no-plots", "--out", out) == 0
    before = (out / "summary.json").read_text()

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(results, "write_columns_csv", full)
    capsys.readouterr()
    one_line_error(capsys, run("fly", "--mode", "truth", "--no-plots", "--out", out), "No space left")
    assert (out / "summary.json").read_text() == before
    monkeypatch.setattr(campaign_store.os, "fsync", full)
    one_line_error(capsys, truth_campaign(tmp_path / "camp", 2), "No space left")
    assert not (tmp_path / "camp" / "flights.csv").exists()


# -- 16. nothing left behind -------------------------------------------------------------------------------------
def test_a_failed_flight_with_a_tlog_leaves_no_temporary_tlog(tmp_path, capsys, monkeypatch):
    import tempfile

    from sim import closed_loop

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))

    def boom(*args, **kwargs):
        raise TellsimError("the flight failed")

    monkeypatch.setattr(closed_loop, "closed_loop_flights", boom)
    one_line_error(
        capsys, run("fly", "--tlog", tmp_path / "f.tlog", "--no-plots", "--out", tmp_path / "f"), "the flight failed"
    )
    assert not list(tmp_path.glob("tellsim-*.tlog"))


def test_an_interrupted_flight_leaves_no_staging_directory(tmp_path):
    from sim.results import FLY_RESULT_NAMES, staged_output

    with pytest.raises(KeyboardInterrupt), staged_output(tmp_path / "run", FLY_RESULT_NAMES) as staging:
        (staging / "summary.json").write_text("{}")
        raise KeyboardInterrupt  # what SIGTERM becomes (sim.cli._terminate)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("one_run", [True, False], ids=["fly", "other_commands"])
def test_a_missing_file_inside_the_work_is_not_reported_as_the_output_not_writable(tmp_path, one_run):
    """staged_output reports "cannot write <out>" only for its own moves into place. A file the
    work inside it could not find goes out as itself (naming that file, which the CLI prints in one
    line): it once came out as "cannot write <out>: No such file or directory", blaming a
    directory that was fine (a fresh clone's CI showed it once). The staging is removed and an
    earlier run left as it was."""
    from sim.results import FLY_RESULT_NAMES, staged_output

    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text("earlier")
    missing = tmp_path / "nowhere" / "table.csv"
    with pytest.raises(FileNotFoundError) as raised:
        with staged_output(out, FLY_RESULT_NAMES if one_run else None) as staging:
            (staging / "summary.json").write_text("{}")
            missing.read_text()
    assert raised.value.filename == str(missing)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert (out / "summary.json").read_text() == "earlier"


def test_sigterm_unwinds_a_fly_like_ctrl_c(tmp_path):
    import signal
    import time

    proc = subprocess.Popen(
        [sys.executable, "-m", "sim.cli", "fly", "--out", str(tmp_path / "run")],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 60
    while time.time() < deadline and not list(tmp_path.glob(".run.partial-*")) and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err
    assert not list(tmp_path.glob(".run.*"))


def test_model_directories_of_dead_processes_are_removed_at_the_next_start(tmp_path, monkeypatch):
    import tempfile

    from sim import model_files

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dead = tmp_path / f"{model_files.MODEL_DIR_PREFIX}999999999-abc"
    alive = tmp_path / f"{model_files.MODEL_DIR_PREFIX}{os.getpid()}-def"
    dead.mkdir()
    alive.mkdir()
    monkeypatch.setattr(model_files, "_stale_checked", False)
    model_files._remove_stale_model_dirs()
    assert not dead.exists() and alive.exists()


def test_a_fly_in_another_mode_leaves_only_its_own_files(tmp_path):
    out = tmp_path / "run"
    assert run("fly", "--no-plots", "--no-compare", "--out", out) == 0
    assert (out / "control.csv").exists() and (out / "sensors").is_dir()
    assert run("fly", "--mode", "truth", "--no-plots", "--out", out) == 0
    assert sorted(p.name for p in out.iterdir()) == ["altimeter.csv", "descent.csv", "summary.json", "truth.csv"]


# -- 17. smaller gaps ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "old, new, message",
    [
        ("root_leading_edge_m = 2.17", "root_leading_edge_m = 2.30", "past the tail"),
        ("span_m = 0.13", "span_m = 50.0", "body diameters"),
        ("rail_length_m = 5.18", "rail_length_m = 5000.0", "rail_length_m must be at most"),
    ],
)
def test_implausible_geometry_is_refused(tmp_path, old, new, message):
    from sim.rocket import load_rocket

    with pytest.raises(TellsimError, match=message):
        load_rocket(rocket_file(tmp_path, (old, new)))


def test_a_fault_after_the_flight_is_not_listed_as_one_that_happened(tmp_path):
    assert run("fly", "--fail", "gps@1e9", "--no-plots", "--no-compare", "--out", tmp_path / "f") == 0
    summary = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert summary["faults"] == {}


def test_workers_are_capped_at_the_flights_and_progress_is_a_line_per_10_percent(tmp_path, capsys):
    assert truth_campaign(tmp_path / "c", 2, "--workers", 64) == 0
    captured = capsys.readouterr()
    assert "(2 worker(s))" in captured.out
    assert "\r" not in captured.err and captured.err.count("flights/min") == 2


# -- the acceptance's property and kill tests ----------------------------------------------------------------------
def test_random_edits_to_the_input_files_give_a_clean_load_or_one_line_error(tmp_path):
    """Random TOML edits to the rocket, suite and run configuration readers (hypothesis): every
    outcome is a loaded record or a TellsimError, never another exception."""
    pytest.importorskip("hypothesis")
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from sim.cli import FLY_DEFAULTS, REPO_ROOT, _fly_config_layer, _parser
    from sim.rocket import load_rocket
    from sim.sensors.suite import load_suite

    targets = {
        "rocket": (TELL_TEXT, lambda p: load_rocket(p)),
        "suite": ((REPO / "sim/sensors/suites/tell2018.toml").read_text(), lambda p: load_suite(p)),
        "run": (FLY_DEFAULTS.read_text(), lambda p: _fly_config_layer(_parser().fly_parser, p, REPO_ROOT)),
    }
    values = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.integers(-(10**9), 10**9).map(str),
        st.text(max_size=8).map(json.dumps),
        st.sampled_from(["true", "[]", "{}", "[1, 2]", '"x"', "-0.0"]),
    )

    @settings(max_examples=150, deadline=None, derandomize=True)
    @given(
        which=st.sampled_from(sorted(targets)),
        line=st.integers(0, 400),
        value=values,
        action=st.sampled_from(["set", "drop", "add"]),
    )
    def edit(which, line, value, action):
        text, load = targets[which]
        lines = text.splitlines()
        keyed = [i for i, item in enumerate(lines) if "=" in item and not item.lstrip().startswith("#")]
        i = keyed[line % len(keyed)]
        key = lines[i].split("=", 1)[0]
        if action == "set":
            lines[i] = f"{key}= {value}"
        elif action == "drop":
            del lines[i]
        else:
            lines.insert(i + 1, f"extra_key_{line} = {value}")
        path = tmp_path / f"{which}.toml"
        path.write_text("\n".join(lines) + "\n")
        try:
            load(path)
        except TellsimError as exc:
            assert "\n" not in " ".join(str(exc).split()) and str(exc)

    edit()


def test_a_campaign_killed_anywhere_resumes_to_the_uninterrupted_rows(tmp_path):
    """Killed after a random number of rows, and its file then torn at a random byte, a campaign
    resumes to exactly N rows, each the row of an uninterrupted run."""
    import time

    from sim.campaign import append_row

    rng = np.random.default_rng(5)
    for i in range(5):  # the uninterrupted rows, through the same CSV
        append_row(tmp_path / "reference.csv", fly_flight(spec(), i))
    reference = comparable(read_rows(tmp_path / "reference.csv"))
    for trial in range(2):
        out = tmp_path / f"camp{trial}"
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "sim.cli",
                "score",
                "--runs",
                "5",
                "--mode",
                "truth",
                "--workers",
                "1",
                "--seed",
                "11",
                "--no-plots",
                "--out",
                str(out),
            ],
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        wanted = int(rng.integers(1, 4))
        deadline = time.time() + 120
        while time.time() < deadline and len(read_rows(out / "flights.csv")) < wanted:
            time.sleep(0.05)
        proc.kill()
        proc.wait()
        data = (out / "flights.csv").read_bytes()
        header_end = data.index(b"\n") + 1
        cut = int(rng.integers(header_end, len(data) + 1))
        (out / "flights.csv").write_bytes(data[:cut])  # torn anywhere after the header
        assert truth_campaign(out, 5, "--resume") == 0
        rows = read_rows(out / "flights.csv")
        assert len(rows) == 5 and comparable(rows) == reference
        assert list(rows[0]) == list(ROW_KEYS)


# -- 15. JSBSim stepped from Python is said, not silent ------------------------------------------------------------
def test_stepping_jsbsim_from_python_is_said_on_the_console_and_in_the_summary(tmp_path, capsys, monkeypatch):
    import sim.jsbsim_native as native

    monkeypatch.setenv(native.ENV_SWITCH, "0")
    assert run("fly", "--mode", "truth", "--no-plots", "--out", tmp_path / "f") == 0
    out = capsys.readouterr().out
    assert out.count("JSBSim stepped from Python") == 1 and native.ENV_SWITCH in out
    summary = json.loads((tmp_path / "f" / "summary.json").read_text())
    assert summary["jsbsim_stepping"].startswith("python: ")
    monkeypatch.delenv(native.ENV_SWITCH)
    assert run("fly", "--mode", "truth", "--no-plots", "--out", tmp_path / "g") == 0
    assert json.loads((tmp_path / "g" / "summary.json").read_text())["jsbsim_stepping"] == "compiled"


THROWING_MODEL = '''
import sys
from pathlib import Path

from sim.jsbsim_build import write_files
from sim.loop import fly
from sim.rocket import load_rocket
from sim.scenario import truth_scenario
from sim.sensors.suite import DEFAULT_SUITE, load_suite
from sim.errors import TellsimError
from tests.test_closed_loop import setup_for

root, mode = Path(sys.argv[1]), sys.argv[2]
rocket = load_rocket(Path("aircraft/tell/rocket.toml"))
write_files(rocket, root / "aircraft" / "tell")
system = root / "aircraft" / "tell" / "systems" / "airbrake.xml"
# a function whose second branch names a property that does not exist: JSBSim throws a C++
# exception the first time it evaluates it, 3 s into the flight, inside FGFDMExec::Run()
system.write_text(system.read_text().replace("</system>", """<channel name="boom">
    <fcs_function name="tellsim/test/boom"><function><ifthen>
      <gt><property>simulation/sim-time-sec</property><value>3.0</value></gt>
      <property>no/such-property</property><value>0.0</value>
    </ifthen></function></fcs_function></channel></system>"""))
suite = load_suite(DEFAULT_SUITE)
try:
    if mode == "truth":
        fly(root, "tell", truth_scenario(rocket), "truth")
    else:
        fly(root, "tell", truth_scenario(rocket), "closed", suite, 1, setup_for(rocket))
except TellsimError as exc:
    print("contained:", exc)
'''


@pytest.mark.parametrize("mode", ["truth", "closed"])
def test_a_cpp_exception_inside_jsbsim_is_a_clear_error_not_a_dead_process(tmp_path, mode):
    """JSBSim stepped from compiled code: the exception is caught in sim/native/safe_run.cpp and
    raised as a TellsimError (without the shim the process died with `terminate called`)."""
    script = tmp_path / "throwing.py"
    script.write_text(THROWING_MODEL)
    result = subprocess.run(
        [sys.executable, str(script), str(tmp_path / "model"), mode],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert "contained: JSBSim failed during the flight" in result.stdout and "no/such-property" in result.stdout
    assert "terminate called" not in result.stderr


def test_ctrl_c_during_a_dask_campaign_prints_no_worker_tracebacks(tmp_path):
    import signal
    import time

    out = tmp_path / "camp"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "score",
            "--runs",
            "20",
            "--mode",
            "truth",
            "--dask-local",
            "--workers",
            "2",
            "--no-plots",
            "--out",
            str(out),
        ],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        # as a terminal's foreground job: Ctrl-C at its default (a test run started in the background
        # by a non-interactive shell ignores SIGINT, and an ignored signal stays ignored in children)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(read_rows(out / "flights.csv")) < 2:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the whole process group, workers included
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err and err.rstrip().endswith("tellsim: interrupted")


def test_side_by_side_runs_every_task_and_raises_a_childs_failure_here(tmp_path):
    """The result's files and figures are written by forked children at once (sim.results.side_by_side):
    every task runs to its end, and a child's failure comes back as the parent's one-line error."""
    from sim.results import side_by_side

    def writes(name):
        return lambda: (tmp_path / name).write_text(name)

    side_by_side([writes("a"), writes("b"), writes("c")])
    assert sorted(p.read_text() for p in tmp_path.iterdir()) == ["a", "b", "c"]

    def fails():
        raise TellsimError("the plot could not be drawn")

    with pytest.raises(TellsimError, match="^the plot could not be drawn$"):
        side_by_side([writes("d"), fails, writes("e")])
    assert (tmp_path / "d").is_file() and (tmp_path / "e").is_file()  # the others ran to their end

    def breaks():
        raise ValueError("bad size")

    with pytest.raises(TellsimError, match="task failed: ValueError: bad size"):
        side_by_side([writes("f"), breaks])


def test_a_fly_written_side_by_side_is_the_fly_written_in_turn(tmp_path, monkeypatch):
    """The same files, byte for byte, whether the tables and figures are written at once (forked
    children) or one after the other (one core)."""
    assert main(["fly", "--out", str(tmp_path / "at_once")]) == 0
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    assert main(["fly", "--out", str(tmp_path / "in_turn")]) == 0
    at_once = sorted(p.relative_to(tmp_path / "at_once") for p in (tmp_path / "at_once").rglob("*") if p.is_file())
    in_turn = sorted(p.relative_to(tmp_path / "in_turn") for p in (tmp_path / "in_turn").rglob("*") if p.is_file())
    assert at_once == in_turn and len(at_once) >= 10
    for name in at_once:
        if name.name != "summary.json":  # its wall time differs
            assert (tmp_path / "at_once" / name).read_bytes() == (tmp_path / "in_turn" / name).read_bytes(), name


@pytest.mark.parametrize("rows", [0, 1, 2, 3, 1001])
def test_a_csv_written_in_parts_is_the_csv_written_whole(tmp_path, rows):
    """truth.csv is formatted by two children at once (sim.results.csv_in_parts) and joined: the
    same bytes as write_columns_csv, for any number of rows (none, fewer than parts, odd), and no
    part file is left behind."""
    from sim.results import csv_in_parts, side_by_side, write_columns_csv

    rng = np.random.default_rng(rows)
    columns = {"time_s": np.arange(rows) * 1e-3, "up_m": rng.normal(0, 1e3, rows), "flag": np.ones(rows)}
    columns["up_m"][rows // 2 :] = np.nan if rows > 2 else columns["up_m"][rows // 2 :]
    write_columns_csv(tmp_path / "whole.csv", columns)
    parts, join = csv_in_parts(tmp_path / "parts.csv", columns)
    side_by_side(parts)
    join()
    assert (tmp_path / "parts.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["parts.csv", "whole.csv"]


def test_tasks_started_in_children_can_be_stopped_and_report_their_failure(tmp_path):
    """sim.results.TasksInChildren: `fly` starts the main flight's files while its twins fly; an
    error meanwhile stops them (kill) before the staging directory goes; a failure is raised at wait."""
    from sim.results import TasksInChildren, can_fork_tasks

    if not can_fork_tasks():
        pytest.skip("one core or no fork: the tasks run in turn, in this process")
    started = time.time()
    running = TasksInChildren([lambda: time.sleep(60), lambda: (tmp_path / "done").write_text("x")])
    running.stop()
    assert time.time() - started < 30 and running.children == []

    def fails():
        raise TellsimError("no room for the figure")

    running = TasksInChildren([fails, lambda: (tmp_path / "after").write_text("y")])
    with pytest.raises(TellsimError, match="^no room for the figure$"):
        running.wait()
    assert (tmp_path / "after").read_text() == "y"


def test_tellsim_fly_leaves_at_once_with_its_output_flushed_and_its_exit_status(tmp_path):
    """The `tellsim` command (sim.cli.run) ends a fly with os._exit, skipping the interpreter's
    teardown: what it printed still reaches a pipe, the files are complete, and bad input still
    exits 2."""
    out = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "-m", "sim.cli", "fly", "--mode", "truth", "--no-plots", "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "wrote" in done.stdout.splitlines()[-1]
    truth = (out / "truth.csv").read_text().splitlines()
    assert truth[0].startswith("time_s,") and len(truth) > 20000 and truth[-1].count(",") == truth[0].count(",")
    json.loads((out / "summary.json").read_text())
    bad = subprocess.run(
        [sys.executable, "-m", "sim.cli", "fly", "--rocket", str(tmp_path / "none.toml"), "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 2 and bad.stderr.startswith("tellsim: error:") and bad.stderr.count("\n") == 1, bad.stderr


INTERRUPT_IN_A_C_CALLBACK = """
import ctypes, sys, time
from sim.cli import install_interrupt_handling
install_interrupt_handling()
def raise_interrupt():
    raise KeyboardInterrupt  # what Ctrl-C or SIGTERM raises in whatever Python code runs
callback = ctypes.CFUNCTYPE(None)(raise_interrupt)  # Python called from C, as llvmlite calls numba's cache
try:
    callback()
    time.sleep(5)
    print("carried on")
except KeyboardInterrupt:
    print("interrupted")
"""


@pytest.mark.parametrize("sigint", ["handled", "ignored"])
def test_an_interrupt_inside_a_callback_from_c_still_interrupts_and_prints_no_traceback(tmp_path, sigint):
    """A SIGTERM while numba loaded its kernels (llvmlite's object-cache callback) printed
    "Exception ignored ... Traceback" and the fly carried on (the fresh clone's run of
    test_sigterm_unwinds_a_fly_like_ctrl_c): the interrupt cannot unwind through C. sim.cli's
    unraisable hook delivers it again once Python runs its own code, also in a process started
    with SIGINT ignored (a background job; the next fresh clone's run: it carried on silently)."""
    import signal

    script = tmp_path / "callback.py"
    script.write_text(INTERRUPT_IN_A_C_CALLBACK)
    done = subprocess.run(
        [sys.executable, str(script)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        preexec_fn=(lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if sigint == "ignored" else None,
    )
    assert done.stdout.strip() == "interrupted" and "Traceback" not in done.stderr, done.stderr


def test_tellsim_fly_under_a_profiler_writes_the_profile(tmp_path):
    """The quick exit after a fly (sim.cli.run's os._exit) skipped the profiler's exit too:
    `python -m cProfile -o FILE -m sim.cli fly` wrote no FILE. Under a profiler or tracer the
    command ends the normal way."""
    profile = tmp_path / "fly.prof"
    done = subprocess.run(
        [sys.executable, "-m", "cProfile", "-o", str(profile), "-m", "sim.cli", "fly", "--mode", "truth",
         "--no-plots", "--out", str(tmp_path / "run")],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert profile.is_file() and profile.stat().st_size > 1000
