"""Flight code through the C ABI (airbrake/c/tellsim_flight.h): the example flies, every sample is
fed once and in order, the command acts one period later, and broken code is a failed flight with
a one-line reason while tellsim carries on."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from sim.results import read_columns_csv
from tests.conftest import REPO

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="needs a C compiler")
EXAMPLES = REPO / "airbrake/c/examples"

# Counts what it is fed and says it through the telemetry: height = barometer samples, vertical
# speed = accelerometer samples, predicted apogee = samples out of time order (must stay 0).
COUNTER = r"""
#include <math.h>
#include "tellsim_flight.h"
static double n_baro, n_accel, disorder, last_t = -1e9;
int ts_abi_version(void) { return TS_ABI_VERSION; }
int ts_init(const ts_site *site, const char *config) { (void)site; (void)config; return 0; }
void ts_feed(double t, int kind, int id, const double *v, int n) {
    (void)v; (void)n;
    if (t < last_t) disorder += 1;
    last_t = t;
    if (kind == TS_BAROMETER && id == 0) n_baro += 1;
    if (kind == TS_ACCELEROMETER) n_accel += 1;
}
void ts_step(double t) { (void)t; }
double ts_airbrake_command(void) { return last_t > 5.0 && last_t < 8.0 ? 0.5 : 0.0; }
void ts_telemetry(ts_telemetry_state *out) {
    out->height_agl_m = n_baro; out->vertical_speed_mps = n_accel; out->predicted_apogee_agl_m = disorder;
    out->phase = TS_COAST;
}
"""


def tellsim(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "sim.cli", *map(str, args)], capture_output=True, text=True, cwd=REPO, timeout=timeout
    )


def test_the_example_flies_and_its_command_acts_one_period_later(tmp_path):
    result = tellsim("fly", "--flight-code", EXAMPLES / "bang_bang.c", "--out", tmp_path / "f")
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "f/summary.json").read_text())
    assert summary["flight_code"].endswith(".so") and summary["points"] > 0
    assert summary["apogee_official_agl_m"] < summary["apogee_unbraked_official_agl_m"] - 100  # it brakes
    control = read_columns_csv(tmp_path / "f/control.csv")
    truth = read_columns_csv(tmp_path / "f/truth.csv")
    assert set(control["phase"]) == {0.0, 1.0, 2.0, 3.0}  # the library's pad, boost, coast, descent
    # the command decided at t acts from t + 10 ms (one 100 Hz period) in JSBSim's airbrake command
    for t, command in list(zip(control["time_s"], control["command"]))[::50]:
        later = np.searchsorted(truth["time_s"], t + 0.010 + 1e-6)
        if later + 5 < len(truth["time_s"]):
            assert truth["airbrake_cmd"][later + 5] == pytest.approx(command)
    for name in ("flight.png", "flight_code.png", "ground_track.png"):
        assert (tmp_path / "f" / name).read_bytes()[:4] == b"\x89PNG"


def test_every_sample_is_fed_once_and_in_time_order(tmp_path):
    source = tmp_path / "counter.c"
    source.write_text(COUNTER)
    result = tellsim("fly", "--flight-code", source, "--no-plots", "--no-compare", "--out", tmp_path / "f")
    assert result.returncode == 0, result.stderr
    control = read_columns_csv(tmp_path / "f/control.csv")
    baro = read_columns_csv(tmp_path / "f/sensors/baro1.csv")
    accel = read_columns_csv(tmp_path / "f/sensors/accel.csv")
    assert control["predicted_apogee_m"][-1] == 0.0  # never out of order
    assert control["height_agl_m"][-1] == len(baro["time_s"])  # every barometer sample, once
    assert control["vertical_speed_mps"][-1] == len(accel["time_s"])
    # the counts grow as the samples' times pass: at each decision, those up to its time
    for i in range(0, len(control["time_s"]), 97):
        assert control["height_agl_m"][i] == np.count_nonzero(baro["time_s"] <= control["time_s"][i] + 1e-9)


@pytest.mark.parametrize(
    "mode, problem",
    [
        ("crash", "the flight code crashed (signal SIGSEGV)"),
        ("nan", "ts_airbrake_command returned nan"),
        ("hang", "did not finish within 8 s"),
        ("refuse", "ts_init refused"),
    ],
)
def test_broken_flight_code_is_a_failed_flight_with_a_reason(tmp_path, mode, problem):
    result = tellsim(
        "fly",
        "--flight-code",
        EXAMPLES / "broken.c",
        "--flight-code-config",
        mode,
        "--flight-code-timeout",
        "8",
        "--no-plots",
        "--out",
        tmp_path / "f",
    )
    assert result.returncode == 2, result.stdout
    assert problem in result.stderr and result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert "broken.c" in result.stderr
    assert not (tmp_path / "f").exists()


def test_a_library_of_another_abi_or_none_is_refused(tmp_path):
    wrong = tmp_path / "wrong.c"
    wrong.write_text(COUNTER.replace("return TS_ABI_VERSION;", "return 99;"))
    result = tellsim("fly", "--flight-code", wrong, "--no-plots", "--out", tmp_path / "f")
    assert result.returncode == 2 and "ABI version 99" in result.stderr
    empty = tmp_path / "empty.c"
    empty.write_text("int nothing;\n")
    result = tellsim("fly", "--flight-code", empty, "--no-plots", "--out", tmp_path / "f")
    assert result.returncode == 2 and "missing ts_abi_version" in result.stderr
    bad = tmp_path / "bad.c"
    bad.write_text("int x = ;\n")
    result = tellsim("fly", "--flight-code", bad, "--no-plots", "--out", tmp_path / "f")
    assert result.returncode == 2 and "does not compile" in result.stderr
    result = tellsim("fly", "--mode", "truth", "--flight-code", EXAMPLES / "bang_bang.c", "--out", tmp_path / "f")
    assert result.returncode == 2
    result = tellsim(
        "fly", "--flight-code", EXAMPLES / "bang_bang.c", "--flight-code-define", "X;rm -rf", "--out", tmp_path / "f"
    )
    assert result.returncode == 2 and "expected NAME or NAME=VALUE" in result.stderr


def test_the_parent_carries_on_after_a_crash(tell):
    """The crash is the child's: the same process then flies the example."""
    from sim.errors import TellsimError
    from sim.flight_code import flight_code_from, fly_flight_code
    from sim.scenario import truth_scenario
    from sim.sensors.suite import DEFAULT_SUITE, load_suite

    suite = load_suite(DEFAULT_SUITE, truth_rate_hz=1000.0)
    site = {
        "latitude_deg": 32.94,
        "longitude_deg": -106.91,
        "elevation_m": 1401.0,
        "target_apogee_agl_m": 3048.0,
        "controller_rate_hz": 100.0,
    }
    scenario = truth_scenario(tell)
    with pytest.raises(TellsimError, match="crashed"):
        fly_flight_code(REPO, "tell", scenario, suite, 1, flight_code_from(EXAMPLES / "broken.c", "crash"), site, 0.01)
    result = fly_flight_code(REPO, "tell", scenario, suite, 1, flight_code_from(EXAMPLES / "bang_bang.c"), site, 0.01)
    assert result.record.events["apogee_time_s"] > 20.0


