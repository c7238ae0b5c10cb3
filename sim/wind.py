"""Steady wind with a height profile, plus JSBSim's Tustin turbulence.

Profile (power law, the usual model of the surface boundary layer):

    V(h) = V_ref * (max(h, h_floor) / h_ref)^alpha      alpha = 0 gives a uniform wind

`from_deg` is the meteorological direction the wind blows FROM (0 = north, 90 = east); JSBSim's
wind properties take the direction it blows towards, so the air velocity in NED is
(-V cos(from), -V sin(from), 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.errors import TellsimError

PROFILE_FLOOR_M = 1.0


# A rule the compiled JSBSim stepping (sim.jsbsim_native) compiles too (njit of this very function): one implementation.
def wind_profile_speed_mps(
    height_agl_m: float, speed_mps: float, reference_height_m: float, exponent: float, floor_m: float
) -> float:
    """The power-law wind profile V(h) = V_ref (max(h, floor) / h_ref)^alpha (sim.wind.Wind)."""
    return speed_mps * (max(height_agl_m, floor_m) / reference_height_m) ** exponent


@dataclass(frozen=True)
class Wind:
    speed_mps: float = 0.0  # at reference_height_m
    from_deg: float = 0.0
    reference_height_m: float = 10.0
    profile_exponent: float = 1.0 / 7.0
    turbulence_severity: int = 0  # JSBSim Tustin turbulence severity 0 (off) .. 7

    def __post_init__(self) -> None:
        for name in ("speed_mps", "from_deg", "reference_height_m", "profile_exponent"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise TellsimError(f"wind: {name} must be a finite number, got {value}")
        if self.speed_mps < 0:
            raise TellsimError(f"wind: speed must not be negative, got {self.speed_mps} m/s")
        if self.speed_mps > 40:
            raise TellsimError(f"wind: speed {self.speed_mps} m/s is beyond any launch-day limit (40 m/s)")
        if self.reference_height_m <= 0:
            raise TellsimError("wind: reference height must be positive")
        if not 0.0 <= self.profile_exponent <= 0.6:
            raise TellsimError(f"wind: profile exponent must be within 0..0.6, got {self.profile_exponent}")
        if self.turbulence_severity not in range(8):
            raise TellsimError(f"wind: turbulence severity must be 0..7, got {self.turbulence_severity}")

    @property
    def is_uniform(self) -> bool:
        return self.profile_exponent == 0.0 or self.speed_mps == 0.0

    def speed_at(self, height_agl_m: float) -> float:
        if self.is_uniform:
            return self.speed_mps
        return wind_profile_speed_mps(
            height_agl_m, self.speed_mps, self.reference_height_m, self.profile_exponent, PROFILE_FLOOR_M
        )

    def velocity_ne_mps(self, height_agl_m: float) -> tuple[float, float]:
        """Air velocity (north, east) in m/s at a height above ground."""
        speed = self.speed_at(height_agl_m)
        towards = math.radians(self.from_deg) + math.pi
        return speed * math.cos(towards), speed * math.sin(towards)
