"""Campaigns: reproducible flights, the same rows on every executor, resume, failures recorded."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sim.campaign import CampaignSpec, append_row, fly_flight, read_rows, run_campaign
from sim.cli_campaign import paired_difference
from sim.dispersions import DispersionConfig, draw_flight, load_dispersions
from tests.conftest import REPO

ROCKET = str(REPO / "aircraft/tell/rocket.toml")
SUITE = str(REPO / "sim/sensors/suites/tell2018.toml")


def spec(**changes):
    return CampaignSpec.default(**{"rocket_path": ROCKET, "suite_path": SUITE, "seed": 11, "mode": "truth", **changes})


def comparable(rows):
    return sorted(({k: v for k, v in r.items() if k != "wall_time_s"} for r in rows), key=lambda r: r["index"])


def test_a_flight_is_a_function_of_seed_and_index_alone():
    d = load_dispersions()
    a = draw_flight(d, 5, 17, ("baro1", "gps"))
    assert a == draw_flight(d, 5, 17, ("baro1", "gps"))
    assert a != draw_flight(d, 5, 18, ("baro1", "gps")) and a != draw_flight(d, 6, 17, ("baro1", "gps"))
    # the draws follow the configuration: 400 flights' impulse scales have the configured spread
    impulses = np.array([draw_flight(d, 1, i).impulse_scale for i in range(400)])
    assert impulses.std() == pytest.approx(d.impulse_std, rel=0.15) and abs(impulses.mean() - 1.0) < 0.005
    speeds = np.array([draw_flight(d, 1, i).wind_speed_mps for i in range(400)])
    assert speeds.min() >= 0.0 and speeds.max() <= d.wind_speed_max_mps


def test_same_rows_serially_with_a_pool_and_with_dask():
    s = spec()
    indices = [0, 1, 2, 3]
    serial = comparable(run_campaign(s, indices, workers=1))
    pool = comparable(run_campaign(s, indices, workers=2))
    dask = comparable(run_campaign(s, indices, workers=2, dask_local=True))
    assert all(r["status"] == "ok" for r in serial)
    assert serial == pool == dask
    # and a flight re-flown alone by its index is the same row
    assert comparable([fly_flight(s, 2)]) == [serial[2]]


def test_a_flight_that_raises_is_recorded_and_the_others_finish():
    # drag spread so wide that some flights draw a drag scale outside 0.5..2 and raise
    s = spec(dispersions=DispersionConfig(drag_std=0.6))
    rows = list(run_campaign(s, list(range(8)), workers=2))
    failed = [r for r in rows if r["status"] == "failed"]
    ok = [r for r in rows if r["status"] == "ok"]
    assert failed and ok and len(rows) == 8
    assert all("drag_scale must be within" in r["error"] for r in failed)
    assert all(np.isfinite(float(r["points"])) for r in ok)


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_killed_campaign_resumes_to_exactly_n_rows(tmp_path):
    out = tmp_path / "camp"
    command = [
        sys.executable,
        "-m",
        "sim.cli",
        "score",
        "--runs",
        "10",
        "--mode",
        "truth",
        "--seed",
        "3",
        "--no-plots",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(command, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    flights = out / "flights.csv"
    deadline = time.time() + 120
    while time.time() < deadline and len(read_rows(flights)) < 3:
        time.sleep(0.1)
    workers = _children(proc.pid)
    assert workers, "the campaign's pool workers"
    proc.kill()
    proc.wait()
    before = len(read_rows(flights))
    assert 3 <= before < 10
    # regression: the workers of a campaign killed with SIGKILL used to stay, blocked on their queue
    deadline = time.time() + 15
    while time.time() < deadline and any(_alive(pid) for pid in workers):
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in workers), "the killed campaign's workers are still running"
    refused = subprocess.run(command, cwd=REPO, capture_output=True, text=True)
    assert refused.returncode == 2 and "--resume" in refused.stderr
    resumed = subprocess.run(command + ["--resume"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    rows = read_rows(flights)
    assert sorted(int(r["index"]) for r in rows) == list(range(10))
    assert (out / "report.md").exists() and "median points" in (out / "report.md").read_text()


def test_rows_are_on_disk_as_soon_as_written(tmp_path):
    path = tmp_path / "flights.csv"
    append_row(path, {"index": 0, "status": "ok", "points": 300.5})
    append_row(path, {"index": 1, "status": "failed", "error": "boom, with a comma"})
    rows = read_rows(path)
    assert [r["index"] for r in rows] == ["0", "1"] and rows[1]["error"] == "boom, with a comma"
    assert float(rows[0]["points"]) == 300.5


def test_paired_difference_against_scipy_ttest():
    from scipy import stats

    rng = np.random.default_rng(0)
    a = rng.normal(300, 20, 50)
    b = a + rng.normal(2.0, 1.0, 50)
    diff, half, n = paired_difference(a, b)
    t = stats.ttest_rel(b, a)
    ci = t.confidence_interval(0.95)
    assert n == 50 and diff == pytest.approx(np.mean(b - a))
    assert diff - half == pytest.approx(ci.low) and diff + half == pytest.approx(ci.high)


def test_closed_campaign_reports_points_lost_to_estimation(tmp_path):
    out = tmp_path / "closed"
    result = subprocess.run(
        [sys.executable, "-m", "sim.cli", "score", "--runs", "2", "--seed", "4", "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    text = (out / "report.md").read_text()
    for figure in ("mean points", "median points", "p5 points", "points lost to estimation"):
        assert figure in text
    rows = read_rows(out / "flights.csv")
    assert all(r["status"] == "ok" and r["points_oracle"] != "" for r in rows)
    assert (out / "campaign.png").exists()


def test_compare_flies_every_configuration_on_the_same_flights(tmp_path):
    a, b = tmp_path / "ekf.toml", tmp_path / "steady.toml"
    a.write_text('[fly]\nestimator = "ekf"\n')
    b.write_text('[fly]\nestimator = "steady_state"\ncontroller = "pid"\n')
    out = tmp_path / "cmp"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "score",
            "--runs",
            "2",
            "--no-oracle",
            "--no-plots",
            "--seed",
            "5",
            "--compare",
            str(a),
            str(b),
            "--out",
            str(out),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    rows_a, rows_b = read_rows(out / "ekf" / "flights.csv"), read_rows(out / "steady" / "flights.csv")
    # common random numbers: the same dispersed conditions for both
    for ra, rb in zip(sorted(rows_a, key=lambda r: r["index"]), sorted(rows_b, key=lambda r: r["index"])):
        assert ra["wind_speed_mps"] == rb["wind_speed_mps"] and ra["sensor_seed"] == rb["sensor_seed"]
        assert ra["points"] != rb["points"]
    text = (out / "comparison.md").read_text()
    assert "| steady |" in text and "95 % CI" in text
    bad = tmp_path / "bad.toml"
    bad.write_text("[fly]\nwind_speed = 3.0\n")
    refused = subprocess.run(
        [sys.executable, "-m", "sim.cli", "score", "--runs", "1", "--compare", str(bad), "--out", str(tmp_path / "x")],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert refused.returncode == 2 and "unknown: wind_speed" in refused.stderr


@pytest.mark.slow
def test_tune_writes_a_configuration_that_flies(tmp_path):
    out = tmp_path / "tune"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "tune",
            "--train",
            "2",
            "--holdout",
            "1",
            "--max-evaluations",
            "3",
            "--seed",
            "3",
            "--out",
            str(out),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert result.returncode == 0, result.stderr
    report = (out / "tune_report.md").read_text()
    assert "| training |" in report and "| held out |" in report
    flown = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "fly",
            "--config",
            str(out / "tuned.toml"),
            "--no-compare",
            "--no-plots",
            "--out",
            str(tmp_path / "f"),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert flown.returncode == 0, flown.stderr


def test_rows_name_the_faults_that_happened_in_the_command_line_form(tmp_path):
    """A suite with a random accelerometer fault: each closed-loop row lists the faults its flight
    drew, as --fault text that parses back to the same fault, and the flights without one say so."""
    from sim.sensors.faults import fault_text, parse_fault
    from sim.sensors.sampling import realised_faults
    from sim.sensors.suite import load_suite

    text = (REPO / "sim/sensors/suites/tell2018.toml").read_text()
    marker = 'coloured = { model = "hedy_2025", scale = 0.5, phases = ["boost", "coast"] }\n\n[sensors.gyro]'
    assert marker in text
    faulty = tmp_path / "suite.toml"
    faulty.write_text(
        text.replace(
            marker,
            marker.replace(
                "\n\n[sensors.gyro]",
                '\nfaults = [{ kind = "bias_step", value = 0.5, chance = 0.5, start_window_s = [10.0, 12.0] }]'
                "\n\n[sensors.gyro]",
            ),
        )
    )
    s = spec(suite_path=str(faulty), mode="closed", with_oracle=False, seed=1)
    suite = load_suite(faulty)
    seen = set()
    for index in range(4):
        row = fly_flight(s, index)
        assert row["status"] == "ok", row["error"]
        seed = draw_flight(s.dispersions, s.seed, index, tuple(x.spec.id for x in suite.sensors)).sensor_seed
        drawn = realised_faults(suite, seed).get("accel", [])
        assert row["sensor_faults"] == ";".join(fault_text("accel", f) for f in drawn)
        for item in filter(None, row["sensor_faults"].split(";")):
            sensor, fault = parse_fault(item)
            assert sensor == "accel" and fault.kind == "bias_step" and fault.value == 0.5
            assert 10.0 <= fault.start_s <= 12.0
        seen.add(bool(drawn))
    assert seen == {True, False}


def test_a_flights_csv_with_other_columns_is_refused_and_kept(tmp_path):
    path = tmp_path / "flights.csv"
    path.write_text("index,status,points\n0,ok,300.0\n")
    with pytest.raises(Exception, match="columns"):
        append_row(path, {"index": 1, "status": "ok", "points": 310.0})
    assert path.read_text() == "index,status,points\n0,ok,300.0\n"


def test_points_by_fault_groups_flights_by_what_failed():
    from sim.cli_campaign import points_by_fault

    rows = [
        {"status": "ok", "points": "340.0", "apogee_error_m": "5.0", "sensor_faults": "", "failures": ""},
        {
            "status": "ok",
            "points": "330.0",
            "apogee_error_m": "-20.0",
            "sensor_faults": "accel:bias_step@1.500=1",
            "failures": "gps@4.000",
        },
        {
            "status": "ok",
            "points": "320.0",
            "apogee_error_m": "-40.0",
            "sensor_faults": "accel:bias_step@2.100=1",
            "failures": "",
        },
        {"status": "failed", "points": "", "apogee_error_m": "", "sensor_faults": "", "failures": "baro1@3.0"},
    ]
    table = {name: (n, p, e) for name, n, p, e in points_by_fault(rows)}
    assert list(table) == ["no fault", "accel:bias_step", "gps:dropout"]
    assert table["no fault"] == (1, 340.0, 5.0)
    assert table["accel:bias_step"] == (2, pytest.approx(np.mean([330.0, 320.0])), pytest.approx(-30.0))
    assert table["gps:dropout"] == (1, 330.0, -20.0)
    assert points_by_fault(rows[:1]) == []


def test_a_campaigns_figures_do_not_depend_on_the_order_its_flights_finished():
    """Workers finish flights in any order and flights.csv keeps that order; the summary's means
    are summed in flight order, so the same campaign reports the same digits every time (a mean
    of 0.1, 0.2, 0.3 summed the other way round differs in its last bit). It did not, before."""
    from sim.campaign import ROW_KEYS
    from sim.cli_campaign import summary_figures

    def row(index: int, points: float) -> dict:
        r = {key: "" for key in ROW_KEYS}
        r.update(
            index=str(index), status="ok", points=repr(points), points_oracle=repr(points),
            points_lost_to_estimation="0.0", apogee_error_m="1.0", scoring="official",
        )  # fmt: skip
        return r

    values = [0.1, 0.2, 0.3]  # (0.1 + 0.2) + 0.3 is 0.6000000000000001, (0.3 + 0.2) + 0.1 is 0.6
    rows = [row(i, v) for i, v in enumerate(values)]
    assert float(np.mean(values)) != float(np.mean(values[::-1]))  # the order shows in the last bit
    in_order, finished_backwards = summary_figures(rows), summary_figures(rows[::-1])
    assert in_order == finished_backwards
    assert in_order["mean_points"] == float(np.mean(values))