def test_a_campaign_flies_flight_code_and_goes_on_past_a_crashing_one(tmp_path):
    good = tellsim(
        "score",
        "--runs",
        "2",
        "--workers",
        "2",
        "--flight-code",
        EXAMPLES / "bang_bang.c",
        "--no-plots",
        "--out",
        tmp_path / "good",
    )
    assert good.returncode == 0, good.stderr
    rows = (tmp_path / "good/flights.csv").read_text().splitlines()
    assert len(rows) == 3 and all(",ok," in row for row in rows[1:])
    bad = tellsim(
        "score",
        "--runs",
        "3",
        "--workers",
        "2",
        "--flight-code",
        EXAMPLES / "broken.c",
        "--flight-code-config",
        "crash",
        "--no-plots",
        "--out",
        tmp_path / "bad",
    )
    rows = (tmp_path / "bad/flights.csv").read_text().splitlines()
    assert len(rows) == 4  # every flight recorded
    assert all("broken.c: the flight code crashed (signal SIGSEGV)" in row for row in rows[1:])
    assert bad.returncode == 2 and "every one of its 3 flights failed" in bad.stderr


def test_flight_code_sees_the_samples_tellsims_computer_sees(tmp_path):
    """Common random numbers: with the same seed the library is fed, sample for sample and bit for bit,
    what tellsim's own flight computer reads, until their brake commands make the flights differ."""
    builtin = tellsim("fly", "--no-plots", "--no-compare", "--out", tmp_path / "builtin")
    code = tellsim(
        "fly", "--flight-code", EXAMPLES / "bang_bang.c", "--no-plots", "--no-compare", "--out", tmp_path / "code"
    )
    assert builtin.returncode == 0 and code.returncode == 0, code.stderr
    for sensor in ("accel", "gyro", "baro1", "baro2", "baro3", "gps"):
        a = read_columns_csv(tmp_path / f"builtin/sensors/{sensor}.csv")
        b = read_columns_csv(tmp_path / f"code/sensors/{sensor}.csv")
        assert list(a) == list(b)
        before = a["time_s"] < 3.5, b["time_s"] < 3.5  # burnout at 3.58 s: no brake yet
        assert before[0].sum() == before[1].sum() > 0
        for column in a:
            assert np.array_equal(a[column][before[0]], b[column][before[1]]), (sensor, column)


