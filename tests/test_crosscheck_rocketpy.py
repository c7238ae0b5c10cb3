"""Slow, optional: tellsim against RocketPy (an independent 6-DOF) on the same rocket files.

Needs `pip install -e .[crosscheck]`; skipped without RocketPy. Same inputs on both sides: the
day and wind profile, the mass properties, the Cd curves, the Barrowman components (RocketPy
computes its own CP and damping from them), the gravity model (RocketPy's latitude- and
height-dependent one), and for brake flights an ideal actuator opening at tellsim's burnout.
"""

from __future__ import annotations

import sys

import pytest

from tests.conftest import REPO

pytest.importorskip("rocketpy")
sys.path.insert(0, str(REPO / "scripts"))

TOLERANCE_PERCENT = 0.5


@pytest.mark.slow
@pytest.mark.parametrize(
    "case",
    [
        "tell_calm",
        "tell_wind_from_n",
        "tell_wind_from_e",
        "tell_wind_from_s",
        "tell_full_brakes",
        "camoes_2023_flown",
        "juno3_2023",
        "ndrt_2020",
    ],
)
def test_tellsim_and_rocketpy_agree_on_apogee(case):
    from crosscheck_rocketpy import cases, fly_tellsim, ideal_actuator

    from sim.rocket import load_rocket
    from sim.rocketpy_twin import rocketpy_flight

    path, atmosphere, wind, policy = cases()[case]
    rocket = load_rocket(path)
    if policy is not None:
        rocket = ideal_actuator(rocket)
    ours = fly_tellsim(rocket, atmosphere, wind, policy)
    theirs = rocketpy_flight(rocket, atmosphere, wind, policy, burnout_time_s=ours["burnout_time_s"])
    assert ours["apogee_agl_m"] == pytest.approx(theirs["apogee_agl_m"], rel=TOLERANCE_PERCENT / 100)
    assert ours["apogee_time_s"] == pytest.approx(theirs["apogee_time_s"], abs=0.1)
    assert ours["rail_exit_speed_mps"] == pytest.approx(theirs["rail_exit_speed_mps"], rel=0.01)
    drift = (
        (ours["apogee_east_m"] - theirs["apogee_east_m"]) ** 2
        + (ours["apogee_north_m"] - theirs["apogee_north_m"]) ** 2
    ) ** 0.5
    assert drift < 0.03 * theirs["apogee_agl_m"]
