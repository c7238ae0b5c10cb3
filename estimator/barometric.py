"""The barometric formula of a troposphere with a constant lapse rate (ICAO/ISA form).

With pad pressure p0, pad temperature T0, lapse rate L, g0 and the gas constant of air R:

    p(h) = p0 (1 - L h / T0)^(g0 / (R L))                                    (1)
    h(p) = T0 / L (1 - (p / p0)^(R L / g0))                                  (2)
    dp/dh = -g0 p / (R (T0 - L h)) = -rho g0                                 (3)

h in (1)-(3) is the geopotential height H above the pad. The geometric height differs by
(dh/dH - 1) = 2 H_msl / r0 + ..., about +4.7 m over a 3.3 km climb from a 1.4 km pad: far
more than the 2 m the controller needs, so the estimators convert with the pad elevation h0:

    H(h) = r0 (h0 + h) / (r0 + h0 + h) - r0 h0 / (r0 + h0)                   (4)
    h(H) = r0 (Hp + H) / (r0 - Hp - H) - h0,   Hp = r0 h0 / (r0 + h0)          (5)

with r0 = 6 356 766 m (the US Standard Atmosphere's Earth radius). The flight computer's own
copy: it does not import the simulator's atmosphere.

The official COTS altimeter the judges read converts with the U.S. Standard Atmosphere 1976
(sea-level 288.15 K and 101 325 Pa, -6.5 K/km, R* = 8.31432 J/(mol K); NOAA-S/T 76-1562, eq. 33a),
in geopotential metres and without converting to geometric height:

    H_std(p) = T_s / L_s (1 - (p / p_s)^(R_s L_s / g0)),   p_std(H) = p_s (1 - L_s H / T_s)^(g0 / (R_s L_s))   (6)

and reports H_std(p) - H_std(p_pad). The flight computer knows this (it is the judges' rule, not
the day's air), so it can aim at the reading: `standard_altitude_m` and `standard_pressure_pa`
are (6), valid in the troposphere (below 11 km geopotential), where a 10k ft flight stays.
"""

from __future__ import annotations

from estimator.constants import EARTH_RADIUS_GEOPOTENTIAL_M as EARTH_RADIUS_M
from estimator.constants import G0_MPS2 as G0
from estimator.constants import R_AIR_J_PER_KG_K as R_AIR
from estimator.constants import R_AIR_STANDARD_1976_J_PER_KG_K
from estimator.jitable import jitable

ISA_LAPSE_K_PER_M = 0.0065


STD_T_K = 288.15
STD_P_PA = 101325.0
STD_LAPSE_K_PER_M = 0.0065
STD_R_AIR = R_AIR_STANDARD_1976_J_PER_KG_K  # the 1976 standard's gas constant over its molar mass


@jitable
def standard_altitude_m(pressure_pa):
    """Equation (6): the standard-atmosphere altitude a COTS altimeter gives a pressure."""
    return STD_T_K / STD_LAPSE_K_PER_M * (1.0 - (pressure_pa / STD_P_PA) ** (STD_R_AIR * STD_LAPSE_K_PER_M / G0))


@jitable
def standard_pressure_pa(altitude_m):
    """Equation (6), inverse: the standard-atmosphere pressure at a geopotential altitude."""
    return STD_P_PA * (1.0 - STD_LAPSE_K_PER_M * altitude_m / STD_T_K) ** (G0 / (STD_R_AIR * STD_LAPSE_K_PER_M))


@jitable
def pressure_at(height_m, p0_pa, t0_k, lapse_k_per_m=ISA_LAPSE_K_PER_M):
    """Equation (1)."""
    return p0_pa * (1.0 - lapse_k_per_m * height_m / t0_k) ** (G0 / (R_AIR * lapse_k_per_m))


@jitable
def height_at(pressure_pa, p0_pa, t0_k, lapse_k_per_m=ISA_LAPSE_K_PER_M):
    """Equation (2)."""
    return t0_k / lapse_k_per_m * (1.0 - (pressure_pa / p0_pa) ** (R_AIR * lapse_k_per_m / G0))


def pressure_gradient(height_m, p0_pa, t0_k, lapse_k_per_m=ISA_LAPSE_K_PER_M):
    """Equation (3), dp/dh in Pa/m."""
    p = pressure_at(height_m, p0_pa, t0_k, lapse_k_per_m)
    return -G0 * p / (R_AIR * (t0_k - lapse_k_per_m * height_m))


@jitable
def geopotential_above_pad(height_m, pad_elevation_m):
    """Equation (4): geopotential height above the pad of a geometric height above the pad."""
    r0, h0 = EARTH_RADIUS_M, pad_elevation_m
    return r0 * (h0 + height_m) / (r0 + h0 + height_m) - r0 * h0 / (r0 + h0)


@jitable
def geometric_above_pad(geopotential_m, pad_elevation_m):
    """Equation (5): the inverse of (4)."""
    r0, h0 = EARTH_RADIUS_M, pad_elevation_m
    big_h = r0 * h0 / (r0 + h0) + geopotential_m
    return r0 * big_h / (r0 - big_h) - h0