def test_tune_finds_a_better_target_for_a_badly_set_flight_code(tmp_path):
    """The example aimed 450 m low (target=2600): tuning its config's `target` over 2600..3600 must
    move it up and win points on the training and on the held-out flights; tuned.toml flies it."""
    out = tmp_path / "tune"
    result = tellsim(
        "tune",
        "--flight-code",
        EXAMPLES / "bang_bang.c",
        "--flight-code-config",
        "target=2600 hold=0.5",
        "--tune-param",
        "target=2600:3600:2600",
        "--train",
        "2",
        "--holdout",
        "2",
        "--max-evaluations",
        "3",  # 2600, 2850, 3100: the best flown counts (test_tune_returns_the_best_point_it_flew_...)
        "--workers",
        "2",
        "--out",
        out,
    )
    assert result.returncode == 0, result.stderr
    report = (out / "tune_report.md").read_text()
    train = [float(v) for v in report.split("| training |")[1].split("\n")[0].strip(" |").split("|")]
    held = [float(v) for v in report.split("| held out |")[1].split("\n")[0].strip(" |").split("|")]
    assert train[1] > train[0] + 50.0 and held[1] > held[0] + 50.0
    tuned = (out / "tuned.toml").read_text()
    config = tuned.split('flight_code_config = "')[1].split('"')[0]
    words = dict(w.split("=") for w in config.split())
    assert set(words) == {"target", "hold"} and words["hold"] == "0.5" and float(words["target"]) > 3000.0
    fly = tellsim("fly", "--config", out / "tuned.toml", "--no-plots", "--out", tmp_path / "f")
    assert fly.returncode == 0, fly.stderr
    assert json.loads((tmp_path / "f/summary.json").read_text())["flight_code_config"] == config


def test_config_with_sets_each_key_once():
    from sim.tuning import config_with

    assert config_with("target=2600, alpha=0.02 verbose", {"target": 3100.0}) == "alpha=0.02 verbose target=3100"
    assert config_with("", {"a": 1.5, "b": 2e-4}) == "a=1.5 b=0.0002"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--tune-param", "target=1:2"], "--tune-param tunes a flight code's config: give --flight-code"),
        (["--flight-code", EXAMPLES / "bang_bang.c"], "name what to tune with --tune-param"),
        (["--flight-code", EXAMPLES / "bang_bang.c", "--tune-param", "target"], "expected NAME=LOW:HIGH[:START]"),
        (["--flight-code", EXAMPLES / "bang_bang.c", "--tune-param", "target=3:2"], "LOW must be below HIGH"),
        (["--flight-code", EXAMPLES / "bang_bang.c", "--tune-param", "target=1:5:9"], "START 9 is outside 1:5"),
        (
            ["--flight-code", EXAMPLES / "bang_bang.c", "--tune-param", "a=1:2", "--tune-param", "a=0:1"],
            "names a more than once",
        ),
    ],
)
def test_bad_tune_params_are_one_line_errors(args, message, tmp_path):
    result = tellsim("tune", *args, "--out", tmp_path / "t", timeout=60)
    assert result.returncode == 2 and message in result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert not (tmp_path / "t").exists()


def test_the_examples_config_reads_whole_words_only(tmp_path):
    """`alpha=2` is refused by the example's ts_init (a gain must be below 1); `xalpha=2` is
    another key and leaves the default."""
    import ctypes

    from sim.flight_code import _Site, build_library

    lib = ctypes.CDLL(str(build_library(EXAMPLES / "bang_bang.c", ())))
    lib.ts_init.argtypes = [ctypes.POINTER(_Site), ctypes.c_char_p]
    site = _Site(32.99, -106.97, 1401.0, 3048.0, 1000.0, 100.0)
    assert lib.ts_init(ctypes.byref(site), b"alpha=2") != 0
    assert lib.ts_init(ctypes.byref(site), b"xalpha=2, target=3100") == 0
    assert lib.ts_init(ctypes.byref(site), b"target=3100,alpha=0.5") == 0


def test_tune_returns_the_best_point_it_flew_when_the_evaluations_run_out():
    """Nelder-Mead stopped by maxfev returns its simplex's best vertex, which leaves out a better
    point its last evaluation flew: `tune --max-evaluations 3` on the bang-bang example flew
    target 3100 (324.7 points) and reported 2850 (270.5). sim.tuning._search keeps the best point
    flown; the score here is a closed form, peaked at 3350."""
    from sim.tuning import _search

    flown = []

    def score(params, tag, flights):
        flown.append((tag, params["target"]))
        return -abs(params["target"] - 3350.0) / 10.0

    for evaluations in (3, 4, 5):
        flown.clear()
        result = _search(
            score, lambda x: {"target": float(x[0])}, np.array([2600.0]), np.array([[2600.0], [2850.0]]),
            None, None, evaluations, 1e-3, 6, None,
        )  # fmt: skip
        trials = {target: -abs(target - 3350.0) / 10.0 for tag, target in flown if tag == "trial"}
        best = max(trials, key=trials.__getitem__)
        assert result.parameters == {"target": best} and result.train_tuned == trials[best], (evaluations, trials)
