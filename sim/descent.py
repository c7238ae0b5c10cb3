"""Descent under canopy: from the truth's last row (apogee) to touchdown, every flight lands.

A point mass under gravity and drag, in the day's air and wind, integrated by RK4 at `DT_S`:

    m dv/dt = m g(h) down - 1/2 rho(h) |v - w(h)| (v - w(h)) (CdS_body + CdS_canopy(t))

- g(h): normal gravity at the pad, falling off as (r / (r + h))^2 (airbrake.model.normal_gravity);
- rho(h): the day's barometric atmosphere (sim.atmosphere), the truth's own;
- w(h): the steady wind profile (sim.wind.Wind; turbulence is not flown in descent);
- CdS_body: the rocket tumbling, its axial Cd at low Mach times its reference area (CHOICE:
  a tumbling body drags more; it only matters in the seconds before the drogue opens);
- CdS_canopy(t): 0 until a canopy is fired, then rising linearly over its inflation time to its
  CdS (the drogue's, then the main's, which replaces it: the drogue is usually cut away or
  shadowed). The opening load is the peak of 1/2 rho V_air^2 CdS_canopy during the inflation.

The canopies fire on the flight computer's events, decided before the descent is flown
(sim.recovery): the drogue at its apogee detection or its backup timer, the main where its
barometric height reaches the deploy altitude (converted to a true height) or on its timer.

Why not JSBSim: a descent of two or three minutes at 1 kHz would cost seven times the climb,
and nothing under canopy needs a 6-DOF body. The point mass at 20 Hz costs about a millisecond
compiled (README); tests check it against the closed-form terminal velocity
v_t = sqrt(2 m g / (rho CdS)) at each height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from estimator.constants import (
    AIR_MOLAR_MASS_KG_PER_MOL,
    EARTH_MEAN_RADIUS_M,
    EARTH_RADIUS_GEOPOTENTIAL_M,
    G0_MPS2,
    GAS_CONSTANT_J_PER_MOL_K,
)
from sim.precompiled import kernels_of

DT_S = 0.05  # 20 Hz; the main's inflation (about a second) spans 20 steps
MAX_DESCENT_S = 1800.0
EARTH_RADIUS_M = EARTH_MEAN_RADIUS_M
GAS_R = GAS_CONSTANT_J_PER_MOL_K
AIR_M = AIR_MOLAR_MASS_KG_PER_MOL
G0 = G0_MPS2
R_GEOPOTENTIAL_M = EARTH_RADIUS_GEOPOTENTIAL_M

# rows of the descent kernel's output, per step
# the descent's rows, in the kernel's order (descent.csv's columns)
DESCENT_COLUMNS = (
    "time_s",
    "north_m",
    "east_m",
    "altitude_agl_m",
    "v_north_mps",
    "v_east_mps",
    "v_down_mps",
    "cd_s_m2",
    "canopy_load_n",
)
O_T, O_N, O_E, O_H, O_VN, O_VE, O_VD, O_CDS, O_LOAD = range(len(DESCENT_COLUMNS))
N_OUT = len(DESCENT_COLUMNS)
_kernels = kernels_of("sim.descent_kernels")  # descent_kernel: compiled


class DescentAir(NamedTuple):
    """The day's air (sim.atmosphere.Atmosphere): pad MSL height, ground temperature, pressure, lapse."""

    pad_msl_m: float
    ground_temperature_k: float
    ground_pressure_pa: float
    lapse_k_per_m: float


class DescentWind(NamedTuple):
    """The steady wind profile (sim.wind.Wind) and the cosines of where it blows towards."""

    speed_mps: float
    reference_height_m: float
    exponent: float
    towards_cos: float
    towards_sin: float


class DescentBody(NamedTuple):
    mass_kg: float
    g_pad_mps2: float
    cds_body_m2: float  # the tumbling body's drag area


class Canopies(NamedTuple):
    """When and how each canopy opens (sim.recovery decides the firing)."""

    drogue_fire_s: float
    drogue_cds_m2: float
    drogue_inflation_s: float
    main_height_m: float
    main_time_s: float
    main_cds_m2: float
    main_inflation_s: float


@dataclass
class Descent:
    """A flight's descent (times since ignition, heights above the pad), its events and loads."""

    columns: dict[str, np.ndarray] = field(repr=False)
    drogue_fire_s: float
    main_fire_s: float
    touchdown_s: float
    landing_north_m: float
    landing_east_m: float
    drogue_opening_speed_mps: float  # air speed when the drogue fires
    main_fire_height_m: float
    drogue_peak_load_n: float
    main_peak_load_n: float
    drogue_rate_mps: float  # steady descent rate under the drogue (at main fire)
    main_rate_mps: float  # at touchdown

    @property
    def drift_m(self) -> float:
        return math.hypot(self.landing_north_m, self.landing_east_m)


