"""The atmosphere of a flight: ground temperature and pressure and a constant lapse rate.

Barometric formula (troposphere, geopotential height H, the thesis's section 2.2.3):

    T(H) = T_g - L (H - H_g),   p(H) = p_g (T(H) / T_g)^(g0 M / (R L))

JSBSim evaluates the same equations inside the model (sim/jsbsim_build.py); this module gives
the defaults (ISA at the site) and a NumPy version for checks and the independent 1-D test model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.errors import TellsimError
from sim.jsbsim_build import (
    AIR_MOLAR_MASS_KG_PER_MOL,
    EARTH_RADIUS_GEOPOTENTIAL_M,
    G0_MPS2,
    GAS_CONSTANT_J_PER_MOL_K,
    HEAT_CAPACITY_RATIO,
)

ISA_SEA_LEVEL_T_K = 288.15
ISA_SEA_LEVEL_P_PA = 101325.0
ISA_LAPSE_RATE_K_PER_M = 0.0065
MIN_ABS_LAPSE_RATE_K_PER_M = 1e-6  # |L| below this is taken as this (the isothermal limit)


def geopotential_m(h_msl_m: float) -> float:
    return EARTH_RADIUS_GEOPOTENTIAL_M * h_msl_m / (EARTH_RADIUS_GEOPOTENTIAL_M + h_msl_m)


@dataclass(frozen=True)
class Atmosphere:
    """Ground conditions at the pad and the lapse rate (K per m, positive: cooler aloft)."""

    ground_temperature_k: float
    ground_pressure_pa: float
    lapse_rate_k_per_m: float
    pad_elevation_m: float

    def __post_init__(self) -> None:
        for name in ("ground_temperature_k", "ground_pressure_pa", "lapse_rate_k_per_m", "pad_elevation_m"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise TellsimError(f"atmosphere: {name} must be finite, got {value}")
        if not 180.0 <= self.ground_temperature_k <= 340.0:
            raise TellsimError(f"atmosphere: ground temperature {self.ground_temperature_k} K is outside 180-340 K")
        if not 30000.0 <= self.ground_pressure_pa <= 110000.0:
            raise TellsimError(f"atmosphere: ground pressure {self.ground_pressure_pa} Pa is outside 30-110 kPa")
        if abs(self.lapse_rate_k_per_m) > 0.0098:
            raise TellsimError(
                f"atmosphere: lapse rate {self.lapse_rate_k_per_m} K/m exceeds the dry adiabatic 0.0098 K/m"
            )

    @property
    def effective_lapse_rate_k_per_m(self) -> float:
        lapse = self.lapse_rate_k_per_m
        if abs(lapse) < MIN_ABS_LAPSE_RATE_K_PER_M:
            return math.copysign(MIN_ABS_LAPSE_RATE_K_PER_M, lapse if lapse != 0 else 1.0)
        return lapse

    @classmethod
    def isa(cls, pad_elevation_m: float, temperature_offset_k: float = 0.0) -> Atmosphere:
        """ISA at the pad, optionally warmer by an offset (pressure stays ISA at the pad)."""
        h = geopotential_m(pad_elevation_m)
        t = ISA_SEA_LEVEL_T_K - ISA_LAPSE_RATE_K_PER_M * h
        exponent = G0_MPS2 * AIR_MOLAR_MASS_KG_PER_MOL / (GAS_CONSTANT_J_PER_MOL_K * ISA_LAPSE_RATE_K_PER_M)
        p = ISA_SEA_LEVEL_P_PA * (t / ISA_SEA_LEVEL_T_K) ** exponent
        return cls(t + temperature_offset_k, p, ISA_LAPSE_RATE_K_PER_M, pad_elevation_m)

    def temperature_k(self, h_msl_m: float) -> float:
        dh = geopotential_m(h_msl_m) - geopotential_m(self.pad_elevation_m)
        return self.ground_temperature_k - self.effective_lapse_rate_k_per_m * dh

    def pressure_pa(self, h_msl_m: float) -> float:
        lapse = self.effective_lapse_rate_k_per_m
        exponent = G0_MPS2 * AIR_MOLAR_MASS_KG_PER_MOL / (GAS_CONSTANT_J_PER_MOL_K * lapse)
        return self.ground_pressure_pa * (self.temperature_k(h_msl_m) / self.ground_temperature_k) ** exponent

    def density_kg_m3(self, h_msl_m: float) -> float:
        return (
            self.pressure_pa(h_msl_m)
            * AIR_MOLAR_MASS_KG_PER_MOL
            / (GAS_CONSTANT_J_PER_MOL_K * self.temperature_k(h_msl_m))
        )

    def speed_of_sound_mps(self, h_msl_m: float) -> float:
        return math.sqrt(
            HEAT_CAPACITY_RATIO * GAS_CONSTANT_J_PER_MOL_K * self.temperature_k(h_msl_m) / AIR_MOLAR_MASS_KG_PER_MOL
        )
