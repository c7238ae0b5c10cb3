"""The committed JSBSim files: in sync with rocket.toml, loadable by stock JSBSim, and generic."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from sim.jsbsim_build import build_files, stale_files
from sim.model_files import model_files
from sim.rocket import load_rocket
from sim.scenario import truth_scenario
from sim.truth import fly_truth
from tests.conftest import REPO


def test_committed_files_are_in_sync_with_the_description(tell):
    assert stale_files(tell, REPO / "aircraft" / "tell") == []


def test_sync_check_notices_an_edit(tell, tmp_path):
    aircraft = tmp_path / "aircraft" / "tell"
    for rel, text in build_files(tell).items():
        (aircraft / rel).parent.mkdir(parents=True, exist_ok=True)
        (aircraft / rel).write_text(text)
    assert stale_files(tell, aircraft) == []
    engine = aircraft / "engine" / "tell_motor.xml"
    engine.write_text(engine.read_text().replace("<isp>", "<isp> 1"))
    assert stale_files(tell, aircraft) == ["engine/tell_motor.xml"]


STOCK_SCRIPT = textwrap.dedent("""
    import os, sys
    os.environ["JSBSIM_DEBUG"] = "0"
    import jsbsim
    fdm = jsbsim.FGFDMExec(sys.argv[1])
    fdm.set_dt(0.001)
    assert fdm.load_model("tell"), "load_model failed"
    assert fdm.load_ic("launch", True), "load_ic failed"
    assert fdm.run_ic()
    m0 = fdm["inertia/mass-slugs"] * 14.5939029
    fdm["fcs/throttle-cmd-norm"] = 1.0
    peak = 0.0
    while fdm["simulation/sim-time-sec"] < 6.0:
        fdm.run()
        peak = max(peak, fdm["propulsion/engine/thrust-lbs"] * 4.4482216)
    print(m0, fdm["inertia/mass-slugs"] * 14.5939029, peak, fdm["position/h-agl-ft"] * 0.3048,
          fdm["propulsion/engine/total-impulse"] * 4.4482216, fdm["attitude/theta-deg"])
""")


def test_stock_jsbsim_loads_and_flies_the_files(tell):
    """Plain jsbsim in a fresh interpreter, no tellsim code: the model ignites, burns and climbs."""
    env = dict(os.environ, PYTHONPATH="")
    out = subprocess.run(
        [sys.executable, "-c", STOCK_SCRIPT, str(REPO)], capture_output=True, text=True, timeout=120, env=env, cwd="/"
    )
    assert out.returncode == 0, out.stderr
    m0, m1, peak, height, impulse, theta = map(float, out.stdout.split()[-6:])
    assert m0 == pytest.approx(tell.liftoff_mass_kg, abs=1e-3)
    assert m1 == pytest.approx(tell.burnout_mass_kg, abs=1e-2)
    assert peak == pytest.approx(tell.motor.curve.thrust_n.max(), rel=0.02)
    assert impulse == pytest.approx(tell.motor.curve.total_impulse_ns, rel=0.005)
    assert height > 400.0
    assert 60.0 < theta < 90.0


ENG = """; a made-up 54 mm K motor for the test
K550 54 410 0 0.9 1.5 Test
0.02 600
0.5 620
1.5 560
2.5 450
2.9 100
3.0 0
"""


def test_another_teams_rocket_is_just_another_description(tmp_path):
    """Nothing about Tell is in Python: a different TOML (elsewhere, RASP motor) builds and flies."""
    tell_toml = (REPO / "aircraft/tell/rocket.toml").read_text()
    tell_toml = re.sub(
        r'file = "data/calisto_power_off_cd.csv", scale = [0-9.]+', 'file = "drag.csv", scale = 1.0', tell_toml
    )
    toml = (
        tell_toml.replace('name = "tell"', 'name = "kestrel"')
        .replace('thrust_curve = "data/AeroTech_M2400T.csv"', 'thrust_curve = "K550.eng"')
        .replace("total_mass_kg = 6.451", "total_mass_kg = 1.5")
        .replace("propellant_mass_kg = 3.69", "propellant_mass_kg = 0.9")
        .replace("diameter_m = 0.098", "diameter_m = 0.054")
        .replace("mass_kg = 18.05", "mass_kg = 6.0")
    )
    (tmp_path / "K550.eng").write_text(ENG)
    (tmp_path / "drag.csv").write_text("0.0,0.45\n0.5,0.44\n0.9,0.52\n1.2,0.65\n")
    (tmp_path / "kestrel.toml").write_text(toml)
    rocket = load_rocket(tmp_path / "kestrel.toml")
    with model_files(rocket) as files:
        assert files.built_temporarily
        record = fly_truth(files.jsbsim_root, files.model_name, truth_scenario(rocket))
    c = record.columns
    expected_impulse = np.trapezoid([0, 600, 620, 560, 450, 100, 0], [0, 0.02, 0.5, 1.5, 2.5, 2.9, 3.0])
    assert np.trapezoid(c["thrust_n"], c["time_s"]) == pytest.approx(expected_impulse, rel=0.005)
    assert c["mass_kg"][0] == pytest.approx(7.5, abs=1e-3)
    assert 300.0 < c["altitude_agl_m"].max() < 3000.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["K550.eng", "drag.csv", "kestrel.toml"]
