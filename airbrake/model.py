"""The flight computer's own model of its rocket and air, for apogee prediction.

Configuration, not code: the sim passes the rocket description's tables in (and may pass them
wrong on purpose, to study model mismatch). SI units.

    drag:        D = 1/2 rho V^2 A (Cd(M) + dCd(deployment, M)),   bilinear in the tables
    atmosphere:  p(h) = p0 (1 - L h / T0)^(g0 / (R L)),  T(h) = T0 - L h,  rho = p / (R T),
                 a(h) = sqrt(gamma R T)          (h above the pad, from the estimator's pad calibration)
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass

import numpy as np

from estimator.constants import EARTH_MEAN_RADIUS_M
from estimator.constants import G0_MPS2 as G0
from estimator.constants import GAMMA_AIR as GAMMA
from estimator.constants import R_AIR_J_PER_KG_K as R_AIR


def interp(x: float, xs: tuple[float, ...], ys: tuple[float, ...]) -> float:
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x) - 1
    f = (x - xs[i]) / (xs[i + 1] - xs[i])
    return ys[i] + f * (ys[i + 1] - ys[i])


@dataclass(frozen=True)
class VehicleModel:
    mach: tuple[float, ...]
    cd: tuple[float, ...]  # clean rocket, motor off
    brake_deployment: tuple[float, ...]
    brake_mach: tuple[float, ...]
    brake_delta_cd: tuple[tuple[float, ...], ...]  # [deployment][mach]
    reference_area_m2: float
    coast_mass_kg: float
    rate_limit_per_s: float = 2.0

    def __post_init__(self) -> None:
        if not (self.reference_area_m2 > 0 and self.coast_mass_kg > 0):
            raise ValueError("vehicle model: reference area and coast mass must be positive")
        if len(self.mach) != len(self.cd) or len(self.mach) < 2:
            raise ValueError("vehicle model: mach and cd tables must have the same length (>= 2)")

    def cd_total(self, mach: float, deployment: float) -> float:
        return interp(mach, self.mach, self.cd) + self.delta_cd(mach, deployment)

    @functools.cached_property
    def drag_tables(self) -> tuple[np.ndarray, ...]:
        """(mach, cd, brake_deployment, brake_mach, brake_delta_cd) as arrays, for compiled code."""
        return (
            np.array(self.mach, dtype=float),
            np.array(self.cd, dtype=float),
            np.array(self.brake_deployment, dtype=float),
            np.array(self.brake_mach, dtype=float),
            np.array(self.brake_delta_cd, dtype=float),
        )

    @functools.cached_property
    def c_tables(self) -> np.ndarray:
        """The drag tables in the C flight code's layout (airbrake/c/ts_predict.h)."""
        from airbrake.c_layout import pack_tables

        grid, clean, rows = self._grid_tables
        return pack_tables(*self.drag_tables, grid, clean, np.array(rows, dtype=float))

    @functools.cached_property
    def _grid_tables(self) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """cd_curve's Mach grid, the clean Cd on it and each deployment row's dCd on it (the
        deployment interpolation is then the same arithmetic as delta_cd's)."""
        grid = tuple(sorted(set(self.mach) | set(self.brake_mach)))
        clean = np.array([interp(m, self.mach, self.cd) for m in grid])
        rows = tuple(np.array([interp(m, self.brake_mach, row) for m in grid]) for row in self.brake_delta_cd)
        return np.array(grid), clean, rows

    def cd_curve(self, deployment: float) -> tuple[np.ndarray, np.ndarray]:
        """Total Cd against Mach at one deployment, on the union of both Mach grids (exact for the
        bilinear tables): one interpolation per evaluation inside a prediction."""
        grid, clean, rows = self._grid_tables
        d = self.brake_deployment
        if deployment <= d[0]:
            delta = rows[0]
        elif deployment >= d[-1]:
            delta = rows[-1]
        else:
            i = bisect.bisect_right(d, deployment) - 1
            delta = rows[i] + (deployment - d[i]) / (d[i + 1] - d[i]) * (rows[i + 1] - rows[i])
        return grid, clean + delta

    def delta_cd(self, mach: float, deployment: float) -> float:
        """Bilinear in (deployment, Mach): the Mach interpolation of the two deployment rows around
        `deployment` (or the end row outside the table), then between them."""
        d, rows = self.brake_deployment, self.brake_delta_cd
        if deployment <= d[0]:
            return interp(mach, self.brake_mach, rows[0])
        if deployment >= d[-1]:
            return interp(mach, self.brake_mach, rows[-1])
        i = bisect.bisect_right(d, deployment) - 1
        below = interp(mach, self.brake_mach, rows[i])
        above = interp(mach, self.brake_mach, rows[i + 1])
        return below + (deployment - d[i]) / (d[i + 1] - d[i]) * (above - below)


def normal_gravity(latitude_deg: float, elevation_m: float) -> float:
    """International gravity formula 1980 (Somigliana, GRS80) at the surface, minus the free-air
    gradient 3.086e-6 s^-2 times the elevation. Spaceport America: 9.791 m/s^2, 0.16 % below g0:
    about 5 m of a 3 km climb."""
    s = math.sin(math.radians(latitude_deg))
    s2 = math.sin(math.radians(2.0 * latitude_deg))
    return 9.780327 * (1.0 + 0.0053024 * s * s - 0.0000058 * s2 * s2) - 3.086e-6 * elevation_m


@dataclass(frozen=True)
class AirModel:
    """The air and gravity over the pad: pad pressure and temperature (the estimator's pad
    calibration), lapse rate, and gravity at the pad (normal_gravity), falling off as
    g(h) = g_pad (r / (r + h))^2 with r = 6371 km."""

    p0_pa: float
    t0_k: float
    lapse_k_per_m: float = 0.0065
    g_pad_mps2: float = G0

    def gravity(self, h_m: float) -> float:
        r = EARTH_MEAN_RADIUS_M
        ratio = r / (r + h_m)
        return self.g_pad_mps2 * (ratio * ratio)  # not ** 2: C's pow(x, 2) may differ from x * x in the last bit

    def temperature_k(self, h_m: float) -> float:
        return max(self.t0_k - self.lapse_k_per_m * h_m, 150.0)

    def _density_at(self, t_k: float) -> float:
        p = self.p0_pa * (t_k / self.t0_k) ** (G0 / (R_AIR * self.lapse_k_per_m))
        return p / (R_AIR * t_k)

    def density(self, h_m: float) -> float:
        return self._density_at(self.temperature_k(h_m))

    def speed_of_sound(self, h_m: float) -> float:
        return math.sqrt(GAMMA * R_AIR * self.temperature_k(h_m))

    def density_and_speed_of_sound(self, h_m: float) -> tuple[float, float]:
        """Both at one height, from one temperature (the RK4 predictor's inner loop)."""
        t = self.temperature_k(h_m)
        return self._density_at(t), math.sqrt(GAMMA * R_AIR * t)
