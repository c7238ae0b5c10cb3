"""The atmosphere against published values and against the model inside the JSBSim files."""

import math

import pytest

from sim.atmosphere import Atmosphere
from sim.errors import TellsimError


def test_isa_tropopause_pressure_from_sea_level():
    # US Standard Atmosphere 1976: 22632.1 Pa and 216.65 K at 11 km geopotential. US76 uses
    # R* = 8.31432 J/(mol K); tellsim uses CODATA 8.314463, a 2.4e-5 relative difference here.
    atm = Atmosphere.isa(0.0)
    h_geometric = 11000.0 * 6356766.0 / (6356766.0 - 11000.0)
    assert atm.temperature_k(h_geometric) == pytest.approx(216.65, abs=1e-6)
    assert atm.pressure_pa(h_geometric) == pytest.approx(22632.1, rel=5e-5)


def test_isa_at_spaceport_america():
    # US76 closed form with its own exponent g0 M / (R* L) = 5.25588 at 1401 m geometric
    atm = Atmosphere.isa(1401.0)
    h_geopotential = 6356766.0 * 1401.0 / (6356766.0 + 1401.0)
    t_expected = 288.15 - 0.0065 * h_geopotential
    assert atm.ground_temperature_k == pytest.approx(t_expected, abs=1e-9)
    assert atm.ground_pressure_pa == pytest.approx(101325.0 * (t_expected / 288.15) ** 5.25588, rel=5e-5)


def test_isothermal_limit():
    # L -> 0: p = p_g exp(-g M dh / (R T))
    atm = Atmosphere(290.0, 86000.0, 0.0, 1401.0)
    dh = 1000.0
    h = 1401.0 + dh
    dH = 6356766.0 * h / (6356766.0 + h) - 6356766.0 * 1401.0 / (6356766.0 + 1401.0)
    expected = 86000.0 * math.exp(-9.80665 * 0.0289644 * dH / (8.31446261815324 * 290.0))
    assert atm.pressure_pa(h) == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(ground_temperature_k=float("nan")), "finite"),
        (dict(ground_temperature_k=400.0), "temperature"),
        (dict(ground_pressure_pa=-1.0), "pressure"),
        (dict(lapse_rate_k_per_m=0.02), "lapse"),
    ],
)
def test_bad_atmosphere_is_an_error(kwargs, match):
    values = dict(
        ground_temperature_k=290.0, ground_pressure_pa=86000.0, lapse_rate_k_per_m=0.0065, pad_elevation_m=1401.0
    )
    values.update(kwargs)
    with pytest.raises(TellsimError, match=match):
        Atmosphere(**values)
