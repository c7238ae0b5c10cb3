"""The U.S. Standard Atmosphere 1976, as a COTS barometric altimeter uses it: pressure <-> altitude.

A COTS altimeter does not know the day's air. It turns each pressure into the altitude at which
the *standard* atmosphere has that pressure, and reports heights above the pad as differences
of such altitudes (AltOS: `ao_pa_to_altitude(p) - ao_ground_height`; the RRC3 log of Juno III in
sim/data/flights/juno3_2023 does the same, checked in tests/test_official_altimeter.py).

Layers b = 0, 1 (U.S. Standard Atmosphere 1976, NOAA-S/T 76-1562, table 4), geopotential H:

    T(H) = T_b + L_b (H - H_b)
    p(H) = p_b (T_b / T(H))^(g0 M0 / (R* L_b))          L_b != 0   (eq. 33a)
    p(H) = p_b exp(-g0 M0 (H - H_b) / (R* T_b))         L_b == 0   (eq. 33b)

with g0 = 9.80665 m/s^2, M0 = 0.0289644 kg/mol, R* = 8.31432 J/(mol K) (the 1976 value). The
altitude returned is the *geopotential* altitude, as the altimeters report it: neither product
converts to geometric height (the RRC3 log agrees with the geopotential form within its 0.1 hPa
resolution and disagrees with the geometric form by 3 m at apogee).

Layer 0 covers the troposphere (0-11 km), layer 1 the isothermal tropopause (11-20 km): every
flight of a 10k or 30k ft rocket stays within them.
"""

from __future__ import annotations

import math

import numpy as np

from estimator.constants import G0_MPS2
from estimator.constants import R_AIR_STANDARD_1976_J_PER_KG_K as R_SPECIFIC_1976  # 287.0531 J/(kg K)

SEA_LEVEL_T_K = 288.15
SEA_LEVEL_P_PA = 101325.0
TROPOSPHERE_LAPSE_K_PER_M = -0.0065  # dT/dH, layer 0
TROPOPAUSE_H_M = 11000.0
TROPOPAUSE_T_K = SEA_LEVEL_T_K + TROPOSPHERE_LAPSE_K_PER_M * TROPOPAUSE_H_M  # 216.65 K
_EXPONENT = G0_MPS2 / (R_SPECIFIC_1976 * -TROPOSPHERE_LAPSE_K_PER_M)  # 5.25588
TROPOPAUSE_P_PA = SEA_LEVEL_P_PA * (TROPOPAUSE_T_K / SEA_LEVEL_T_K) ** _EXPONENT  # 22632.06 Pa
_SCALE_HEIGHT_TROPOPAUSE_M = R_SPECIFIC_1976 * TROPOPAUSE_T_K / G0_MPS2


def pressure_pa(altitude_m):
    """p(H): the standard atmosphere's pressure at geopotential altitude H (scalar or array)."""
    h = np.asarray(altitude_m, dtype=float)
    low = (
        SEA_LEVEL_P_PA * (1.0 + TROPOSPHERE_LAPSE_K_PER_M * np.minimum(h, TROPOPAUSE_H_M) / SEA_LEVEL_T_K) ** _EXPONENT
    )
    high = TROPOPAUSE_P_PA * np.exp(-(h - TROPOPAUSE_H_M) / _SCALE_HEIGHT_TROPOPAUSE_M)
    out = np.where(h <= TROPOPAUSE_H_M, low, high)
    return float(out) if out.ndim == 0 else out


def altitude_m(pressure):
    """H(p): the inverse of pressure_pa, the altitude a COTS altimeter assigns to a pressure."""
    p = np.asarray(pressure, dtype=float)
    if np.any(~(p > 0)):
        raise ValueError("standard atmosphere: pressure must be positive")
    low = (
        SEA_LEVEL_T_K
        / -TROPOSPHERE_LAPSE_K_PER_M
        * (1.0 - (np.maximum(p, TROPOPAUSE_P_PA) / SEA_LEVEL_P_PA) ** (1.0 / _EXPONENT))
    )
    high = TROPOPAUSE_H_M - _SCALE_HEIGHT_TROPOPAUSE_M * np.log(np.minimum(p, TROPOPAUSE_P_PA) / TROPOPAUSE_P_PA)
    out = np.where(p >= TROPOPAUSE_P_PA, low, high)
    return float(out) if out.ndim == 0 else out


def height_above_ground_m(pressure, ground_pressure_pa: float):
    """What the altimeter reports: H(p) - H(p_ground)."""
    if not (math.isfinite(ground_pressure_pa) and ground_pressure_pa > 0):
        raise ValueError(f"standard atmosphere: ground pressure must be positive, got {ground_pressure_pa}")
    return altitude_m(pressure) - altitude_m(ground_pressure_pa)
