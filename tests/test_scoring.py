import pytest

from sim.errors import TellsimError
from sim.scoring import apogee_points


def test_perfect_apogee_scores_350():
    assert apogee_points(3048.0) == 350.0


def test_one_point_per_2_6_m_either_side():
    # 350 / (0.3 * 3048) = 0.3828 points per metre, i.e. 2.612 m per point
    assert apogee_points(3048.0 + 2.6124) == pytest.approx(349.0, abs=1e-3)
    assert apogee_points(3048.0 - 2.6124) == pytest.approx(349.0, abs=1e-3)


def test_floor_at_zero_beyond_30_percent():
    assert apogee_points(3048.0 * 1.3) == pytest.approx(0.0, abs=1e-9)
    assert apogee_points(3048.0 * 1.5) == 0.0
    assert apogee_points(0.0) == 0.0


def test_other_targets():
    assert apogee_points(9144.0 * 0.9, target_agl_m=9144.0) == pytest.approx(350.0 * (1 - 0.1 / 0.3))


def test_nan_apogee_is_an_error():
    with pytest.raises(TellsimError, match="finite"):
        apogee_points(float("nan"))
