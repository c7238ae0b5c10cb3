"""The golden reference flights (tests/golden/flights.py): the four reference flights and a short
campaign write exactly what their committed digests say, and a change of one ulp in the drag table
is caught and located."""

from __future__ import annotations

import json
import math
import shutil

import pytest

from tests.golden import flights as golden


@pytest.mark.parametrize("name", list(golden.FLIGHTS))
def test_the_reference_flight_writes_its_golden_numbers(name, tmp_path):
    stored = json.loads((golden.GOLDEN / f"{name}.json").read_text())
    golden.run(name, tmp_path / name)
    difference = golden.first_difference(stored, golden.digest(tmp_path / name))
    assert difference is None, (
        f"{name}: {difference}. If the change is meant, regenerate with "
        f"`python -m tests.golden.flights {name}` and say why in the commit"
    )


def test_one_ulp_in_the_drag_table_fails_the_golden_nominal_flight_and_says_where(tmp_path):
    import numpy as np

    from sim.model_files import DEFAULT_ROCKET

    rocket_dir = tmp_path / "tell"
    shutil.copytree(DEFAULT_ROCKET.parent, rocket_dir)
    drag = rocket_dir / "data" / "calisto_power_off_cd.csv"
    lines = drag.read_text().splitlines()
    row = next(i for i, line in enumerate(lines) if line[:1].isdigit() and 0.4 < float(line.split(",")[0]) < 0.6)
    mach, cd = (float(v) for v in lines[row].split(",")[:2])
    lines[row] = f"{mach!r},{float(np.nextafter(cd, math.inf))!r}"
    drag.write_text("\n".join(lines) + "\n")
    stored = json.loads((golden.GOLDEN / "nominal.json").read_text())
    original = golden.FLIGHTS["nominal"]
    golden.FLIGHTS["nominal"] = [*original, "--rocket", str(rocket_dir / "rocket.toml")]
    try:
        golden.run("nominal", tmp_path / "nudged")
    finally:
        golden.FLIGHTS["nominal"] = original
    difference = golden.first_difference(stored, golden.digest(tmp_path / "nudged"))
    assert difference is not None and "differs in rows" in difference and "(from t =" in difference, difference
