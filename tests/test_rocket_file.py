"""Writing a rocket file: optional keys, a rocket without airbrakes, and every problem in one message."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from sim.errors import TellsimError
from sim.rocket import load_rocket
from tests.conftest import REPO

TELL_TOML = REPO / "aircraft/tell/rocket.toml"
OPTIONAL_LINES = ("target_apogee_agl_m", "thickness_m", "grain_bore_m", "buildup_time_s", "roll_damping_clp")


def _tell_text() -> str:
    return TELL_TOML.read_text().replace('"data/', f'"{REPO}/aircraft/tell/data/')


def _drop_section(text: str, name: str) -> str:
    """Remove [name] and its sub-tables up to the next table that is not one of them."""
    out, skipping = [], False
    for line in text.splitlines(keepends=True):
        header = re.match(r"\[([A-Za-z_.]+)\]\s*(#.*)?$", line.strip())
        if header:
            skipping = header.group(1) == name or header.group(1).startswith(name + ".")
        if not skipping:
            out.append(line)
    return "".join(out)


def _plain_tell(tmp_path) -> object:
    """Tell without its airbrakes and without any optional key: the file a team writes first."""
    text = _drop_section(_tell_text(), "airbrakes")
    text = "".join(line for line in text.splitlines(keepends=True) if not line.strip().startswith(OPTIONAL_LINES))
    path = tmp_path / "plain.toml"
    path.write_text(text)
    return path


def tellsim(*args):
    return subprocess.run(
        [sys.executable, "-m", "sim.cli", *map(str, args)], capture_output=True, text=True, cwd=REPO, timeout=300
    )


def test_a_rocket_file_needs_no_airbrakes_and_no_optional_key(tmp_path):
    path = _plain_tell(tmp_path)
    for key in OPTIONAL_LINES:
        assert key not in path.read_text()
    plain, tell = load_rocket(path), load_rocket(TELL_TOML)
    assert not plain.has_airbrakes and tell.has_airbrakes
    assert plain.target_apogee_agl_m == 3048.0  # the 10k ft category by default
    assert plain.motor.grain_bore_m == pytest.approx(0.3 * plain.motor.diameter_m)
    assert plain.motor.buildup_time_s == pytest.approx(0.07)  # the curve's first knot
    assert plain.static_margin_cal(plain.motor.propellant_mass_kg) == pytest.approx(
        tell.static_margin_cal(tell.motor.propellant_mass_kg)
    )


def test_a_rocket_without_airbrakes_flies_truth_and_refuses_a_closed_loop(tmp_path):
    path = _plain_tell(tmp_path)
    plain = tellsim("fly", "--rocket", path, "--mode", "truth", "--no-plots", "--out", tmp_path / "plain")
    assert plain.returncode == 0, plain.stderr
    assert tellsim("fly", "--mode", "truth", "--no-plots", "--out", tmp_path / "tell").returncode == 0
    a = json.loads((tmp_path / "plain/summary.json").read_text())
    b = json.loads((tmp_path / "tell/summary.json").read_text())
    # the defaults stand for Tell's own values (grain bore 29.4 mm for 30 mm moves only the grain's inertia)
    assert a["apogee_agl_m"] == pytest.approx(b["apogee_agl_m"], abs=0.05)
    closed = tellsim("fly", "--rocket", path, "--no-plots", "--out", tmp_path / "closed")
    assert closed.returncode == 2
    assert closed.stderr.count("\n") == 1 and "no [airbrakes]" in closed.stderr and "Traceback" not in closed.stderr
    assert not (tmp_path / "closed").exists()
    brakes = tellsim(
        "fly", "--rocket", path, "--mode", "truth", "--brakes", "0.5", "--no-plots", "--out", tmp_path / "b"
    )
    assert brakes.returncode == 2 and "no [airbrakes]" in brakes.stderr


FIVE_MISTAKES = (
    ("length_m = 2.45", "lenght_m = 2.45"),
    ("count = 4", 'count = "four"'),
    ("mass_kg = 18.05", "mass_kg = -18.05"),
    ("total_mass_kg = 6.451\n", ""),
    ("rail_azimuth_deg = 0.0", "rail_azimuth_deg = 0.0\nrail_lenght = 3"),
)


def test_five_mistakes_are_reported_together_in_one_line(tmp_path):
    text = _tell_text()
    for old, new in FIVE_MISTAKES:
        assert old in text
        text = text.replace(old, new, 1)
    path = tmp_path / "five.toml"
    path.write_text(text)
    with pytest.raises(TellsimError) as caught:
        load_rocket(path)
    message = str(caught.value)
    assert "5 problems" in message and "\n" not in message
    assert "geometry.length_m is missing (found unknown key 'lenght_m'" in message
    assert "geometry.fins.count must be a whole number" in message
    assert "mass.airframe.mass_kg must be positive" in message
    assert "motor.total_mass_kg is missing" in message
    assert "launch.rail_lenght: unknown key (did you mean 'rail_length_m'?)" in message
    assert message.count("lenght_m") == 1  # the misspelling is named once, beside its key
    result = tellsim("rocket", "check", path)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "5 problems" in result.stderr


def test_a_known_key_is_suggested_even_when_required_keys_are_missing(tmp_path):
    text = _tell_text().replace("sweep_m = 0.16", "sweep_angel_deg = 30").replace("span_m = 0.13\n", "")
    path = tmp_path / "r.toml"
    path.write_text(text)
    with pytest.raises(TellsimError) as caught:
        load_rocket(path)
    message = str(caught.value)
    assert "geometry.fins.span_m is missing" in message
    assert "sweep_angle_deg" in message


def test_a_drag_curve_of_the_wrong_form_names_the_forms_accepted(tmp_path):
    text = _tell_text()
    text = re.sub(r"cd_power_off = \{[^}]*\}", "cd_power_off = 0.4", text)
    path = tmp_path / "r.toml"
    path.write_text(text)
    with pytest.raises(TellsimError, match=r"cd_power_off.*file = .*mach = .*cd = "):
        load_rocket(path)


def test_rocket_check_prints_the_stability_a_hand_calculation_gives(tmp_path):
    result = tellsim("rocket", "check", TELL_TOML, "--out", tmp_path / "check")
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "check/rocket.json").read_text())
    # Tell's file: airframe 18.05 kg at 1.17 m; motor 6.451 kg loaded, 3.69 kg propellant, 0.597 m long, aft end 2.45 m
    motor_centre = 2.45 - 0.597 / 2
    cg_liftoff = (18.05 * 1.17 + 6.451 * motor_centre) / (18.05 + 6.451)
    cg_burnout = (18.05 * 1.17 + (6.451 - 3.69) * motor_centre) / (18.05 + 6.451 - 3.69)
    assert report["liftoff_mass_kg"] == pytest.approx(24.501)
    assert report["cg_liftoff_m"] == pytest.approx(cg_liftoff)
    assert report["cg_burnout_m"] == pytest.approx(cg_burnout)
    assert report["static_margin_liftoff_cal"] == pytest.approx((report["cp_m"] - cg_liftoff) / 0.15)
    assert report["motor_class"] == "M"  # 5120 < 7627 N s <= 10240
    assert "static margin" in result.stdout and "M class" in result.stdout
    assert (tmp_path / "check/drag.png").read_bytes()[:4] == b"\x89PNG"


def test_a_brake_schedule_is_replayed_as_the_command(tmp_path):
    schedule = tmp_path / "schedule.csv"
    schedule.write_text("time_s,deployment\n0,0\n4.0,0\n4.5,1\n10,1\n12,0.3\n")
    result = tellsim("fly", "--mode", "truth", "--brakes-schedule", schedule, "--no-plots", "--out", tmp_path / "s")
    assert result.returncode == 0, result.stderr
    from sim.results import read_columns_csv

    truth = read_columns_csv(tmp_path / "s/truth.csv")
    t = truth["time_s"]
    flying = t >= 0.0
    expected = np.interp(t[flying], [0, 4.0, 4.5, 10, 12], [0, 0, 1, 1, 0.3])
    # the command is the schedule, sampled each 1 ms step (held over the step it starts)
    assert np.max(np.abs(truth["airbrake_cmd"][flying] - expected)) < 2.1 / 0.5 * 0.001
    summary = json.loads((tmp_path / "s/summary.json").read_text())
    assert summary["brake_schedule"] == str(schedule)
    # the actuator still acts: the position lags the step at 4.0-4.5 s
    at_45 = np.argmin(np.abs(t - 4.5))
    assert truth["airbrake_pos"][at_45] < 0.9


@pytest.mark.parametrize(
    "rows, problem",
    [
        ("0,0\n4,1.5\n", "deployment must be within 0..1"),
        ("0,0\n5,1\n4,0\n", "time_s must not decrease"),
        ("time_s,deployment\n", "needs rows"),
    ],
)
def test_a_bad_brake_schedule_is_one_line(tmp_path, rows, problem):
    schedule = tmp_path / "schedule.csv"
    schedule.write_text(rows)
    result = tellsim("fly", "--mode", "truth", "--brakes-schedule", schedule, "--no-plots", "--out", tmp_path / "s")
    assert result.returncode == 2 and problem in result.stderr and result.stderr.count("\n") == 1
    assert not (tmp_path / "s").exists()
    closed = tellsim("fly", "--brakes-schedule", schedule, "--no-plots", "--out", tmp_path / "c")
    assert closed.returncode == 2 and "Traceback" not in closed.stderr


def test_rail_exit_is_when_the_aft_rail_button_leaves(tmp_path):
    """With the aft button 0.50 m above the tail the rocket leaves a 5.18 m rail after 4.68 m of
    travel: its exit speed is the speed the button-less flight (which leaves after one rail length of
    CG travel) has at 4.68 m along the rail; the same rail motion, read off the other flight."""
    text = _tell_text().replace("diameter_m = 0.15\n", "diameter_m = 0.15\nrail_button_aft_m = 1.95\n", 1)
    path = tmp_path / "buttons.toml"
    path.write_text(text)
    assert load_rocket(path).rail_guided_travel_m == pytest.approx(5.18 - 0.50)
    for name, rocket in (("buttons", path), ("plain", TELL_TOML)):
        result = tellsim("fly", "--rocket", rocket, "--mode", "truth", "--no-plots", "--out", tmp_path / name)
        assert result.returncode == 0, result.stderr
    from sim.results import read_columns_csv

    plain = read_columns_csv(tmp_path / "plain/truth.csv")
    buttons = json.loads((tmp_path / "buttons/summary.json").read_text())
    plain_summary = json.loads((tmp_path / "plain/summary.json").read_text())
    along = np.hypot(plain["north_m"], plain["up_m"] - plain["up_m"][0])  # rail points north
    speed = np.sqrt(plain["v_north_mps"] ** 2 + plain["v_east_mps"] ** 2 + plain["v_down_mps"] ** 2)
    on_rail = plain["time_s"] <= plain_summary["rail_exit_time_s"]
    expected = np.interp(4.68, along[on_rail], speed[on_rail])
    assert buttons["rail_exit_speed_mps"] == pytest.approx(expected, abs=0.05)
    assert buttons["rail_exit_speed_mps"] < plain_summary["rail_exit_speed_mps"] - 0.5
    path.write_text(
        text.replace("rail_button_aft_m = 1.95", "rail_button_aft_m = 0.2").replace(
            "rail_length_m = 5.18", "rail_length_m = 2.0"
        )
    )
    with pytest.raises(TellsimError, match="rail_button_aft_m is 2.25 m above the tail: the rocket would leave"):
        load_rocket(path)


def test_a_motor_case_counted_in_the_airframe_and_a_motor_cg_given(tmp_path):
    text = (
        _tell_text()
        .replace("total_mass_kg = 6.451", "total_mass_kg = 3.69\ncg_m = 2.20")
        .replace("mass_kg = 18.05", "mass_kg = 20.811")
    )
    path = tmp_path / "r.toml"
    path.write_text(text)
    rocket = load_rocket(path)
    assert rocket.motor.case_mass_kg == 0.0
    assert rocket.cg_m(0.0) == pytest.approx(1.17)  # the airframe alone
    assert rocket.cg_m(3.69) == pytest.approx((20.811 * 1.17 + 3.69 * 2.20) / 24.501)
    result = tellsim("fly", "--rocket", path, "--mode", "truth", "--no-plots", "--out", tmp_path / "f")
    assert result.returncode == 0, result.stderr
    path.write_text(text.replace("cg_m = 2.20", "cg_m = 1.20"))
    with pytest.raises(TellsimError, match=r"motor.cg_m \(1.2 m\) must lie within the motor"):
        load_rocket(path)


def test_an_airbrake_table_given_as_whole_rocket_cd(tmp_path):
    tell = load_rocket(TELL_TOML)
    brakes = tell.airbrakes
    clean = {m: 0.37 + 0.1 * m for m in brakes.mach}  # any clean curve: it cancels
    rows = ["deployment_level, mach, cd"] + [
        f"{d}, {m}, {clean[m] + brakes.delta_cd[i][j]!r}"
        for i, d in enumerate(brakes.deployment)
        for j, m in enumerate(brakes.mach)
    ]
    (tmp_path / "whole.csv").write_text("\n".join(rows) + "\n")
    text = _tell_text()
    text = re.sub(
        r"deployment = \[.*?\]\nmach = \[.*?\]\ndelta_cd = \[.*?\n\]\n",
        f'cd_total = {{ file = "{tmp_path}/whole.csv" }}\n',
        text,
        flags=re.S,
    )
    assert "cd_total" in text and "delta_cd" not in text
    path = tmp_path / "r.toml"
    path.write_text(text)
    whole = load_rocket(path).airbrakes
    assert whole.deployment == brakes.deployment and whole.mach == brakes.mach
    assert np.allclose(whole.delta_cd, brakes.delta_cd, atol=1e-12)
    (tmp_path / "whole.csv").write_text("\n".join(rows[:-1]) + "\n")
    with pytest.raises(TellsimError, match="not a full grid: no row for deployment 1, Mach 1.2"):
        load_rocket(path)
    path.write_text(text.replace("cd_total = {", "delta_cd = [[0.0]]\ncd_total = {"))
    with pytest.raises(TellsimError, match="delta_cd and cd_total both given"):
        load_rocket(path)


def test_a_static_test_curve_with_a_drifting_tail_loads_and_reshapes_to_the_stated_motor():
    """Regression: the Juno III static test ends at -47 N (-1.8 % of its 2606 N peak), which the
    1 % noise bound refused. Reshaped to 5.8 s and 8800 N s (t' = t B/B0, F' = F (I/I0)(B0/B))."""
    from sim.motor import load_thrust_curve, reshaped

    raw = load_thrust_curve(REPO / "aircraft/juno3_2023/data/mandioca_thrust_curve.csv")
    assert raw.clipped_points > 0 and raw.thrust_n.min() == 0.0
    motor = reshaped(raw, 5.8, 8800.0)
    assert motor.burn_time_s == pytest.approx(5.8) and motor.total_impulse_ns == pytest.approx(8800.0)
    assert motor.thrust_n.max() == pytest.approx(
        raw.thrust_n.max() * 8800.0 / raw.total_impulse_ns * raw.burn_time_s / 5.8
    )
    rocket = load_rocket(REPO / "aircraft/juno3_2023/rocket.toml")
    assert rocket.motor.curve.total_impulse_ns == pytest.approx(8800.0)
    assert max(rocket.cd_mach) <= 1.0  # the corrupt rows dropped
