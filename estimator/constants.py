"""Physical constants, each defined once for the whole project (the flight computer's and the world's).

The flight computer (estimator/, airbrake/) and the simulated world (sim/) import them from here; the C
flight code repeats the ones it needs as #defines in airbrake/c/ts_predict.h, and
tests/test_flight_code_c.py holds those equal to these.
"""

from __future__ import annotations

G0_MPS2 = 9.80665  # standard gravity (3rd CGPM, 1901)
GAS_CONSTANT_J_PER_MOL_K = 8.31446261815324  # CODATA 2018 molar gas constant
GAS_CONSTANT_1976_J_PER_MOL_K = 8.31432  # R* of the U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562)
AIR_MOLAR_MASS_KG_PER_MOL = 0.0289644  # M0 of dry air (the 1976 standard, ISA)
# the flight computer's specific gas constant of dry air: CODATA 2018 R over the ISA molar mass
R_AIR_J_PER_KG_K = GAS_CONSTANT_J_PER_MOL_K / AIR_MOLAR_MASS_KG_PER_MOL
# the 1976 standard's R* / M0 (287.0531): what a COTS altimeter's standard atmosphere converts with
R_AIR_STANDARD_1976_J_PER_KG_K = GAS_CONSTANT_1976_J_PER_MOL_K / AIR_MOLAR_MASS_KG_PER_MOL
# 287.05287, the ISO 2533 (ICAO) standard atmosphere's specific gas constant: the world's sensors' air
R_AIR_ISO_J_PER_KG_K = 287.05287
GAMMA_AIR = 1.4  # ratio of specific heats of dry air
EARTH_RADIUS_GEOPOTENTIAL_M = 6356766.0  # the radius of the geopotential height (U.S. Standard Atmosphere 1976)
EARTH_MEAN_RADIUS_M = 6371000.0  # the mean radius, for gravity's fall-off with height
WGS84_A_M = 6378137.0  # WGS84 semi-major axis
WGS84_E2 = 6.69437999014e-3  # WGS84 first eccentricity squared
