"""tellsim import-ork: OpenRocket designs written here (the format is public: OpenRocket's
savers/*Saver.java), imported, and checked against hand calculations of mass, CG and Barrowman CP."""

from __future__ import annotations

import math
import subprocess
import sys
import zipfile

import pytest

from sim.errors import TellsimError
from sim.ork_import import read_design, shell_of_revolution
from sim.rocket import load_rocket
from tests.conftest import REPO

MOTOR = REPO / "aircraft/ndrt_2020/data/Cesaroni_4895L1395-P.eng"  # 2.475 kg propellant, 4.323 kg total
FINS_TRAPEZOID = """<trapezoidfinset><name>Fins</name><instancecount>4</instancecount><fincount>4</fincount>
  <position type="bottom">-0.02</position><thickness>0.005</thickness><crosssection>airfoil</crosssection>
  <cant>0.0</cant><material type="bulk" density="1850.0">Fiberglass</material>
  <rootchord>0.26</rootchord><tipchord>0.10</tipchord><sweeplength>0.16</sweeplength><height>0.13</height>
</trapezoidfinset>"""
FINS_FREEFORM = """<freeformfinset><name>Fins</name><fincount>4</fincount>
  <position type="bottom">-0.02</position><thickness>0.005</thickness><cant>0.0</cant>
  <material type="bulk" density="1850.0">Fiberglass</material>
  <finpoints><point x="0.0" y="0.0"/><point x="0.16" y="0.13"/><point x="0.26" y="0.13"/><point x="0.26" y="0.0"/></finpoints>
</freeformfinset>"""
NOSE = """<nosecone><name>Nose</name><material type="bulk" density="1250.0">PLA</material>
  <length>0.6</length><thickness>0.003</thickness><shape>ogive</shape><shapeparameter>1.0</shapeparameter>
  <aftradius>auto 0.075</aftradius><aftshoulderlength>0.0</aftshoulderlength>
  <overridemass>1.5</overridemass><overridesubcomponentsmass>false</overridesubcomponentsmass>
  <overridecg>0.40</overridecg></nosecone>"""


def ork_text(fins=FINS_TRAPEZOID, nose=NOSE, extra=""):
    return f"""<?xml version='1.0' encoding='utf-8'?>
<openrocket version="1.9" creator="tellsim test">
<rocket><name>Test Tell</name>
<motorconfiguration configid="c1" default="true"><stage number="0" active="true"/></motorconfiguration>
<subcomponents><stage><name>Sustainer</name><subcomponents>
{nose}
<bodytube><name>Body</name><material type="bulk" density="1850.0">Fiberglass</material>
  <length>1.85</length><thickness>0.003</thickness><radius>0.075</radius>
  <subcomponents>
  {fins}
  <innertube><name>Mount</name><position type="bottom">0.0</position>
    <material type="bulk" density="1850.0">Fiberglass</material><length>0.6</length>
    <outerradius>0.0505</outerradius><thickness>0.002</thickness><clusterconfiguration>single</clusterconfiguration>
    <motormount><ignitionevent>automatic</ignitionevent><overhang>0.0</overhang>
      <motor configid="c1"><type>reload</type><manufacturer>Cesaroni</manufacturer>
        <designation>L1395</designation><diameter>0.075</diameter><length>0.621</length></motor>
    </motormount></innertube>
  <masscomponent><name>Avionics</name><position type="top">0.2</position><packedlength>0.3</packedlength>
    <packedradius>0.07</packedradius><mass>3.0</mass></masscomponent>
  <parachute><name>Main</name><position type="top">0.5</position><packedlength>0.15</packedlength>
    <packedradius>0.06</packedradius><material type="surface" density="0.067">Ripstop nylon</material>
    <cd>auto</cd><diameter>1.0</diameter><linecount>8</linecount><linelength>1.0</linelength>
    <linematerial type="line" density="0.0013">Elastic cord</linematerial>
    <deployevent>altitude</deployevent><deployaltitude>300</deployaltitude></parachute>
  <parachute><name>Drogue</name><position type="top">0.7</position><packedlength>0.1</packedlength>
    <packedradius>0.05</packedradius><material type="surface" density="0.067">Ripstop nylon</material>
    <cd>1.5</cd><diameter>0.6</diameter><linecount>4</linecount><linelength>0.6</linelength>
    <linematerial type="line" density="0.0013">Elastic cord</linematerial>
    <deployevent>apogee</deployevent><deployaltitude>0</deployaltitude><deploydelay>0</deploydelay></parachute>
  <railbutton><name>Buttons</name><position type="top">0.9</position><instancecount>2</instancecount>
    <instanceseparation>0.8</instanceseparation></railbutton>
  {extra}
  </subcomponents></bodytube>
</subcomponents></stage></subcomponents></rocket>
<simulations><simulation><name>Sim</name><conditions><configid>c1</configid>
  <launchrodlength>5.18</launchrodlength><launchrodangle>6.0</launchrodangle><launchroddirection>0.0</launchroddirection>
  <launchaltitude>1401.0</launchaltitude><launchlatitude>32.94</launchlatitude><launchlongitude>-106.91</launchlongitude>
</conditions></simulation></simulations>
</openrocket>
"""


