"""Rocket description: validation, Barrowman numbers against hand calculation, motor curves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim import barrowman
from sim.errors import TellsimError
from sim.motor import jsbsim_thrust_table, load_thrust_curve
from sim.rocket import load_rocket
from tests.conftest import REPO

TELL_TOML = REPO / "aircraft/tell/rocket.toml"


def edited(tmp_path, old, new):
    text = TELL_TOML.read_text()
    assert old in text, old
    path = tmp_path / "rocket.toml"
    path.write_text(text.replace(old, new).replace('"data/', f'"{REPO}/aircraft/tell/data/'))
    return path


@pytest.mark.parametrize(
    "old, new, match",
    [
        ("mass_kg = 18.05", "mass_kg = -1", "airframe.mass_kg must be positive"),
        ("propellant_mass_kg = 3.69", "propellant_mass_kg = 7.0", "must not exceed total_mass_kg"),
        ("count = 4", "count = 4.5", "whole number"),
        ('shape = "ogive"', 'shape = "banana"', "must be one of"),
        ("cg_m = 1.17", "cg_m = 2.4", "statically unstable"),
        ("rate_limit_per_s = 2.0", "rate_limit_per_s = nan", "finite"),
        (
            "[0.000, 0.000, 0.000, 0.000, 0.000, 0.000, 0.000, 0.000],",
            "[0.100, 0.000, 0.000, 0.000, 0.000, 0.000, 0.000, 0.000],",
            "must be all zero",
        ),
        ("target_apogee_agl_m = 3048.0", 'target_apogee_agl_m = "high"', "must be a number"),
        ("[launch]", "[launch]\nwind = 3", "launch.wind: unknown key"),
    ],
)
def test_bad_descriptions_name_the_key(tmp_path, old, new, match):
    with pytest.raises(TellsimError, match=match):
        load_rocket(edited(tmp_path, old, new))


def test_missing_section_is_named(tmp_path):
    text = TELL_TOML.read_text()
    path = tmp_path / "r.toml"
    path.write_text(text.split("[airbrakes]")[0].replace('"data/', f'"{REPO}/aircraft/tell/data/'))
    with pytest.raises(TellsimError, match=r"\[launch\] is missing|launch is missing"):
        load_rocket(path)


def test_barrowman_fins_by_hand():
    # 4 fins, a=0.3, b=0.1, s=0.15, m=0.2, d=0.15 (r=0.075): l_f = hypot(0.15, 0.2+0.05-0.15)
    lf = math.hypot(0.15, 0.1)
    cna = 16 * 1.0 / (1 + math.sqrt(1 + (2 * lf / 0.4) ** 2)) * (1 + 0.075 / 0.225)
    xf = 2.0 + 0.2 * 0.5 / (3 * 0.4) + (0.4 - 0.03 / 0.4) / 6
    fin = barrowman.fin_component(4, 0.3, 0.1, 0.15, 0.2, 2.0, 0.15)
    assert fin.cna_per_rad == pytest.approx(cna, rel=1e-12)
    assert fin.cp_m == pytest.approx(xf, rel=1e-12)
    nose = barrowman.nose_component("cone", 0.6)
    cna_total, cp_total = barrowman.combine([nose, fin])
    assert cp_total == pytest.approx((2 * 0.4 + cna * xf) / (2 + cna))
    assert barrowman.pitch_damping_cmq([nose, fin], 1.4, 0.15) == pytest.approx(
        -2 * (2 * ((0.4 - 1.4) / 0.15) ** 2 + cna * ((xf - 1.4) / 0.15) ** 2)
    )


def test_tell_static_margin_is_that_of_a_competition_rocket(tell):
    assert 1.5 <= tell.static_margin_cal(tell.motor.propellant_mass_kg) <= 3.5
    assert tell.static_margin_cal(0.0) > tell.static_margin_cal(tell.motor.propellant_mass_kg)
    assert tell.liftoff_mass_kg == pytest.approx(24.5, abs=0.05)


def test_rasp_eng_reading(tmp_path):
    path = tmp_path / "m.eng"
    path.write_text("; comment\nM1 98 600 0 3.0 5.0 Maker\n 0.1 1000 \n1.0 1200\n2.0 0\n")
    curve = load_thrust_curve(path)
    assert curve.time_s.tolist() == [0.0, 0.1, 1.0, 2.0]
    assert curve.total_impulse_ns == pytest.approx(0.5 * 0.1 * 1000 + 0.9 * 1100 + 1.0 * 600)


def test_bad_motor_files(tmp_path):
    bad = tmp_path / "bad.eng"
    bad.write_text("M1 98 600 0 3.0 5.0 Maker\n1.0 100\n0.5 100\n2.0 0\n")
    with pytest.raises(TellsimError, match="strictly increasing"):
        load_thrust_curve(bad)
    bad.write_text("M1 98 600 0 3.0 5.0 Maker\n1.0 100\n2.0 50\n")
    with pytest.raises(TellsimError, match="end at zero"):
        load_thrust_curve(bad)
    with pytest.raises(TellsimError, match="not found"):
        load_thrust_curve(tmp_path / "none.eng")


def test_thrust_table_burns_exactly_the_propellant(tell):
    curve = tell.motor.curve
    table = jsbsim_thrust_table(curve, 3.69, 0.07)
    assert table.isp_s * 3.69 * 9.80665 == pytest.approx(curve.total_impulse_ns, rel=1e-12)
    assert table.propellant_burned_kg[-1] == 3.69
    assert np.all(np.diff(table.propellant_burned_kg) > 0)
    assert table.thrust_n[0] > 0  # JSBSim never ignites a table that starts at zero
    # outside the build-up, the table is the curve itself
    t_check = np.array([0.5, 1.5, 2.5, 3.1])
    burned = 3.69 * curve.impulse_at(t_check) / curve.total_impulse_ns
    assert np.interp(burned, table.propellant_burned_kg, table.thrust_n) == pytest.approx(
        np.interp(t_check, curve.time_s, curve.thrust_n), rel=2e-3
    )


def test_barrowman_boat_tail_and_fins_on_a_smaller_body_by_hand():
    # boat tail 0.15 -> 0.10 m over 0.06 m at 2.0 m, reference 0.15 m:
    # CNa = 2 ((0.10/0.15)^2 - 1) = -10/9; X = 2.0 + 0.02 (1 + (1 - 1.5) / (1 - 2.25)) = 2.0 + 0.02 * 1.4
    tail = barrowman.transition_component(2.0, 0.06, 0.15, 0.10, 0.15)
    assert tail.cna_per_rad == pytest.approx(-10.0 / 9.0, rel=1e-12)
    assert tail.cp_m == pytest.approx(2.028, rel=1e-12)
    # a shoulder 0.10 -> 0.15 m: the same slope with the opposite sign
    assert barrowman.transition_component(0.5, 0.06, 0.10, 0.15, 0.15).cna_per_rad == pytest.approx(10.0 / 9.0)
    # fins on a 0.10 m body of a 0.15 m reference rocket: (s/d)^2 on the reference, r = 0.05 in the interference
    lf = math.hypot(0.15, 0.1)
    cna = 16 * (0.15 / 0.15) ** 2 / (1 + math.sqrt(1 + (2 * lf / 0.4) ** 2)) * (1 + 0.05 / 0.2)
    assert barrowman.fin_component(4, 0.3, 0.1, 0.15, 0.2, 2.0, 0.10, 0.15).cna_per_rad == pytest.approx(cna)


def test_a_boat_tail_in_the_rocket_file_moves_the_cp_forward(tmp_path):
    text = TELL_TOML.read_text().replace('"data/', f'"{REPO}/aircraft/tell/data/')
    text = text.replace(
        "[mass.airframe]",
        "[[geometry.transitions]]\nposition_m = 2.40\nlength_m = 0.05\naft_diameter_m = 0.12\n\n[mass.airframe]",
    )
    path = tmp_path / "r.toml"
    path.write_text(text)
    tailed, plain = load_rocket(path), load_rocket(TELL_TOML)
    nose, tail, fins = tailed.barrowman_components()
    assert tail.name == "boat tail" and tail.cna_per_rad == pytest.approx(2 * (0.64 - 1.0))
    moment = nose.cna_per_rad * nose.cp_m + tail.cna_per_rad * tail.cp_m + fins.cna_per_rad * fins.cp_m
    assert tailed.normal_force_slope_per_rad == pytest.approx(plain.normal_force_slope_per_rad - 0.72)
    assert tailed.cp_m == pytest.approx(moment / tailed.normal_force_slope_per_rad)
    assert tailed.cp_m < plain.cp_m
    bad = text.replace("length_m = 0.05\n", "length_m = 0.50\n", 1)
    path.write_text(bad)
    with pytest.raises(TellsimError, match="past the tail"):
        load_rocket(path)