def fly_descent(
    record,
    atmosphere,
    wind,
    mass_kg: float,
    g_pad_mps2: float,
    cds_body_m2: float,
    drogue_fire_s: float,
    drogue,
    main_height_m: float,
    main_time_s: float,
    main,
    drogue_works: bool = True,
) -> Descent:
    """The descent from the truth record's last row (see the module docstring). `drogue` and
    `main` are sim.recovery.Canopy; `drogue_works` False: the drogue fires but does not open."""
    c = record.columns
    state = np.array(
        [
            c["time_s"][-1],
            c["north_m"][-1],
            c["east_m"][-1],
            c["altitude_agl_m"][-1],
            c["v_north_mps"][-1],
            c["v_east_mps"][-1],
            c["v_down_mps"][-1],
        ],
        dtype=float,
    )
    towards = math.radians(wind.from_deg) + math.pi
    w_alpha = 0.0 if wind.is_uniform else wind.profile_exponent
    rows, main_fired = _kernels.descent_kernel(
        state,
        DescentBody(float(mass_kg), float(g_pad_mps2), float(cds_body_m2)),
        DescentAir(
            float(atmosphere.pad_elevation_m),
            float(atmosphere.ground_temperature_k),
            float(atmosphere.ground_pressure_pa),
            float(atmosphere.effective_lapse_rate_k_per_m),
        ),
        DescentWind(
            float(wind.speed_mps), float(wind.reference_height_m), float(w_alpha), math.cos(towards), math.sin(towards)
        ),
        Canopies(
            float(drogue_fire_s),
            float(drogue.cd_s_m2 if drogue_works else 0.0),
            float(drogue.inflation_s),
            float(main_height_m),
            float(main_time_s),
            float(main.cd_s_m2),
            float(main.inflation_s),
        ),
        DT_S,
        int(MAX_DESCENT_S / DT_S),
    )
    columns = {name: rows[i] for i, name in enumerate(DESCENT_COLUMNS)}
    t, h, vd, load = columns["time_s"], columns["altitude_agl_m"], columns["v_down_mps"], columns["canopy_load_n"]
    # the last step ends below the ground: the touchdown by linear interpolation to h = 0
    if len(t) > 1 and h[-1] < 0.0 <= h[-2]:
        f = h[-2] / (h[-2] - h[-1])
        touchdown = t[-2] + f * (t[-1] - t[-2])
        land_n = columns["north_m"][-2] + f * (columns["north_m"][-1] - columns["north_m"][-2])
        land_e = columns["east_m"][-2] + f * (columns["east_m"][-1] - columns["east_m"][-2])
    else:
        touchdown, land_n, land_e = float(t[-1]), float(columns["north_m"][-1]), float(columns["east_m"][-1])
    under_drogue = (t >= drogue_fire_s) & (np.isnan(main_fired) | (t < main_fired))
    under_main = ~np.isnan(main_fired) & (t >= main_fired)
    fire_k = min(int(np.searchsorted(t, drogue_fire_s)), len(t) - 1)  # the last row if it never fired
    wn, we = wind.velocity_ne_mps(max(float(h[fire_k]), 0.0))
    opening = math.sqrt(
        (columns["v_north_mps"][fire_k] - wn) ** 2 + (columns["v_east_mps"][fire_k] - we) ** 2 + vd[fire_k] ** 2
    )
    main_k = int(np.searchsorted(t, main_fired)) if not math.isnan(main_fired) else len(t) - 1
    return Descent(
        columns=columns,
        drogue_fire_s=float(drogue_fire_s),
        main_fire_s=float(main_fired),
        touchdown_s=float(touchdown),
        landing_north_m=float(land_n),
        landing_east_m=float(land_e),
        drogue_opening_speed_mps=float(opening),
        main_fire_height_m=float(h[main_k]) if not math.isnan(main_fired) else math.nan,
        drogue_peak_load_n=float(np.max(load[under_drogue])) if under_drogue.any() else 0.0,
        main_peak_load_n=float(np.max(load[under_main])) if under_main.any() else 0.0,
        drogue_rate_mps=float(vd[main_k - 1]) if main_k > 0 else math.nan,
        main_rate_mps=float(vd[-2]) if len(vd) > 1 else math.nan,
    )