def write_ork(tmp_path, text, zipped=True):
    path = tmp_path / "design.ork"
    if zipped:
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("rocket.ork", text)
    else:
        path.write_text(text)
    return path


def import_ork(*args):
    return subprocess.run(
        [sys.executable, "-m", "sim.cli", "import-ork", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )


def hand_mass_and_cg():
    """Every part by hand, the nose from its override."""
    tube = 1850 * math.pi * (0.075**2 - 0.072**2) * 1.85
    fin_area = 0.5 * (0.26 + 0.10) * 0.13
    fins = 4 * fin_area * 0.005 * 1850
    # planform centroid of the trapezoid (0,0) (0.16,0.13) (0.26,0.13) (0.26,0) along the chord, from the root LE
    x_c = (0.26**2 + 0.26 * 0.10 + 0.10**2 + 0.16 * (0.26 + 2 * 0.10)) / (3 * (0.26 + 0.10))
    mount = 1850 * math.pi * (0.0505**2 - 0.0485**2) * 0.6
    chute = math.pi / 4 * 0.067 + 8 * 1.0 * 0.0013
    drogue = math.pi * 0.36 / 4 * 0.067 + 4 * 0.6 * 0.0013
    parts = [
        (1.5, 0.40),
        (tube, 0.6 + 1.85 / 2),
        (fins, 2.17 + x_c),
        (mount, 2.45 - 0.3),
        (3.0, 0.95),
        (chute, 0.6 + 0.5 + 0.075),
        (drogue, 0.6 + 0.7 + 0.05),
    ]
    mass = sum(m for m, _ in parts)
    return mass, sum(m * x for m, x in parts) / mass


@pytest.mark.parametrize("fins", [FINS_TRAPEZOID, FINS_FREEFORM], ids=["trapezoid", "freeform"])
def test_an_ork_round_trip_gives_the_hand_calculated_mass_cg_and_barrowman_cp(tmp_path, fins):
    ork = write_ork(tmp_path, ork_text(fins))
    result = import_ork(ork, "--motor", MOTOR, "--cd", "0.45")
    assert result.returncode == 0, result.stderr
    toml = tmp_path / "rocket.toml"
    toml.write_text(result.stdout)
    rocket = load_rocket(toml)
    mass, cg = hand_mass_and_cg()
    assert rocket.airframe_mass_kg == pytest.approx(mass, rel=1e-4)
    assert rocket.airframe_cg_m == pytest.approx(cg, rel=1e-4)
    assert rocket.length_m == pytest.approx(2.45) and rocket.diameter_m == pytest.approx(0.15)
    assert rocket.fins.root_leading_edge_m == pytest.approx(2.17)
    assert (
        rocket.fins.root_chord_m,
        rocket.fins.tip_chord_m,
        rocket.fins.span_m,
        rocket.fins.sweep_m,
    ) == pytest.approx((0.26, 0.10, 0.13, 0.16))
    # Barrowman by hand: nose 2 /rad at 0.466 L; fins (1 + r/(s+r)) 4N (s/d)^2 / (1 + sqrt(1 + (2 l_f/(a+b))^2))
    lf = math.hypot(0.13, 0.16 + 0.05 - 0.13)
    cna_f = (1 + 0.075 / 0.205) * 16 * (0.13 / 0.15) ** 2 / (1 + math.sqrt(1 + (2 * lf / 0.36) ** 2))
    x_f = 2.17 + 0.16 * (0.26 + 0.2) / (3 * 0.36) + (0.36 - 0.026 / 0.36) / 6
    cp = (2 * 0.466 * 0.6 + cna_f * x_f) / (2 + cna_f)
    assert rocket.cp_m == pytest.approx(cp, rel=1e-6)
    assert rocket.motor.propellant_mass_kg == 2.475 and rocket.motor.total_mass_kg == 4.323
    assert rocket.motor.aft_end_m == pytest.approx(2.45) and rocket.motor.length_m == pytest.approx(0.621)
    assert rocket.rail_button_aft_m == pytest.approx(0.6 + 0.9 + 0.8)
    assert rocket.launch.rail_elevation_deg == pytest.approx(84.0) and rocket.launch.rail_length_m == 5.18
    # dual deployment: CdS = Cd pi d^2 / 4 (the main's Cd "auto" is OpenRocket's 0.8)
    assert rocket.recovery.drogue.cd_s_m2 == pytest.approx(1.5 * math.pi * 0.36 / 4)
    assert rocket.recovery.main.cd_s_m2 == pytest.approx(0.8 * math.pi / 4)
    assert rocket.recovery.main_deploy_agl_m == 300.0
    check = subprocess.run(
        [sys.executable, "-m", "sim.cli", "rocket", "check", toml, "--no-plots", "--out", tmp_path / "check"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert check.returncode == 0, check.stderr


def test_a_plain_xml_ork_reads_like_a_zipped_one(tmp_path):
    zipped = read_design(write_ork(tmp_path, ork_text()))
    (tmp_path / "plain").mkdir()
    plain = read_design(write_ork(tmp_path / "plain", ork_text(), zipped=False))
    assert [p.mass_kg for p in zipped.parts] == [p.mass_kg for p in plain.parts]


@pytest.mark.parametrize(
    "extra, nose, problem",
    [
        ("<podset><name>Boosters</name></podset>", NOSE, "<podset> 'Boosters': pods cannot be mapped"),
        ("<ellipticalfinset><name>Canards</name></ellipticalfinset>", NOSE, "elliptical fins cannot be mapped"),
        ("", NOSE.replace("<shape>ogive</shape>", "<shape>ellipsoid</shape>"), "shape ellipsoid"),
        ("<gizmo><name>X</name></gizmo>", NOSE, "<gizmo> 'X': an OpenRocket component tellsim does not know"),
    ],
)
def test_an_unsupported_component_is_a_clear_one_line_error(tmp_path, extra, nose, problem):
    ork = write_ork(tmp_path, ork_text(nose=nose, extra=extra))
    result = import_ork(ork, "--motor", MOTOR, "--cd", "0.45")
    assert result.returncode == 2 and problem in result.stderr
    assert result.stderr.count("\n") == 1 and result.stdout == ""


def test_bad_import_options_are_one_line(tmp_path):
    ork = write_ork(tmp_path, ork_text())
    for args, problem in (
        ((ork, "--motor", tmp_path / "none.eng", "--cd", "0.45"), "thrust curve not found"),
        ((ork, "--motor", MOTOR, "--cd", "fast"), "neither a number nor a file"),
        ((tmp_path / "nope.ork", "--motor", MOTOR, "--cd", "0.4"), "design not found"),
    ):
        result = import_ork(*args)
        assert result.returncode == 2 and problem in result.stderr, result.stderr
    (tmp_path / "junk.ork").write_bytes(b"PK\x03\x04 not a zip")
    assert "not a readable .ork" in import_ork(tmp_path / "junk.ork", "--motor", MOTOR, "--cd", "0.4").stderr


def test_a_filled_cone_shell_is_a_cone():
    # V = pi R^2 L / 3, CG at 3L/4 from the tip
    volume, cg = shell_of_revolution("conical", 0.0, 0.6, 0.0, 0.075, None)
    assert volume == pytest.approx(math.pi * 0.075**2 * 0.6 / 3, rel=1e-5)
    assert cg == pytest.approx(0.45, rel=1e-5)
    with pytest.raises(TellsimError):
        shell_of_revolution("power", 0.5, 0.6, 0.0, 0.075, 0.002)


def test_an_imported_dual_deployment_design_flies_to_the_ground_and_a_single_one_is_noted(tmp_path):
    ork = write_ork(tmp_path, ork_text())
    result = import_ork(ork, "--motor", MOTOR, "--cd", "0.45")
    toml = tmp_path / "rocket.toml"
    toml.write_text(result.stdout)
    fly = subprocess.run(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "fly",
            "--rocket",
            toml,
            "--mode",
            "truth",
            "--no-plots",
            "--out",
            tmp_path / "f",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert fly.returncode == 0, fly.stderr
    assert (tmp_path / "f/descent.csv").is_file() and "landed" in fly.stdout
    (tmp_path / "single").mkdir()
    single = write_ork(
        tmp_path / "single",
        ork_text().replace("<deployevent>apogee</deployevent>", "<deployevent>altitude</deployevent>"),
    )
    result = import_ork(single, "--motor", MOTOR, "--cd", "0.45")
    assert result.returncode == 0 and "\n[recovery]" not in result.stdout  # no table
    assert "no [recovery]" in result.stderr and "no [recovery]" in result.stdout  # a note, in both places
