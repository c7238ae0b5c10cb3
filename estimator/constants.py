"""Physical constants, each defined once for the whole project (the flight computer's and the world's).

The flight computer (estimator/, airbrake/) and the simulated world (sim/) import them from here; the C
flight code repeats the ones it needs as #defines in airbrake/c/ts_predict.h, and
tests/test_flight_code_c.py holds those equal to these.
"""

from __future__ import annotations

G0_MPS2 = 9.80665  # standard gravity (3rd CGPM, 1901)
# the flight computer's specific gas constant of dry air: CODATA 2018 R over the ISA molar mass
R_AIR_J_PER_KG_K = 8.31446261815324 / 0.0289644
# the U.S. Standard Atmosphere 1976's R* / M0 (8.31432 / 0.0289644): the world's sensors and truth air
R_AIR_1976_J_PER_KG_K = 287.05287
GAMMA_AIR = 1.4  # ratio of specific heats of dry air
EARTH_RADIUS_GEOPOTENTIAL_M = 6356766.0  # the radius of the geopotential height (U.S. Standard Atmosphere 1976)
EARTH_MEAN_RADIUS_M = 6371000.0  # the mean radius, for gravity's fall-off with height
