"""IREC / Spaceport America Cup apogee score.

    points = 350 - 350 / (0.3 * target) * |target - actual|,  floored at 0

(Spaceport America Cup rules; the thesis, section 1.1). For the 10k ft category, target
3048 m AGL, one point is lost per 2.61 m of error and nothing is scored beyond 30 % error.

`actual` is the apogee the team's COTS barometric altimeter records (IREC rules, section 2.5):
scoring "official" (the default) takes it from sim.official_altimeter; "geometric" scores the
truth's geometric apogee instead, as tellsim did before it modelled the altimeter.
"""

from __future__ import annotations

import math

from sim.errors import TellsimError

MAX_APOGEE_POINTS = 350.0
SCORINGS = ("official", "geometric")
DEFAULT_SCORING = "official"


def apogee_points(apogee_agl_m: float, target_agl_m: float = 3048.0) -> float:
    if not math.isfinite(apogee_agl_m):
        raise TellsimError(f"apogee must be a finite number, got {apogee_agl_m}")
    if not (math.isfinite(target_agl_m) and target_agl_m > 0):
        raise TellsimError(f"target apogee must be positive, got {target_agl_m}")
    points = MAX_APOGEE_POINTS - MAX_APOGEE_POINTS / (0.3 * target_agl_m) * abs(target_agl_m - apogee_agl_m)
    return max(points, 0.0)


def scored_apogee_m(geometric_m: float, official_m: float, scoring: str) -> float:
    """The apogee the judges' rule takes under `scoring` (official or geometric)."""
    if scoring not in SCORINGS:
        raise TellsimError(f"scoring must be one of {', '.join(SCORINGS)}; got {scoring!r}")
    return official_m if scoring == "official" else geometric_m
